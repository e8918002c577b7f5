# The vecset program: the product commands over the public library only (vecset_api: include/
# and nothing of src/), plus the research tier's commands (vecset_lab, <vecset/lab.h>).
file(GLOB _cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vecset/*.cpp)

# vecset serve (apps/serve/, docs/api.md): the HTTP server over the public library, on Debian's
# cpp-httplib (a compiled library: its pkg-config flags give the ABI it was built with).
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
endif()
if(HTTPLIB_FOUND)
  file(GLOB _serve_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/serve/*.cpp)
  add_library(vecset_serve STATIC ${_serve_srcs})
  target_include_directories(vecset_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(vecset_serve PUBLIC vecset_api PkgConfig::HTTPLIB
                                            nlohmann_json::nlohmann_json Threads::Threads)
  target_compile_options(vecset_serve PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set(VECSET_HAVE_SERVE ON PARENT_SCOPE)
else()
  message(STATUS "cpp-httplib not found: vecset serve is not built")
  list(FILTER _cli_srcs EXCLUDE REGEX "cmd_serve\\.cpp$")
endif()

add_executable(vecset ${_cli_srcs} $<TARGET_OBJECTS:vecset_lab>)
# The research objects' libraries are linked, not used: their include paths (src/) stay out of the
# program's, which sees include/ and the CLI11 header only.
target_link_libraries(vecset PRIVATE vecset_api $<LINK_ONLY:vecset_train>)
if(HTTPLIB_FOUND)
  target_link_libraries(vecset PRIVATE vecset_serve)
  target_compile_definitions(vecset PRIVATE VECSET_HAVE_SERVE=1
                                            VECSET_WEB_DIR="${PROJECT_SOURCE_DIR}/web")
endif()
target_compile_options(vecset PRIVATE -Wall -Wextra -Wno-unused-parameter)
# The program lands at build/vecset.
set_target_properties(vecset PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# The library examples (examples/): built with every build so that they keep compiling, from
# include/ alone.
add_executable(edit_with_the_library ${PROJECT_SOURCE_DIR}/examples/edit_with_the_library.cpp)
target_link_libraries(edit_with_the_library PRIVATE vecset_shared)
target_compile_options(edit_with_the_library PRIVATE -Wall -Wextra)
add_executable(minimal_edit ${PROJECT_SOURCE_DIR}/examples/minimal_edit.cpp)
target_link_libraries(minimal_edit PRIVATE vecset_shared)
