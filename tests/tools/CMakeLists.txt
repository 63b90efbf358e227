# The Python tool tests: each tests/tools/test_*.py (stdlib unittest) is one CTest test.
# Debian's python3 has the python3-numpy that deploy/install-deps.sh installs; a pyenv or venv
# python3 earlier in PATH may lack it (and the numpy tests would skip), so /usr/bin/python3 is
# the default (-DPython3_EXECUTABLE=... chooses another).
if(EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "python3 for the tool tests")
endif()
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(STATUS "python3 not found: the tool tests (tests/tools/test_*.py) are not registered")
  return()
endif()
file(GLOB tool_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
foreach(script ${tool_tests})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME tools.${name} COMMAND ${Python3_EXECUTABLE} ${script})
  set_tests_properties(tools.${name} PROPERTIES TIMEOUT 600
    ENVIRONMENT "LUMENFARM_BIN=$<TARGET_FILE:lumenfarm>"
    SKIP_REGULAR_EXPRESSION "numpy is not installed")
endforeach()
# the bad-input table runs this build's lumenfarm with time limits per case: alone
if(TEST tools.test_bad_inputs)
  set_tests_properties(tools.test_bad_inputs PROPERTIES RUN_SERIAL ON)
endif()
