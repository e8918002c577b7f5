vecset_library(NAME toy DEPS vecset_render PRIVATE_DEPS vecset_io)
