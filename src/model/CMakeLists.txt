# The headers include core only; the loaders read with io, the VAE samples with geometry.
vecset_library(NAME model DEPS vecset_core PRIVATE_DEPS vecset_io vecset_geometry)
