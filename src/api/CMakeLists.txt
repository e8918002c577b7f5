# The public library (<vecset/vecset.h>), from one set of objects in two forms:
#   vecset_api     static, for the vecset program, the server and the tests in this build;
#   vecset_shared  libvecset.so, the installed library (vecset::vecset): the product layers and
#                  LibTorch's inline code linked in hidden, only VECSET_API exported (vecset.map).
# The product layers are linked PRIVATE, so a program that links either compiles against include/
# alone: an include of an internal header does not build.
file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vecset_api_objects OBJECT ${_srcs})
target_include_directories(vecset_api_objects PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
target_link_libraries(vecset_api_objects PRIVATE vecset_edit vecset_texture)
target_compile_definitions(vecset_api_objects PRIVATE VECSET_BUILDING_LIBRARY=1)
target_compile_options(vecset_api_objects PRIVATE -Wall -Wextra -Wno-unused-parameter)
set_target_properties(vecset_api_objects PROPERTIES POSITION_INDEPENDENT_CODE ON
                                                    CXX_VISIBILITY_PRESET hidden
                                                    VISIBILITY_INLINES_HIDDEN ON)
vecset_use_pch(vecset_api_objects UNITY)

add_library(vecset_api STATIC $<TARGET_OBJECTS:vecset_api_objects>)
target_include_directories(vecset_api PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
target_link_libraries(vecset_api PRIVATE vecset_edit vecset_texture)

add_library(vecset_shared SHARED $<TARGET_OBJECTS:vecset_api_objects>)
add_library(vecset::vecset ALIAS vecset_shared)
target_include_directories(vecset_shared PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:include>)
target_link_libraries(vecset_shared PRIVATE vecset_edit vecset_texture)
# --exclude-libs: nothing of the static product layers is exported; the version script keeps the
# dynamic table to the vecset:: API (no std:: or LibTorch template code that a host could bind to).
target_link_options(vecset_shared PRIVATE "LINKER:--exclude-libs,ALL"
                    "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/vecset.map"
                    "LINKER:--no-undefined")
set_target_properties(vecset_shared PROPERTIES OUTPUT_NAME vecset EXPORT_NAME vecset
                      VERSION ${PROJECT_VERSION}
                      SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
                      LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vecset.map)
