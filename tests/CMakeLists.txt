# One Catch2 executable per source layer (core, proto, worker, coordinator, http) and one for the
# end-to-end tests of the real processes (e2e), discovered by CTest (STYLE.md rule 9). Tests may
# include any folder: each adds the repository root to its own include path.
add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(worker)
add_subdirectory(coordinator)
add_subdirectory(http)
add_subdirectory(e2e)
add_subdirectory(tools)
add_subdirectory(study)
add_subdirectory(deploy)

# Dependencies run one way (README.md, "Layout"): the includes and the link lines.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME layers
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tools/check_layers.py
                 --root ${PROJECT_SOURCE_DIR})

# Every tracked C++ file as .clang-format says (tools/check_format.sh; clang-format 14 from
# Debian). Skipped where clang-format is not installed (deploy/install-deps.sh installs it).
find_program(CLANG_FORMAT clang-format)
if(CLANG_FORMAT)
  add_test(NAME format COMMAND bash ${PROJECT_SOURCE_DIR}/tools/check_format.sh ${PROJECT_SOURCE_DIR})
else()
  message(STATUS "clang-format not found: the format test is not registered")
endif()
