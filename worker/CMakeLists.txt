# lumenfarm::worker_session — the worker's protocol state machine (session.h): proto only,
# with the fetch of a job's files into the worker's cache (asset_fetch.h, asset_cache.h),
# no ZeroMQ, no renderer, no clock.
add_library(lumenfarm_worker_session session.cpp asset_cache.cpp asset_fetch.cpp)
add_library(lumenfarm::worker_session ALIAS lumenfarm_worker_session)
lumenfarm_headers(lumenfarm_worker_session worker DIRS worker)
target_link_libraries(lumenfarm_worker_session
  PUBLIC lumenfarm::proto
  PRIVATE spdlog::spdlog lumenfarm::warnings lumenfarm::sanitizers)

# lumenfarm::worker — device binding (hwloc), the CPU device loop and RunWorker.
add_library(lumenfarm_worker device.cpp worker.cpp)
add_library(lumenfarm::worker ALIAS lumenfarm_worker)
lumenfarm_headers(lumenfarm_worker worker DIRS worker)
target_compile_definitions(lumenfarm_worker PRIVATE LUMENFARM_VERSION="${PROJECT_VERSION}")
target_link_libraries(lumenfarm_worker
  PUBLIC lumenfarm::proto
  PRIVATE lumenfarm::worker_session lumenfarm::core lumenfarm::net lumenfarm::util PkgConfig::HWLOC spdlog::spdlog
          Threads::Threads lumenfarm::warnings lumenfarm::sanitizers)
