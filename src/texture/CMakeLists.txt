vecset_library(NAME texture DEPS vecset_render)
