// Edit3D-Bench adapter: reads the benchmark's data layout, runs VecSet-Edit on every
// (object, prompt) and writes the predictions where the benchmark's own evaluation looks for
// them, with the one metric that needs no pretrained network and no Blender (the unedited-region
// Chamfer, the benchmark's recipe).
//
//   data/metadata.json                      [{dataset, source_model, prompt_1, prompt_2, prompt_3}]
//   data/<dataset>/<object>/source_model/model.glb
//   data/<dataset>/<object>/prompt_k/{2d_render,2d_edit,2d_mask}.png, 3d_edit_region.glb
// ->
//   <out>/<method>/<dataset>/<object>/prompt_k/edit.glb   (the layout of the benchmark's render.py)
//   <out>/<method>/<dataset>/<object>/prompt_k/result.json (figures, or the error)
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "edit/mesh_edit.h"
#include "sampling/pipeline.h"

namespace vecset::eval {

struct Edit3dSample {
  std::string dataset, object, prompt_dir, prompt;  // prompt_dir: "prompt_1" ...
  std::string dir;                                  // data/<dataset>/<object>
};

// Samples listed in <data>/metadata.json whose prompt folder holds 2d_edit.png and 2d_mask.png.
// Throws kNotFound / kCorrupt naming the file when metadata.json is missing or malformed.
std::vector<Edit3dSample> list_edit3d_samples(const std::string& data_root);

struct Edit3dOptions {
  std::string data_root, out_root, method = "vecset-edit";
  float azimuth_deg = 0.f, elevation_deg = 0.f;  // the edit view (the benchmark's front view)
  edit::EditOptions edit;                        // frame kBench is forced
  bool texture = false;                          // bake the source's colours back
  int limit = 0;                                 // 0: every sample
  int shard = 0, shards = 1;  // this process takes samples i with i % shards == shard
  bool run = true;            // false: summarise the results there are, list the missing ones
};

// Runs the samples (of this shard) without a result.json; returns the summary (mean unedited
// Chamfer, counts, errors, and which benchmark metrics are left to the benchmark's own evaluation).
nlohmann::json run_edit3d(sampling::Pipeline& pipeline, const Edit3dOptions& options,
                          const std::function<void(long, long, const std::string&)>& progress = {});

}  // namespace vecset::eval
