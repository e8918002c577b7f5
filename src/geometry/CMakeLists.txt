vecset_library(NAME geometry DEPS vecset_core Eigen3::Eigen)
