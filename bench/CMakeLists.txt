# Google Benchmark programs mirror src/: bench/<layer>_bench.cpp -> bench_<layer>.
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${_benches})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE vecset_train benchmark::benchmark benchmark::benchmark_main)
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # -fPIC (not -fPIE) so that the shared precompiled header of the libraries stays valid.
  target_compile_options(${name} PRIVATE -fPIC)
  vecset_use_pch(${name})
endforeach()
