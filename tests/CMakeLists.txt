# One Catch2 executable per source folder, discovered by CTest (STYLE.md rule 9).
add_subdirectory(core)
add_subdirectory(coordinator)
add_subdirectory(farm)
add_subdirectory(worker)
