# vecset_library(NAME <layer> DEPS <targets...> [PRIVATE_DEPS <targets...>] [DEFS <definitions...>]):
# one static library per folder of src/, built from every .cpp in it. Dependencies point one way
# (src/CMakeLists.txt; scripts/check_layers.py checks every include). DEPS are the ones the layer's
# headers include (a dependent gets them too); PRIVATE_DEPS those only its .cpp files use. The
# research tier's folders (src/research/<layer>) are included as "<layer>/..." too.
function(vecset_library)
  cmake_parse_arguments(ARG "" "NAME" "DEPS;PRIVATE_DEPS;DEFS" ${ARGN})
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  set(_target vecset_${ARG_NAME})
  if(NOT _srcs)
    # A layer with headers only so far.
    add_library(${_target} INTERFACE)
    target_include_directories(${_target} INTERFACE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/include)
    target_link_libraries(${_target} INTERFACE ${ARG_DEPS})
    target_compile_definitions(${_target} INTERFACE ${ARG_DEFS})
    return()
  endif()
  add_library(${_target} STATIC ${_srcs})
  target_include_directories(${_target} PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/include)
  if(CMAKE_CURRENT_SOURCE_DIR MATCHES "/src/research/")
    target_include_directories(${_target} PUBLIC ${PROJECT_SOURCE_DIR}/src/research)
  endif()
  target_include_directories(${_target} SYSTEM PUBLIC ${VECSET_THIRD_PARTY_INCLUDE})
  target_link_libraries(${_target} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_definitions(${_target} PUBLIC ${ARG_DEFS})
  target_compile_options(${_target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set_target_properties(${_target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  vecset_use_pch(${_target} UNITY)
endfunction()

# Every target shares the one precompiled header of vecset_core (LibTorch, JSON, STL): building it
# once per build folder instead of once per target saves minutes on a small machine. Only the files
# that parse LibTorch use it (VECSET_TORCH_SOURCES, from scripts/torch_sources.py at configure time):
# loading the 600 MB header costs a file that does not need it 5-15 s on a 2-core machine. With
# VECSET_UNITY_BUILD (on by default) a library's LibTorch files are also compiled
# VECSET_UNITY_BATCH at a time, one header load and one set of LibTorch template instances per
# batch (docs/conventions.md, "Build"); the other files stay one per compiler run.
option(VECSET_UNITY_BUILD "compile each library's LibTorch sources in batches (unity build)" ON)
set(VECSET_UNITY_BATCH 4 CACHE STRING "LibTorch sources per unity batch")
function(vecset_use_pch target)
  if(NOT target STREQUAL "vecset_core")
    target_precompile_headers(${target} REUSE_FROM vecset_core)
  endif()
  if(NOT VECSET_TORCH_SOURCES)
    return()
  endif()
  cmake_parse_arguments(ARG "UNITY" "" "" ${ARGN})
  set(_unity OFF)
  if(ARG_UNITY AND VECSET_UNITY_BUILD)
    set(_unity ON)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH
                                               UNITY_BUILD_BATCH_SIZE ${VECSET_UNITY_BATCH})
  endif()
  get_target_property(_srcs ${target} SOURCES)
  foreach(_src ${_srcs})
    if(_src MATCHES "^\\$<")
      continue()
    endif()
    get_filename_component(_abs ${_src} ABSOLUTE)
    if(NOT _abs IN_LIST VECSET_TORCH_SOURCES)
      set_source_files_properties(${_src} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
      if(_unity)
        set_source_files_properties(${_src} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
      endif()
    endif()
  endforeach()
endfunction()
