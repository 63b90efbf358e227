# lumenfarm::settings and lumenfarm::film — a job's settings and the film: plain values that
# the protocol carries, without Embree or TBB behind them.
add_library(lumenfarm_settings settings.cpp)
add_library(lumenfarm::settings ALIAS lumenfarm_settings)
target_include_directories(lumenfarm_settings PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lumenfarm_settings PRIVATE lumenfarm::warnings lumenfarm::sanitizers)

add_library(lumenfarm_film film.cpp)
add_library(lumenfarm::film ALIAS lumenfarm_film)
target_include_directories(lumenfarm_film PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lumenfarm_film PRIVATE lumenfarm::warnings lumenfarm::sanitizers)

# lumenfarm::core — the renderer library. Knows nothing of networking.
add_library(lumenfarm_core
  accel.cpp bsdf.cpp microfacet.cpp camera.cpp envmap.cpp image_io.cpp integrator.cpp lights.cpp sky.cpp
  obj_loader.cpp ply_loader.cpp serialized_loader.cpp path_tracer.cpp scene_loader.cpp shape.cpp texture.cpp
  vcm.cpp)
add_library(lumenfarm::core ALIAS lumenfarm_core)
target_include_directories(lumenfarm_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lumenfarm_core
  PUBLIC lumenfarm::settings lumenfarm::film lumenfarm::util TBB::tbb
  PRIVATE embree OpenEXR::OpenEXR PNG::PNG ZLIB::ZLIB JPEG::JPEG nlohmann_json::nlohmann_json spdlog::spdlog
          lumenfarm::warnings lumenfarm::sanitizers)
