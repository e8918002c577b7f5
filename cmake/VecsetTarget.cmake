# vecset_library(NAME <layer> DEPS <targets...> [DEFS <definitions...>]): one static library per folder of src/, built from
# every .cpp in it. Dependencies point one way: core <- io <- geometry <- render <- toy;
# io <- model <- sampling <- edit; render <- texture; edit/texture/toy <- eval <- train.
function(vecset_library)
  cmake_parse_arguments(ARG "" "NAME" "DEPS;DEFS" ${ARGN})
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
  target_include_directories(${_target} SYSTEM PUBLIC ${VECSET_THIRD_PARTY_INCLUDE})
  target_link_libraries(${_target} PUBLIC ${ARG_DEPS})
  target_compile_definitions(${_target} PUBLIC ${ARG_DEFS})
  target_compile_options(${_target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set_target_properties(${_target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  vecset_use_pch(${_target})
endfunction()

# Every target shares the one precompiled header of vecset_core (LibTorch, JSON, STL): building it
# once per build folder instead of once per target saves minutes on a small machine.
function(vecset_use_pch target)
  if(NOT target STREQUAL "vecset_core")
    target_precompile_headers(${target} REUSE_FROM vecset_core)
  endif()
endfunction()
