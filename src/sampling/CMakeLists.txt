vecset_library(NAME sampling DEPS vecset_model)
