# One Catch2 executable per source folder, discovered by CTest (STYLE.md rule 9). Tests may
# include any folder: each adds the repository root to its own include path.
add_subdirectory(core)
add_subdirectory(coordinator)
add_subdirectory(farm)

