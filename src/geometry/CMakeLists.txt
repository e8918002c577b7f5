vecset_library(NAME geometry DEPS vecset_io Eigen3::Eigen)
