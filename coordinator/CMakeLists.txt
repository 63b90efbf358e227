# lumenfarm::local — the in-process render loop; the `lumenfarm` command.
add_library(lumenfarm_local local_render.cpp)
add_library(lumenfarm::local ALIAS lumenfarm_local)
target_link_libraries(lumenfarm_local
  PUBLIC lumenfarm::core
  PUBLIC nlohmann_json::nlohmann_json
  PRIVATE spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)

add_executable(lumenfarm main.cpp)
target_compile_definitions(lumenfarm PRIVATE LUMENFARM_VERSION="${PROJECT_VERSION}")
target_link_libraries(lumenfarm PRIVATE lumenfarm::local spdlog::spdlog
  lumenfarm::warnings lumenfarm::sanitizers)
