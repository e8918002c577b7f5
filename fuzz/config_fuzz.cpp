// The JSON configs of a model folder: the first byte picks the reader (VAE, DiT, DINOv2, image
// preprocessor, scheduler), the rest is the file, read as the loaders read it (fs::read_json, then
// from_json). Only vecset::Error is a clean refusal.
#include <vecset/error.h>

#include "core/fs.h"
#include "fuzz_common.h"
#include "model/config.h"
#include "sampling/scheduler_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string path = vecset::fuzz::write_input("config.json", data + 1, size - 1);
  namespace model = vecset::model;
  try {
    switch (data[0] % 5) {
      case 0:
        model::TripoSGVAEConfig::from_json(vecset::fs::read_json(path, "vae"), path).to_json();
        break;
      case 1:
        model::TripoSGDiTConfig::from_json(vecset::fs::read_json(path, "dit"), path).to_json();
        break;
      case 2:
        model::Dinov2Config::load(path);
        break;
      case 3:
        model::BitImageProcessorConfig::load(path);
        break;
      case 4:
        vecset::sampling::SchedulerConfig::load(path);
        break;
    }
  } catch (const vecset::Error&) {
  }
  return 0;
}
