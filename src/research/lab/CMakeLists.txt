# The research commands of the vecset program (<vecset/lab.h>). An object library: each command
# registers itself from a static initializer, which a static archive would leave out of the program.
file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vecset_lab OBJECT ${_srcs})
target_link_libraries(vecset_lab PUBLIC vecset_train vecset_api)
target_include_directories(vecset_lab PRIVATE ${PROJECT_SOURCE_DIR}/src/research)
target_compile_options(vecset_lab PRIVATE -Wall -Wextra -Wno-unused-parameter)
set_target_properties(vecset_lab PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_definitions(vecset_lab PRIVATE VECSET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
vecset_use_pch(vecset_lab UNITY)
