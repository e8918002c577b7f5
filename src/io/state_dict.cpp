#include "io/state_dict.h"

#include <map>
#include <set>
#include <sstream>

#include "core/error.h"

namespace vecset::io {

std::string shape_str(const std::vector<int64_t>& shape) {
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < shape.size(); ++i) os << (i ? ", " : "") << shape[i];
  os << "]";
  return os.str();
}

namespace {
std::vector<std::pair<std::string, torch::Tensor>> named_tensors(const torch::nn::Module& module) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : module.named_parameters(true)) out.emplace_back(p.key(), p.value());
  for (const auto& b : module.named_buffers(true)) out.emplace_back(b.key(), b.value());
  return out;
}
}  // namespace

std::vector<KeyShape> state_dict_shapes(const torch::nn::Module& module) {
  std::vector<KeyShape> out;
  for (const auto& [name, t] : named_tensors(module)) out.push_back({name, t.sizes().vec()});
  return out;
}

int64_t count_parameters(const torch::nn::Module& module) {
  int64_t n = 0;
  for (const auto& p : module.parameters(true)) n += p.numel();
  return n;
}

std::vector<std::pair<std::string, torch::Tensor>> state_dict(const torch::nn::Module& module) {
  return named_tensors(module);
}

void load_state_dict_strict(torch::nn::Module& module, const SafeTensors& file,
                            const std::string& prefix) {
  auto targets = named_tensors(module);
  std::set<std::string> expected;
  std::vector<std::string> missing, mismatched;
  for (const auto& [name, t] : targets) {
    const std::string key = prefix + name;
    expected.insert(key);
    if (!file.contains(key)) {
      missing.push_back(key + " " + shape_str(t.sizes().vec()));
      continue;
    }
    const auto& info = file.info(key);
    if (info.shape != t.sizes().vec())
      mismatched.push_back(key + ": file has " + shape_str(info.shape) + ", model expects " +
                           shape_str(t.sizes().vec()));
  }
  std::vector<std::string> unexpected;
  for (const auto& info : file.tensors()) {
    if (info.name.compare(0, prefix.size(), prefix) != 0) continue;
    if (!expected.count(info.name)) unexpected.push_back(info.name + " " + shape_str(info.shape));
  }
  if (!missing.empty() || !unexpected.empty() || !mismatched.empty()) {
    std::ostringstream os;
    os << "checkpoint " << file.path() << " does not match the model (" << missing.size()
       << " missing, " << unexpected.size() << " unexpected, " << mismatched.size()
       << " mis-shaped keys)";
    auto list = [&](const char* title, const std::vector<std::string>& keys) {
      for (const auto& k : keys) os << "\n  " << title << ": " << k;
    };
    list("missing", missing);
    list("unexpected", unexpected);
    list("mis-shaped", mismatched);
    fail(ErrorCode::kCorrupt, os.str());
  }
  torch::NoGradGuard no_grad;
  for (auto& [name, t] : targets) {
    torch::Tensor src = file.load(prefix + name, t.scalar_type());
    t.copy_(src.to(t.device()));
  }
}

}  // namespace vecset::io
