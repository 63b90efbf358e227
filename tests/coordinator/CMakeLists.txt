# The coordinator's folder: the scheduler and checkpoints on a fake transport, the in-process
# loop, the outputs and the report (the last three also through the lumenfarm binary).
add_executable(test_coordinator main.cpp test_scheduler.cpp test_checkpoint.cpp
  test_local_render.cpp test_outputs.cpp test_cli_messages.cpp test_report.cpp
  test_jobs.cpp)
target_include_directories(test_coordinator PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_coordinator PRIVATE lumenfarm::scheduler lumenfarm::local Catch2::Catch2
  lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(test_coordinator PRIVATE
  LUMENFARM_TEST_SCENES="${PROJECT_SOURCE_DIR}/tests/scenes"
  LUMENFARM_BIN="$<TARGET_FILE:lumenfarm>")
add_dependencies(test_coordinator lumenfarm)
catch_discover_tests(test_coordinator PROPERTIES TIMEOUT 300)
