# The headers use sampling, io and the toy world; the trainers call the evaluation.
vecset_library(NAME train DEPS vecset_sampling vecset_io vecset_toy PRIVATE_DEPS vecset_eval)
