# Benchmarks print figures; they are never timed unit tests.
add_executable(bench_pt bench_pt.cpp)
target_link_libraries(bench_pt PRIVATE lumenfarm::core lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(bench_pt PRIVATE LUMENFARM_SCENES="${PROJECT_SOURCE_DIR}/scenes")

add_executable(bench_vcm bench_vcm.cpp)
target_link_libraries(bench_vcm PRIVATE lumenfarm::core lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(bench_vcm PRIVATE LUMENFARM_SCENES="${PROJECT_SOURCE_DIR}/scenes")
