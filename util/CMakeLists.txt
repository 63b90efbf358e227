# lumenfarm::util — facts about the machine and this process (memory, CPUs), the input-file
# checks and the usage error. The bottom layer: the standard library only.
add_library(lumenfarm_util memory.cpp file_access.cpp process.cpp)
add_library(lumenfarm::util ALIAS lumenfarm_util)
lumenfarm_headers(lumenfarm_util util DIRS util)
target_link_libraries(lumenfarm_util PRIVATE lumenfarm::warnings lumenfarm::sanitizers)
