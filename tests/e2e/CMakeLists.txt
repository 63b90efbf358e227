# End to end: real coordinator, worker and client processes (the lumenfarm binary) on
# loopback and ipc, with kills, signals and timers.
add_executable(test_e2e main.cpp test_e2e.cpp test_survive.cpp test_jobs.cpp)
target_include_directories(test_e2e PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_e2e PRIVATE lumenfarm::scheduler lumenfarm::net lumenfarm::proto
  lumenfarm_proto_gen Catch2::Catch2 lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(test_e2e PRIVATE
  LUMENFARM_TEST_SCENES="${PROJECT_SOURCE_DIR}/tests/scenes"
  LUMENFARM_BIN="$<TARGET_FILE:lumenfarm>")
add_dependencies(test_e2e lumenfarm)
catch_discover_tests(test_e2e PROPERTIES TIMEOUT 120)
