# Embree 3 (not in runtime-only builds): closest points by rtcPointQuery (closest_point.cpp); the
# render layer's ray caster uses the same scenes (embree_scene.h). An external library only: the
# geometry layer still depends on core alone among our layers.
if(VECSET_RUNTIME_ONLY)
  vecset_library(NAME geometry DEPS vecset_core Eigen3::Eigen)
else()
  vecset_library(NAME geometry DEPS vecset_core Eigen3::Eigen embree DEFS VECSET_HAVE_EMBREE=1)
endif()
# Nearest neighbours (metrics.cpp) by nanoflann's k-d tree in every build: a single header
# (libnanoflann-dev; a runtime-only machine can take it from the same .deb).
find_path(VECSET_NANOFLANN_HEADER nanoflann.hpp PATHS ${VECSET_THIRD_PARTY_INCLUDE})
if(NOT VECSET_NANOFLANN_HEADER)
  message(FATAL_ERROR "vecset needs nanoflann for nearest neighbours: install libnanoflann-dev (or "
                      "put nanoflann.hpp in one of VECSET_THIRD_PARTY_INCLUDE: ${VECSET_THIRD_PARTY_INCLUDE})")
endif()
target_include_directories(vecset_geometry SYSTEM PRIVATE ${VECSET_NANOFLANN_HEADER})
