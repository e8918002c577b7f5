vecset_library(NAME sampling DEPS vecset_model vecset_geometry)
