#include "eval/edit3d.h"

#include <chrono>
#include <cmath>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "edit/bake_edit.h"
#include "eval/metrics.h"
#include "io/mesh_io.h"

namespace vecset::eval {

std::vector<Edit3dSample> list_edit3d_samples(const std::string& root) {
  const std::string meta_path = fs::join(root, "metadata.json");
  const auto meta = fs::read_json(meta_path, "Edit3D-Bench metadata");
  VECSET_CHECK(meta.is_array(), ErrorCode::kCorrupt, meta_path,
               ": expected a list of {dataset, source_model, prompt_1, ...}");
  std::vector<Edit3dSample> out;
  for (size_t i = 0; i < meta.size(); ++i) {
    const auto& e = meta[i];
    VECSET_CHECK(e.is_object() && e.contains("dataset") && e.contains("source_model") &&
                     e["dataset"].is_string() && e["source_model"].is_string(),
                 ErrorCode::kCorrupt, meta_path, ": entry ", i,
                 " has no string fields dataset and source_model");
    Edit3dSample s;
    s.dataset = e["dataset"];
    s.object = e["source_model"];
    s.dir = fs::join(fs::join(root, s.dataset), s.object);
    for (int k = 1; k <= 9; ++k) {
      const std::string key = "prompt_" + std::to_string(k);
      const std::string pdir = fs::join(s.dir, key);
      if (!fs::is_dir(pdir) || !fs::exists(fs::join(pdir, "2d_edit.png")) ||
          !fs::exists(fs::join(pdir, "2d_mask.png")))
        continue;
      Edit3dSample p = s;
      p.prompt_dir = key;
      p.prompt = e.contains(key) && e[key].is_string() ? e[key].get<std::string>() : "";
      out.push_back(p);
    }
  }
  return out;
}

nlohmann::json run_edit3d(sampling::Pipeline& pipe, const Edit3dOptions& o,
                          const std::function<void(long, long, const std::string&)>& progress) {
  auto samples = list_edit3d_samples(o.data_root);
  if (o.limit > 0 && static_cast<int>(samples.size()) > o.limit) samples.resize(o.limit);
  edit::EditOptions eo = o.edit;
  eo.frame = sampling::FrameMode::kBench;  // bench meshes: x2 into the model frame
  VECSET_CHECK(o.shards >= 1 && o.shard >= 0 && o.shard < o.shards, ErrorCode::kUsage,
               "edit3d shard ", o.shard, " of ", o.shards, " does not exist");
  if (o.shards > 1) {
    std::vector<Edit3dSample> mine;
    for (size_t i = 0; i < samples.size(); ++i)
      if (static_cast<int>(i % static_cast<size_t>(o.shards)) == o.shard)
        mine.push_back(samples[i]);
    samples = std::move(mine);
  }
  nlohmann::json summary = {{"format", "vecset-edit3d/1"},
                            {"data_root", o.data_root},
                            {"predictions", fs::join(o.out_root, o.method)},
                            {"samples", samples.size()},
                            {"errors", nlohmann::json::array()},
                            {"missing", nlohmann::json::array()}};
  double sum = 0;
  int64_t measured = 0;
  long done = 0;
  for (const auto& s : samples) {
    const std::string name = s.dataset + "/" + s.object + "/" + s.prompt_dir;
    const std::string odir = fs::join(
        fs::join(fs::join(fs::join(o.out_root, o.method), s.dataset), s.object), s.prompt_dir);
    const std::string result_path = fs::join(odir, "result.json");
    nlohmann::json r;
    if (fs::exists(result_path)) {
      r = fs::read_json(result_path, "Edit3D-Bench result");
    } else if (!o.run) {
      summary["missing"].push_back(name);
      continue;
    } else {
      r = {{"sample", name}, {"prompt", s.prompt}};
      const auto t0 = std::chrono::steady_clock::now();
      try {
        const std::string pdir = fs::join(s.dir, s.prompt_dir);
        edit::EditInputs in;
        in.mesh_path = fs::join(fs::join(s.dir, "source_model"), "model.glb");
        const std::string src_view = fs::join(pdir, "2d_render.png");
        if (fs::exists(src_view)) in.source_view_path = src_view;
        in.edited_view_path = fs::join(pdir, "2d_edit.png");
        in.mask_path = fs::join(pdir, "2d_mask.png");
        in.azimuth_deg = o.azimuth_deg;
        in.elevation_deg = o.elevation_deg;
        const auto job = edit::load_edit_job(in);
        auto out = edit::run_edit(pipe, job, eo);
        if (o.texture) r["texture"] = edit::bake_edit_result(job, &out).to_json();
        fs::make_dirs(odir);
        edit::write_edited_mesh(out, fs::join(odir, "edit.glb"));
        if (out.report.contains("keep_source")) r["keep_source"] = out.report["keep_source"];
        const std::string region_path = fs::join(pdir, "3d_edit_region.glb");
        if (fs::exists(region_path)) {
          const auto region = io::read_mesh(region_path, "3d_edit_region.glb");
          const auto cd = unedited_chamfer(job.mesh, out.edited, &region);
          r["unedited_chamfer"] =
              std::isfinite(cd.chamfer) ? nlohmann::json(cd.chamfer) : nlohmann::json(nullptr);
        } else {
          r["unedited_chamfer"] = nullptr;
          r["note"] = "no 3d_edit_region.glb: the unedited Chamfer needs it";
        }
        r["edit"] = out.report["edit"];
      } catch (const Error& e) {
        r["error"] = e.what();
        log::warn("edit3d ", name, ": ", e.what());
      }
      r["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      fs::make_dirs(odir);
      fs::write_json_atomic(result_path, r);
    }
    if (r.contains("error")) summary["errors"].push_back({{"sample", name}, {"error", r["error"]}});
    if (r.contains("unedited_chamfer") && r["unedited_chamfer"].is_number()) {
      sum += r["unedited_chamfer"].get<double>();
      ++measured;
    }
    if (progress) progress(++done, static_cast<long>(samples.size()), name);
  }
  summary["unedited_chamfer"] =
      measured ? nlohmann::json(sum / static_cast<double>(measured)) : nlohmann::json(nullptr);
  summary["unedited_chamfer_samples"] = measured;
  summary["left_to_the_benchmark"] =
      "PSNR/SSIM/LPIPS (M), FID, DINO-I and CLIP-T compare Blender Cycles renders and need "
      "pretrained networks: run the benchmark's render.py and evaluation on the edit.glb files";
  return summary;
}

}  // namespace vecset::eval
