// Training data of vecset-tiny: toy-world shapes sampled once (surface points with normals, SDF
// samples near the surface and uniform in the cube, the front condition image) and kept in
// memory, or cached to a folder of shards so that several runs reuse them.
//
//   ToyData generate_toy_data(options)       in memory (workers threads)
//   write_toy_data(dir, options)             dir/index.json + dir/shard_NNNNN.safetensors;
//                                            resumable (complete shards are kept)
//   ToyData read_toy_data(dir)               the whole cache in memory
//
// Seeds: shapes use seeds [seed_begin, seed_begin + count), which must lie in the training range
// [0, toy::kTrainSeedEnd): evaluation seeds (>= toy::kEvalSeedBase) are never trained on.
// Storage: float16 coordinates/normals/SDF (about 0.1 MB per shape at the defaults), uint8 RGB.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "toy/world.h"

namespace vecset::train {

constexpr const char* kToyDataFormat = "vecset-toy-train/1";

struct ToyDataOptions {
  uint64_t seed_begin = 0;
  int64_t count = 4000;
  int surface_points = 4096;
  int near_points = 4096;  // split evenly over the sigmas 0.005, 0.02, 0.05
  int uniform_points = 2048;
  int image_size = 64;
  int mesh_resolution = 64;
  int workers = 1;
  int64_t shard_size = 256;
  // The turn of each shape (toy::WorldOptions): yaw uniform in +-max_yaw_deg, tilt uniform in
  // [min_tilt_deg, max_tilt_deg]. vecset-tiny v1-v2.2: +-34 and no tilt (front views); v3: +-180
  // and -10..40 (any side, the elevations the editor offers).
  float max_yaw_deg = 34.f;
  float min_tilt_deg = 0.f;
  float max_tilt_deg = 0.f;
  toy::WorldOptions world() const;

  nlohmann::json to_json() const;
  static ToyDataOptions from_json(const nlohmann::json& j, const std::string& what);
};

struct ToyData {
  torch::Tensor surface;  // [S, Ns, 6] float16: xyz, unit outward normal
  torch::Tensor near;     // [S, Nn, 4] float16: xyz, sdf (negative inside)
  torch::Tensor uniform;  // [S, Nu, 4] float16
  torch::Tensor images;   // [S, H, W, 3] uint8, front view
  std::vector<uint64_t> seeds;
  std::vector<std::string> families;
  toy::WorldOptions world;  // the options the shapes were generated with
  int64_t size() const { return static_cast<int64_t>(seeds.size()); }
  // Options that sample more shapes like these (point counts, image size, turn), e.g. the
  // held-out validation shapes of a run.
  ToyDataOptions options_like() const;
};

// Shapes of seeds [first, first + count) (no seed range check: evaluation uses this too).
ToyData sample_toy_shapes(uint64_t first, int64_t count, const ToyDataOptions& options);
ToyData generate_toy_data(const ToyDataOptions& options);
void write_toy_data(const std::string& dir, const ToyDataOptions& options);
ToyData read_toy_data(const std::string& dir);

// Concatenation along the shape axis.
ToyData concat(const std::vector<ToyData>& parts);

}  // namespace vecset::train
