add_executable(test_farm main.cpp test_codec.cpp test_scheduler.cpp test_checkpoint.cpp
  test_e2e.cpp test_survive.cpp)
target_include_directories(test_farm PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_farm PRIVATE lumenfarm::scheduler lumenfarm::worker lumenfarm::net
  lumenfarm::proto
  lumenfarm_proto_gen
  Catch2::Catch2 lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(test_farm PRIVATE
  LUMENFARM_TEST_SCENES="${PROJECT_SOURCE_DIR}/tests/scenes"
  LUMENFARM_BIN="$<TARGET_FILE:lumenfarm>")
add_dependencies(test_farm lumenfarm)
catch_discover_tests(test_farm PROPERTIES TIMEOUT 120)
