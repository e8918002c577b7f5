file(GLOB _cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vecset/*.cpp)
add_executable(vecset ${_cli_srcs})
target_link_libraries(vecset PRIVATE vecset_train)
target_compile_options(vecset PRIVATE -Wall -Wextra -Wno-unused-parameter)
# -fPIC (not -fPIE) so that the shared precompiled header of the libraries stays valid.
  target_compile_options(vecset PRIVATE -fPIC)
vecset_use_pch(vecset)
# The program lands at build/vecset.
set_target_properties(vecset PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_definitions(vecset PRIVATE VECSET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
