cmake_minimum_required(VERSION 3.22)
project(lumenfarm VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(LUMENFARM_SANITIZE "Build our own code with ASan and UBSan" OFF)
option(LUMENFARM_WERROR "Treat warnings as errors" OFF)
option(LUMENFARM_BUILD_TESTS "Build the Catch2 tests" ON)
option(LUMENFARM_BUILD_BENCH "Build the benchmarks" ON)

# Debian 12's packages, found through their CMake configs (pkg-config where none ships).
find_package(embree 3 CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(fmt CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(PNG REQUIRED)
find_package(ZLIB REQUIRED)  # serialized meshes (core/serialized_loader.cpp)
find_package(JPEG REQUIRED)  # libjpeg62-turbo-dev; FindJPEG gives JPEG::JPEG
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HWLOC REQUIRED IMPORTED_TARGET hwloc)
find_package(cppzmq CONFIG REQUIRED)
# The status page's HTTP server (http/): Debian's cpp-httplib, a compiled library with a
# pkg-config file and no CMake config.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(Protobuf REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-256 of the job's files (libssl-dev)

# Warnings and sanitizers are INTERFACE targets linked only into our own code.
add_library(lumenfarm_warnings INTERFACE)
target_compile_options(lumenfarm_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wno-missing-field-initializers $<$<BOOL:${LUMENFARM_WERROR}>:-Werror>)
add_library(lumenfarm::warnings ALIAS lumenfarm_warnings)

add_library(lumenfarm_sanitizers INTERFACE)
if(LUMENFARM_SANITIZE)
  target_compile_options(lumenfarm_sanitizers INTERFACE -fsanitize=address,undefined
    -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(lumenfarm_sanitizers INTERFACE -fsanitize=address,undefined)
endif()
add_library(lumenfarm::sanitizers ALIAS lumenfarm_sanitizers)

# Layers (README.md, "Layout"): a folder includes only its own headers and those of the
# folders below it. A library sees the repository's headers through a folder of its own in
# the build tree, layers/VIEW, of links to the folders (DIRS) or single headers (FILES) it
# owns; linking a library puts its view on the include path. A header of a library that a
# target does not link is then not found, and its #include fails to compile.
# tools/check_layers.py checks the same order on the sources and on the link lines.
function(lumenfarm_headers target view)
  cmake_parse_arguments(PARSE_ARGV 2 arg "" "" "DIRS;FILES")
  set(root ${PROJECT_BINARY_DIR}/layers/${view})
  foreach(path IN LISTS arg_DIRS arg_FILES)
    get_filename_component(parent ${root}/${path} DIRECTORY)
    file(MAKE_DIRECTORY ${parent})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${path} ${root}/${path} SYMBOLIC)
  endforeach()
  target_include_directories(${target} PUBLIC ${root})
endfunction()

# Bottom to top; a folder links only the ones above it in this list.
add_subdirectory(util)
add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(net)
add_subdirectory(worker)
add_subdirectory(coordinator)
add_subdirectory(http)
add_subdirectory(app)

if(LUMENFARM_BUILD_TESTS)
  enable_testing()
  find_package(Catch2 2 CONFIG REQUIRED)
  include(Catch)
  add_subdirectory(tests)
endif()
if(LUMENFARM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
