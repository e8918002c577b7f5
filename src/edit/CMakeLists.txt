vecset_library(NAME edit DEPS vecset_sampling vecset_render vecset_texture)
