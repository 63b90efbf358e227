# lumenfarm::worker — device binding (hwloc) and the worker's iteration loop.
add_library(lumenfarm_worker device.cpp worker.cpp)
add_library(lumenfarm::worker ALIAS lumenfarm_worker)
lumenfarm_headers(lumenfarm_worker worker DIRS worker)
target_compile_definitions(lumenfarm_worker PRIVATE LUMENFARM_VERSION="${PROJECT_VERSION}")
target_link_libraries(lumenfarm_worker
  PUBLIC lumenfarm::proto
  PRIVATE lumenfarm::core lumenfarm::net lumenfarm::util PkgConfig::HWLOC spdlog::spdlog
          Threads::Threads lumenfarm::warnings lumenfarm::sanitizers)
