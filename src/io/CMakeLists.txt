vecset_library(NAME io DEPS vecset_core)
