vecset_library(NAME train DEPS vecset_eval)
