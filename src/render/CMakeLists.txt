# Embree, where the build has it, comes with vecset_geometry (VECSET_HAVE_EMBREE, embree_scene.h).
vecset_library(NAME render DEPS vecset_geometry)
