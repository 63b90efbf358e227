# The wire: the codec, the exact film and its frames, the content hash.
add_executable(test_proto main.cpp test_codec.cpp test_assets.cpp)
target_include_directories(test_proto PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_proto PRIVATE lumenfarm::proto lumenfarm_proto_gen
  Catch2::Catch2 lumenfarm::warnings lumenfarm::sanitizers)
target_compile_definitions(test_proto PRIVATE
  LUMENFARM_TEST_SCENES="${PROJECT_SOURCE_DIR}/tests/scenes")
catch_discover_tests(test_proto PROPERTIES TIMEOUT 120)
