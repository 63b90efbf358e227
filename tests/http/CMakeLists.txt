# The status page's folder: its parts on a fake transport and a loopback port (Catch2), and
# the real processes with a headless browser and promtool (test_status_page.py).
add_executable(test_http main.cpp test_http.cpp)
target_include_directories(test_http PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_http PRIVATE lumenfarm::http lumenfarm::png lumenfarm::core
  lumenfarm::scheduler PkgConfig::HTTPLIB Catch2::Catch2 lumenfarm::warnings
  lumenfarm::sanitizers)
catch_discover_tests(test_http PROPERTIES TIMEOUT 120)

# A coordinator with --http and two workers on loopback, a page in Debian's chromium
# (skipped, saying so, where it is not installed) and `promtool check metrics`.
if(EXISTS /usr/bin/python3)
  add_test(NAME http.status_page COMMAND /usr/bin/python3
           ${CMAKE_CURRENT_SOURCE_DIR}/test_status_page.py)
  set_tests_properties(http.status_page PROPERTIES TIMEOUT 120
    ENVIRONMENT "LUMENFARM_BIN=$<TARGET_FILE:lumenfarm>;LUMENFARM_TEST_OUT=${CMAKE_CURRENT_BINARY_DIR}/status_page"
    SKIP_REGULAR_EXPRESSION "SKIPPED:" RUN_SERIAL ON)  # timing: a browser beside a job
endif()
