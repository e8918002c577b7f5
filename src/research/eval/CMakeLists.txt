vecset_library(NAME eval DEPS vecset_edit vecset_texture vecset_toy PRIVATE_DEPS vecset_io)
