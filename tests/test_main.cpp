#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/log.h"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  torch::manual_seed(0);
  vecset::log::set_level(vecset::log::Level::kWarn);
  return RUN_ALL_TESTS();
}
