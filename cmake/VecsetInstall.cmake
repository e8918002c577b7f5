# `cmake --install build --prefix P` installs the library as a CMake package:
#   P/include/vecset/{vecset.h,error.h,export.h,version.h}
#   P/lib/libvecset.so (with its version links)
#   P/lib/cmake/vecset/vecsetConfig.cmake, vecsetConfigVersion.cmake, vecsetTargets*.cmake
# A host then writes find_package(vecset 0.2 REQUIRED) and links vecset::vecset
# (examples/consumer/). The research header <vecset/lab.h> belongs to the vecset program and is
# not installed.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

install(TARGETS vecset_shared EXPORT vecsetTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_SOURCE_DIR}/include/vecset/vecset.h ${PROJECT_SOURCE_DIR}/include/vecset/error.h
              ${PROJECT_SOURCE_DIR}/include/vecset/export.h ${PROJECT_SOURCE_DIR}/include/vecset/version.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vecset)

set(_vecset_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/vecset)
install(EXPORT vecsetTargets NAMESPACE vecset:: DESTINATION ${_vecset_cmake_dir})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/vecsetConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/vecsetConfig.cmake
                              INSTALL_DESTINATION ${_vecset_cmake_dir})
# 0.x: a minor version may change the API, so only the same major.minor is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/vecsetConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/vecsetConfig.cmake ${PROJECT_BINARY_DIR}/vecsetConfigVersion.cmake
        DESTINATION ${_vecset_cmake_dir})
