vecset_library(NAME toy DEPS vecset_render)
