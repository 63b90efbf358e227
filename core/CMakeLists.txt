# lumenfarm::settings and lumenfarm::film — a job's settings and the film: plain values that
# the protocol carries, without Embree or TBB behind them.
add_library(lumenfarm_settings settings.cpp)
add_library(lumenfarm::settings ALIAS lumenfarm_settings)
lumenfarm_headers(lumenfarm_settings settings FILES core/settings.h)
target_link_libraries(lumenfarm_settings PRIVATE lumenfarm::warnings lumenfarm::sanitizers)

add_library(lumenfarm_film film.cpp error_metrics.cpp)
add_library(lumenfarm::film ALIAS lumenfarm_film)
lumenfarm_headers(lumenfarm_film film FILES core/film.h core/math.h core/error_metrics.h)
target_link_libraries(lumenfarm_film PRIVATE lumenfarm::warnings lumenfarm::sanitizers)

# lumenfarm::png — the tone-mapped 8-bit sRGB PNG, encoded in memory (libpng only): the
# render's preview file and the coordinator's live preview (http/) are the same bytes.
add_library(lumenfarm_png png_writer.cpp)
add_library(lumenfarm::png ALIAS lumenfarm_png)
lumenfarm_headers(lumenfarm_png png FILES core/png_writer.h)
target_link_libraries(lumenfarm_png PRIVATE PNG::PNG lumenfarm::warnings lumenfarm::sanitizers)

# lumenfarm::core — the renderer library. Knows nothing of networking.
add_library(lumenfarm_core
  accel.cpp bsdf.cpp microfacet.cpp camera.cpp envmap.cpp image_io.cpp integrator.cpp lights.cpp sky.cpp
  obj_loader.cpp ply_loader.cpp serialized_loader.cpp path_tracer.cpp scene_loader.cpp shape.cpp texture.cpp
  vcm.cpp vcm_camera.cpp vcm_light.cpp vcm_merge.cpp light_vertex.cpp)
add_library(lumenfarm::core ALIAS lumenfarm_core)
lumenfarm_headers(lumenfarm_core core DIRS core)
# The scattering models, one per file (core/bsdf.h).
target_sources(lumenfarm_core PRIVATE
  bsdfs/common.cpp bsdfs/dielectric.cpp bsdfs/phong.cpp bsdfs/plastic.cpp
  bsdfs/roughconductor.cpp bsdfs/roughdielectric.cpp bsdfs/roughdiffuse.cpp
  bsdfs/roughplastic.cpp bsdfs/thindielectric.cpp)
target_link_libraries(lumenfarm_core
  PUBLIC lumenfarm::settings lumenfarm::film lumenfarm::util TBB::tbb
  PRIVATE lumenfarm::png embree OpenEXR::OpenEXR PNG::PNG ZLIB::ZLIB JPEG::JPEG nlohmann_json::nlohmann_json spdlog::spdlog
          lumenfarm::warnings lumenfarm::sanitizers)
