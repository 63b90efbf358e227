# The worker session's unit tests: the fake transport, a fake device, a fake clock.
add_executable(test_worker main.cpp test_session.cpp test_assets.cpp)
target_include_directories(test_worker PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_worker PRIVATE lumenfarm::worker_session lumenfarm::proto
  Catch2::Catch2 lumenfarm::warnings lumenfarm::sanitizers)
catch_discover_tests(test_worker PROPERTIES TIMEOUT 60)
