vecset_library(NAME toy DEPS vecset_render vecset_io)
