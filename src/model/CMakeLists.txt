vecset_library(NAME model DEPS vecset_io)
