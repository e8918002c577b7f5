#include "train/toy_data.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <thread>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/safetensors.h"
#include "toy/samples.h"
#include "toy/world.h"

namespace vecset::train {

nlohmann::json ToyDataOptions::to_json() const {
  return {{"seed_begin", seed_begin},           {"count", count},
          {"surface_points", surface_points},   {"near_points", near_points},
          {"uniform_points", uniform_points},   {"image_size", image_size},
          {"mesh_resolution", mesh_resolution}, {"shard_size", shard_size},
          {"max_yaw_deg", max_yaw_deg},         {"min_tilt_deg", min_tilt_deg},
          {"max_tilt_deg", max_tilt_deg}};
}

toy::WorldOptions ToyDataOptions::world() const {
  toy::WorldOptions w;
  w.max_yaw_deg = max_yaw_deg;
  w.min_tilt_deg = min_tilt_deg;
  w.max_tilt_deg = max_tilt_deg;
  return w;
}

ToyDataOptions ToyDataOptions::from_json(const nlohmann::json& j, const std::string& what) {
  ToyDataOptions o;
  try {
    o.seed_begin = j.at("seed_begin").get<uint64_t>();
    o.count = j.at("count").get<int64_t>();
    o.surface_points = j.at("surface_points").get<int>();
    o.near_points = j.at("near_points").get<int>();
    o.uniform_points = j.at("uniform_points").get<int>();
    o.image_size = j.at("image_size").get<int>();
    o.mesh_resolution = j.at("mesh_resolution").get<int>();
    o.shard_size = j.at("shard_size").get<int64_t>();
    // Data written before the turn options existed: v1-v2.2's world.
    o.max_yaw_deg = j.value("max_yaw_deg", 34.f);
    o.min_tilt_deg = j.value("min_tilt_deg", 0.f);
    o.max_tilt_deg = j.value("max_tilt_deg", 0.f);
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorCode::kCorrupt, what, ": bad toy data options (", e.what(), ")");
  }
  return o;
}

ToyData sample_toy_shapes(uint64_t first, int64_t count, const ToyDataOptions& o) {
  VECSET_CHECK(count > 0, ErrorCode::kUsage, "toy data: count must be positive");
  const int64_t S = count;
  ToyData d;
  d.surface = torch::empty({S, o.surface_points, 6}, torch::kFloat16);
  d.near = torch::empty({S, o.near_points, 4}, torch::kFloat16);
  d.uniform = torch::empty({S, o.uniform_points, 4}, torch::kFloat16);
  d.images = torch::empty({S, o.image_size, o.image_size, 3}, torch::kUInt8);
  d.seeds.resize(S);
  d.families.resize(S);
  d.world = o.world();
  toy::SampleOptions so;
  so.surface_points = o.surface_points;
  so.near_points = o.near_points;
  so.uniform_points = o.uniform_points;
  so.image_size = o.image_size;
  so.mesh_resolution = o.mesh_resolution;
  so.image = true;
  std::atomic<int64_t> next{0};
  std::mutex err_mutex;
  std::string error;
  auto work = [&] {
    for (;;) {
      const int64_t i = next++;
      if (i >= S) return;
      try {
        const uint64_t seed = first + static_cast<uint64_t>(i);
        toy::TrainingSample s = toy::make_training_sample(seed, 0, so, d.world);
        d.seeds[i] = seed;
        d.families[i] = s.family;
        d.surface[i].copy_(s.surface);
        d.near[i].copy_(torch::cat({s.near_points, s.near_sdf.unsqueeze(1)}, 1));
        d.uniform[i].copy_(torch::cat({s.uniform_points, s.uniform_sdf.unsqueeze(1)}, 1));
        auto img =
            torch::from_blob(s.image.data.data(), {o.image_size, o.image_size, 3}, torch::kFloat32);
        d.images[i].copy_((img * 255.f).round().clamp(0, 255).to(torch::kUInt8));
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(err_mutex);
        if (error.empty()) error = e.what();
        next = S;
        return;
      }
    }
  };
  const int W = std::max(1, o.workers);
  if (W == 1) {
    work();
  } else {
    std::vector<std::thread> threads;
    for (int w = 0; w < W; ++w) threads.emplace_back(work);
    for (auto& t : threads) t.join();
  }
  VECSET_CHECK(error.empty(), ErrorCode::kRuntime, "toy data: sampling failed: ", error);
  return d;
}

namespace {
void check_train_range(const ToyDataOptions& o) {
  VECSET_CHECK(o.count > 0 && o.seed_begin + static_cast<uint64_t>(o.count) <= toy::kTrainSeedEnd,
               ErrorCode::kUsage, "toy data: training seeds [", o.seed_begin, ", ",
               o.seed_begin + o.count, ") must lie in [0, ", toy::kTrainSeedEnd,
               ") so that they never overlap evaluation seeds");
}

std::string shard_name(int64_t k) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "shard_%05lld.safetensors", static_cast<long long>(k));
  return buf;
}
}  // namespace

ToyData generate_toy_data(const ToyDataOptions& o) {
  check_train_range(o);
  return sample_toy_shapes(o.seed_begin, o.count, o);
}

