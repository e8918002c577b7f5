cmake_minimum_required(VERSION 3.18)
# The version is stated once, in include/vecset/version.h.
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/vecset/version.h _vecset_version_lines
     REGEX "^#define VECSET_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(_line ${_vecset_version_lines})
  string(REGEX MATCH "VECSET_VERSION_([A-Z]+) ([0-9]+)" _ ${_line})
  set(_vecset_${CMAKE_MATCH_1} ${CMAKE_MATCH_2})
endforeach()
project(vecset VERSION ${_vecset_MAJOR}.${_vecset_MINOR}.${_vecset_PATCH} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(VECSET_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VECSET_BUILD_BENCH "Build the Google Benchmark programs" ON)
# A runtime-only build needs LibTorch and header-only libraries alone (for machines without the
# Debian -dev packages of Embree, assimp and friends; tinygltf, nlohmann_json, Eigen and stb are
# headers and can come from the same .deb files): glTF is still read by tinygltf, OBJ/PLY by
# readers of our own, and rendering and closest points use our own BVHs.
option(VECSET_RUNTIME_ONLY "Build without Embree/assimp/GoogleTest/benchmark" OFF)

find_package(Torch REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
# tinygltf: the shared library when Debian's package provides it, else its header (src/io).
find_package(TinyGLTF QUIET)

# libjpeg-turbo decodes JPEG (stb_image's JPEG decoder has undefined behaviour on corrupt data);
# a runtime-only build without it falls back to stb_image.
if(NOT VECSET_RUNTIME_ONLY)
  find_package(JPEG REQUIRED)
else()
  find_package(JPEG QUIET)
endif()

if(NOT VECSET_RUNTIME_ONLY)
  find_package(embree 3 REQUIRED)
  set(VECSET_HAVE_ASSIMP 1)
  find_package(assimp REQUIRED)
else()
  set(VECSET_BUILD_TESTS OFF)
  set(VECSET_BUILD_BENCH OFF)
endif()

# Header-only third-party search paths (stb, tinygltf, nanoflann, CLI11, httplib).
set(VECSET_THIRD_PARTY_INCLUDE /usr/include/stb CACHE STRING "extra include dirs for header-only libs")

# The sources that parse LibTorch (the others build without its precompiled header).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  execute_process(COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/torch_sources.py
                          ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE _torch_sources RESULT_VARIABLE _torch_sources_rc
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(_torch_sources_rc EQUAL 0)
    string(REPLACE "\n" ";" VECSET_TORCH_SOURCES "${_torch_sources}")
  endif()
endif()

include(cmake/VecsetTarget.cmake)

add_subdirectory(src)
add_subdirectory(apps)
include(cmake/VecsetInstall.cmake)
if(VECSET_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(VECSET_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()
