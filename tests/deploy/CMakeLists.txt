# The deployment tests (tests/deploy/): the Slurm batch script on a real two-node Slurm
# cluster started on this machine (test_slurm.sh, as root; it skips with exit code 77 and a
# message when not root or without slurm-wlm and munge), submit --client-id across a
# coordinator restart (test_client_id.py, any user), and the Kubernetes manifests
# (test_kubernetes.py: schema validation with kubernetes-validate from PyPI in a virtual
# environment, and every lumenfarm command line in deploy/ against the binary).
add_test(NAME deploy.slurm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_slurm.sh)
set_tests_properties(deploy.slurm PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77
  ENVIRONMENT "LUMENFARM_BIN=$<TARGET_FILE:lumenfarm>")
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME deploy.kubernetes
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_kubernetes.py)
set_tests_properties(deploy.kubernetes PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77
  ENVIRONMENT "LUMENFARM_BIN=$<TARGET_FILE:lumenfarm>;LUMENFARM_K8S_VENV=${CMAKE_BINARY_DIR}/deploy-venv")
# submit --client-id across a coordinator restart, without Slurm (any user).
add_test(NAME deploy.client_id
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_client_id.py)
set_tests_properties(deploy.client_id PROPERTIES TIMEOUT 180
  ENVIRONMENT "LUMENFARM_BIN=$<TARGET_FILE:lumenfarm>")
