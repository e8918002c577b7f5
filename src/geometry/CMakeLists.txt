# Embree 3 (not in runtime-only builds): closest points by rtcPointQuery (closest_point.cpp); the
# render layer's ray caster uses the same scenes (embree_scene.h). An external library only: the
# geometry layer still depends on core alone among our layers.
if(VECSET_RUNTIME_ONLY)
  vecset_library(NAME geometry DEPS vecset_core Eigen3::Eigen)
else()
  vecset_library(NAME geometry DEPS vecset_core Eigen3::Eigen embree DEFS VECSET_HAVE_EMBREE=1)
endif()
