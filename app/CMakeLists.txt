# lumenfarm::app — the farm's commands (embedded render, coordinator, submit, status, jobs, cancel): the
# one library that wires the worker, the coordinator and the transports together.
add_library(lumenfarm_app farm.cpp jobs_client.cpp study.cpp study_plan.cpp)
add_library(lumenfarm::app ALIAS lumenfarm_app)
lumenfarm_headers(lumenfarm_app app DIRS app)
target_link_libraries(lumenfarm_app
  PUBLIC lumenfarm::scheduler lumenfarm::local
  PRIVATE lumenfarm::http lumenfarm::worker lumenfarm::net lumenfarm::core lumenfarm::proto spdlog::spdlog
          lumenfarm::warnings lumenfarm::sanitizers)
# `lumenfarm study` runs this script for its plots (LUMENFARM_PLOT_SCRIPT overrides it).
target_compile_definitions(lumenfarm_app PRIVATE
  LUMENFARM_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/tools/plot_study.py")

# The `lumenfarm` binary: parses the command line and runs a command.
add_executable(lumenfarm main.cpp usage.cpp)
target_compile_definitions(lumenfarm PRIVATE LUMENFARM_VERSION="${PROJECT_VERSION}")
target_link_libraries(lumenfarm PRIVATE lumenfarm::app lumenfarm::http lumenfarm::worker lumenfarm::net
  lumenfarm::local spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)
