vecset_library(NAME core DEPS ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json Threads::Threads ${CMAKE_DL_LIBS})
target_precompile_headers(vecset_core PRIVATE <torch/torch.h> <nlohmann/json.hpp> <string> <vector>)