void write_toy_data(const std::string& dir, const ToyDataOptions& o) {
  check_train_range(o);
  VECSET_CHECK(o.shard_size > 0, ErrorCode::kUsage, "toy data: shard size must be positive");
  fs::make_dirs(dir);
  const std::string index_path = fs::join(dir, "index.json");
  if (fs::exists(index_path)) {
    auto old = ToyDataOptions::from_json(fs::read_json(index_path, "toy data index")["options"],
                                         index_path);
    VECSET_CHECK(old.to_json() == o.to_json(), ErrorCode::kUsage, index_path,
                 ": the folder holds data made with other options (", old.to_json().dump(),
                 "); use another folder");
  }
  const int64_t shards = (o.count + o.shard_size - 1) / o.shard_size;
  nlohmann::json index;
  index["format"] = kToyDataFormat;
  index["options"] = o.to_json();
  index["shards"] = nlohmann::json::array();
  for (int64_t k = 0; k < shards; ++k) index["shards"].push_back(shard_name(k));
  fs::write_json_atomic(index_path, index);
  log::Progress progress("toy data", shards, 0.0);
  for (int64_t k = 0; k < shards; ++k) {
    const std::string path = fs::join(dir, shard_name(k));
    const int64_t first = k * o.shard_size, n = std::min(o.shard_size, o.count - first);
    if (fs::exists(path)) {
      io::SafeTensors st(path);
      if (st.contains("seeds") && st.info("seeds").numel() == n) {
        progress.step(k + 1, "kept " + path);
        continue;
      }
    }
    ToyData d = sample_toy_shapes(o.seed_begin + first, n, o);
    nlohmann::json fam = d.families;
    std::vector<int64_t> seeds(d.seeds.begin(), d.seeds.end());
    io::save_safetensors(path,
                         {{"surface", d.surface},
                          {"near", d.near},
                          {"uniform", d.uniform},
                          {"images", d.images},
                          {"seeds", torch::tensor(seeds, torch::kInt64)}},
                         {{"format", kToyDataFormat}, {"families", fam.dump()}});
    progress.step(k + 1, path);
  }
}

ToyDataOptions ToyData::options_like() const {
  ToyDataOptions d;
  d.surface_points = static_cast<int>(surface.size(1));
  d.near_points = static_cast<int>(near.size(1));
  d.uniform_points = static_cast<int>(uniform.size(1));
  d.image_size = static_cast<int>(images.size(1));
  d.max_yaw_deg = world.max_yaw_deg;
  d.min_tilt_deg = world.min_tilt_deg;
  d.max_tilt_deg = world.max_tilt_deg;
  return d;
}

ToyData concat(const std::vector<ToyData>& parts) {
  VECSET_CHECK(!parts.empty(), ErrorCode::kUsage, "toy data: nothing to concatenate");
  ToyData d;
  d.world = parts.front().world;
  std::vector<torch::Tensor> s, n, u, im;
  for (const auto& p : parts) {
    s.push_back(p.surface);
    n.push_back(p.near);
    u.push_back(p.uniform);
    im.push_back(p.images);
    d.seeds.insert(d.seeds.end(), p.seeds.begin(), p.seeds.end());
    d.families.insert(d.families.end(), p.families.begin(), p.families.end());
  }
  d.surface = torch::cat(s, 0);
  d.near = torch::cat(n, 0);
  d.uniform = torch::cat(u, 0);
  d.images = torch::cat(im, 0);
  return d;
}

ToyData read_toy_data(const std::string& dir) {
  const std::string index_path = fs::join(dir, "index.json");
  auto index = fs::read_json(index_path, "toy data index");
  VECSET_CHECK(index.value("format", "") == kToyDataFormat, ErrorCode::kCorrupt, index_path,
               ": expected format ", kToyDataFormat);
  const auto options = ToyDataOptions::from_json(index.at("options"), index_path);
  std::vector<ToyData> parts;
  for (const auto& name : index.at("shards")) {
    const std::string path = fs::join(dir, name.get<std::string>());
    fs::require_file(path, "toy data shard (run `vecset train data` to finish the cache)");
    io::SafeTensors st(path);
    ToyData d;
    d.surface = st.load_raw("surface");
    d.near = st.load_raw("near");
    d.uniform = st.load_raw("uniform");
    d.images = st.load_raw("images");
    d.world = options.world();
    auto seeds = st.load("seeds", torch::kInt64);
    for (int64_t i = 0; i < seeds.numel(); ++i)
      d.seeds.push_back(static_cast<uint64_t>(seeds[i].item<int64_t>()));
    auto fam = nlohmann::json::parse(st.metadata().at("families"));
    d.families = fam.get<std::vector<std::string>>();
    VECSET_CHECK(d.families.size() == d.seeds.size() && d.surface.size(0) == seeds.numel(),
                 ErrorCode::kCorrupt, path, ": inconsistent shard");
    parts.push_back(std::move(d));
  }
  ToyData all = concat(parts);
  for (uint64_t s : all.seeds)
    VECSET_CHECK(s < toy::kTrainSeedEnd, ErrorCode::kCorrupt, dir, ": seed ", s,
                 " is outside the training range");
  return all;
}

}  // namespace vecset::train
