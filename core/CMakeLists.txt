# lumenfarm::core — the renderer library. Knows nothing of networking.
add_library(lumenfarm_core
  accel.cpp bsdf.cpp microfacet.cpp camera.cpp envmap.cpp film.cpp image_io.cpp integrator.cpp lights.cpp sky.cpp
  file_access.cpp memory.cpp obj_loader.cpp ply_loader.cpp serialized_loader.cpp path_tracer.cpp scene_loader.cpp shape.cpp texture.cpp
  vcm.cpp)
add_library(lumenfarm::core ALIAS lumenfarm_core)
# The scattering models, one per file (core/bsdf.h).
target_sources(lumenfarm_core PRIVATE
  bsdfs/common.cpp bsdfs/dielectric.cpp bsdfs/phong.cpp bsdfs/plastic.cpp
  bsdfs/roughconductor.cpp bsdfs/roughdielectric.cpp bsdfs/roughdiffuse.cpp
  bsdfs/roughplastic.cpp bsdfs/thindielectric.cpp)
target_include_directories(lumenfarm_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lumenfarm_core
  PUBLIC TBB::tbb
  PRIVATE embree OpenEXR::OpenEXR PNG::PNG ZLIB::ZLIB JPEG::JPEG nlohmann_json::nlohmann_json spdlog::spdlog
          lumenfarm::warnings lumenfarm::sanitizers)
