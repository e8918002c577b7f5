# vecset_api: the public library (<vecset/vecset.h>). The product layers are linked PRIVATE, so a
# program that links vecset_api compiles against include/ alone: an include of an internal header
# does not build.
file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vecset_api STATIC ${_srcs})
target_include_directories(vecset_api PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(vecset_api PRIVATE vecset_edit vecset_texture)
target_compile_options(vecset_api PRIVATE -Wall -Wextra -Wno-unused-parameter)
set_target_properties(vecset_api PROPERTIES POSITION_INDEPENDENT_CODE ON)
vecset_use_pch(vecset_api)
