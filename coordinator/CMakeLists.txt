# lumenfarm::local — the in-process render loop and the output files (planned, written).
add_library(lumenfarm_local local_render.cpp outputs.cpp)
add_library(lumenfarm::local ALIAS lumenfarm_local)
target_link_libraries(lumenfarm_local
  PUBLIC lumenfarm::core
  PUBLIC nlohmann_json::nlohmann_json
  PRIVATE spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)

# lumenfarm::scheduler — the coordinator's logic (leases, sums, stop rules, report). No ZeroMQ.
add_library(lumenfarm_scheduler scheduler.cpp report.cpp checkpoint.cpp)
add_library(lumenfarm::scheduler ALIAS lumenfarm_scheduler)
target_link_libraries(lumenfarm_scheduler
  PUBLIC lumenfarm::proto lumenfarm::local nlohmann_json::nlohmann_json
  PRIVATE spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)

# The farm's commands (embedded render, coordinator, submit, status) and the binary.
add_library(lumenfarm_farm farm.cpp)
add_library(lumenfarm::farm ALIAS lumenfarm_farm)
target_link_libraries(lumenfarm_farm
  PUBLIC lumenfarm::scheduler lumenfarm::net lumenfarm::worker
  PRIVATE spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)

add_executable(lumenfarm main.cpp)
target_compile_definitions(lumenfarm PRIVATE LUMENFARM_VERSION="${PROJECT_VERSION}")
target_link_libraries(lumenfarm PRIVATE lumenfarm::farm lumenfarm::local spdlog::spdlog
  lumenfarm::warnings lumenfarm::sanitizers)
