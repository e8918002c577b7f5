# A program outside vecset's build that uses the installed library, as a host would:
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<vecset's install prefix>
#   cmake --build build-consumer && build-consumer/vecset_consumer models/vecset-tiny out/
# (tests/package/install_test.sh does exactly this against a fresh install.)
cmake_minimum_required(VERSION 3.18)
project(vecset_consumer LANGUAGES CXX)

find_package(vecset 0.2 REQUIRED)

add_executable(vecset_consumer main.cpp)
target_compile_features(vecset_consumer PRIVATE cxx_std_17)
target_link_libraries(vecset_consumer PRIVATE vecset::vecset)
