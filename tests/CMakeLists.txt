# Tests mirror src/: tests/<layer>/*_test.cpp, one executable per layer. Test names carry their
# tier as a label: unit (fast, no data), parity (golden data), e2e (whole commands).
include(GoogleTest)
function(vecset_test_dir layer)
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*_test.cpp)
  if(NOT _srcs)
    return()
  endif()
  add_executable(test_${layer} ${_srcs} ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp)
  target_link_libraries(test_${layer} PRIVATE vecset_${layer} GTest::gtest GTest::gmock)
  target_include_directories(test_${layer} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(test_${layer} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # -fPIC (not -fPIE) so that the shared precompiled header of the libraries stays valid.
  target_compile_options(test_${layer} PRIVATE -fPIC)
  vecset_use_pch(test_${layer})
  target_compile_definitions(test_${layer} PRIVATE
    VECSET_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
    VECSET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    VECSET_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    VECSET_BINARY="${PROJECT_BINARY_DIR}/vecset")
  # Labels come from the test-suite name prefix: Unit*, Parity*, E2E*.
  gtest_discover_tests(test_${layer} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 1200)
endfunction()
foreach(layer core io model sampling geometry render toy edit texture eval train)
  vecset_test_dir(${layer})
endforeach()
