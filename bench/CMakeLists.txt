# Benchmarks print figures; they are never timed unit tests.
add_executable(bench_pt bench_pt.cpp)
target_link_libraries(bench_pt PRIVATE lumenfarm::core lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(bench_pt PRIVATE LUMENFARM_SCENES="${PROJECT_SOURCE_DIR}/scenes")

add_executable(bench_vcm bench_vcm.cpp)
target_link_libraries(bench_vcm PRIVATE lumenfarm::core lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(bench_vcm PRIVATE LUMENFARM_SCENES="${PROJECT_SOURCE_DIR}/scenes")

# The coordinator's peak RSS with N fake workers flushing full frames (PROTOCOL.md, Memory).
add_executable(bench_farm_memory farm_memory.cpp)
target_link_libraries(bench_farm_memory PRIVATE lumenfarm::net lumenfarm::proto
  lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(bench_farm_memory PRIVATE
  LUMENFARM_SCENES="${PROJECT_SOURCE_DIR}/scenes" LUMENFARM_BIN="$<TARGET_FILE:lumenfarm>")
add_dependencies(bench_farm_memory lumenfarm)
if(LUMENFARM_BUILD_TESTS)
  # Fails if the coordinator's peak RSS passes its bound (16 workers, 1024x768 frames).
  add_test(NAME farm_coordinator_memory_16_workers_1024x768
           COMMAND bench_farm_memory --workers 16 --flushes 48)
  set_tests_properties(farm_coordinator_memory_16_workers_1024x768 PROPERTIES TIMEOUT 120)
endif()

# Load time, memory and iterations/s per algorithm for one scene (bench/bench_scenes.sh).
add_executable(bench_scene bench_scene.cpp)
target_link_libraries(bench_scene PRIVATE lumenfarm::core lumenfarm::warnings lumenfarm::sanitizers)

# A worker's per-iteration cost (tile rounding, packing) against the in-process renderer's.
add_executable(bench_farm_iteration farm_iteration.cpp)
target_link_libraries(bench_farm_iteration PRIVATE lumenfarm::proto lumenfarm::core
  lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(bench_farm_iteration PRIVATE LUMENFARM_SCENES="${PROJECT_SOURCE_DIR}/scenes")
