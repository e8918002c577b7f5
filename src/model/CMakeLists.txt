vecset_library(NAME model DEPS vecset_io vecset_geometry)
