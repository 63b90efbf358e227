# `lumenfarm study` on the smoke plan (tests/study/smoke.json: 32x24 Cornell box, budgets
# under a second, K-best at most 3 runs; ~30 s on 2 cores): the CSVs' columns and rows and
# every plot (check_study.py). Plots need Debian's python3-matplotlib.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME study_smoke
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_smoke.sh $<TARGET_FILE:lumenfarm>
                 ${CMAKE_CURRENT_BINARY_DIR}/smoke ${Python3_EXECUTABLE})
set_tests_properties(study_smoke PROPERTIES TIMEOUT 180)
# A plan key the format does not have is an error naming the key and the file.
add_test(NAME study_plan_unknown_key
         COMMAND $<TARGET_FILE:lumenfarm> study ${CMAKE_CURRENT_SOURCE_DIR}/bad_key.json
                 --out ${CMAKE_CURRENT_BINARY_DIR}/bad)
set_tests_properties(study_plan_unknown_key PROPERTIES
  PASS_REGULAR_EXPRESSION "bad_key.json: throughput.budget is not a plan key" TIMEOUT 30)
# `render --devices`: a core in two devices is refused before anything runs.
add_test(NAME render_devices_overlap
         COMMAND $<TARGET_FILE:lumenfarm> render ${PROJECT_SOURCE_DIR}/scenes/cornell-box.json
                 --devices 0:0 --out ${CMAKE_CURRENT_BINARY_DIR}/overlap.exr)
set_tests_properties(render_devices_overlap PROPERTIES
  PASS_REGULAR_EXPRESSION "--devices: core 0 is in two devices" TIMEOUT 30)
# A section given as a list: its second entry's mistake is named.
add_test(NAME study_plan_bad_error
         COMMAND $<TARGET_FILE:lumenfarm> study ${CMAKE_CURRENT_SOURCE_DIR}/bad_error.json
                 --out ${CMAKE_CURRENT_BINARY_DIR}/bad)
set_tests_properties(study_plan_bad_error PROPERTIES
  PASS_REGULAR_EXPRESSION "bad_error.json: error\\[1\\].seconds or iterations: give exactly one of the two"
  TIMEOUT 30)
