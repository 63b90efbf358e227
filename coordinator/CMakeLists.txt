# lumenfarm::local — the in-process render loop, the report (its common part) and the
# output files (planned, written).
add_library(lumenfarm_local local_render.cpp outputs.cpp report.cpp progress.cpp)
add_library(lumenfarm::local ALIAS lumenfarm_local)
target_compile_definitions(lumenfarm_local PRIVATE LUMENFARM_VERSION="${PROJECT_VERSION}")
lumenfarm_headers(lumenfarm_local coordinator DIRS coordinator)
target_link_libraries(lumenfarm_local
  PUBLIC lumenfarm::core lumenfarm::util
  PUBLIC nlohmann_json::nlohmann_json
  PRIVATE lumenfarm::proto spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)

# lumenfarm::scheduler — the coordinator's logic (leases, sums, stop rules, report). No ZeroMQ.
add_library(lumenfarm_scheduler scheduler.cpp job_report.cpp checkpoint.cpp job_list.cpp)
add_library(lumenfarm::scheduler ALIAS lumenfarm_scheduler)
lumenfarm_headers(lumenfarm_scheduler coordinator DIRS coordinator)
target_link_libraries(lumenfarm_scheduler
  PUBLIC lumenfarm::proto lumenfarm::local lumenfarm::util nlohmann_json::nlohmann_json
  PRIVATE spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)
