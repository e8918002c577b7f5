#include "eval/bench_run.h"

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/json_field.h"
#include "core/log.h"
#include "core/plot.h"
#include "edit/bake_edit.h"
#include "edit/mesh_edit.h"
#include "eval/toy_edit.h"
#include "geometry/frame.h"
#include "io/mesh_io.h"
#include "render/camera.h"
#include "render/renderer.h"
#include "sampling/pipeline.h"
#include "texture/bake.h"
#include "texture/measure.h"
#include "toy/cases.h"

namespace vecset::eval {

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr const char* kRunFormat = "vecset-bench-run/1";

const std::vector<std::string> kMetrics = {"unedited_chamfer",
                                           "unedited_surface_chamfer",
                                           "edited_chamfer_to_target",
                                           "selection_precision",
                                           "selection_recall",
                                           "psnr_masked",
                                           "ssim_masked",
                                           "seconds",
                                           "peak_rss_mb"};

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

json number(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}

// The geometry scores of one result; the two directions of the surface Chamfer as details.
void put_geometry(json& j, const CaseGeometryScore& s) {
  j["unedited_chamfer"] = number(s.unedited.chamfer);
  j["unedited_surface_chamfer"] = number(s.unedited_surface.chamfer);
  j["edited_chamfer_to_target"] = number(s.edited.chamfer);
  j["unedited_surface_directions"] = {{"source_to_result", number(s.unedited_surface.a_to_b)},
                                      {"result_to_source", number(s.unedited_surface.b_to_a)}};
}

struct MethodResult {
  geometry::Mesh mesh;  // benchmark frame
  bool has_selection = false;
  edit::TokenSet selected;
  torch::Tensor query_points;            // [1, T, 3] model frame
  std::optional<edit::KeptSource> kept;  // benchmark frame, when the edit kept the source
  json details = json::object();
};

void require_front_view(const toy::ToyCase& c, const std::string& method) {
  VECSET_CHECK(c.view.azimuth_deg == 0.f && c.view.elevation_deg == 0.f, ErrorCode::kUnsupported,
               "bench method ", method, " needs front-view cases (azimuth and elevation 0); case ",
               c.name, " has azimuth ", c.view.azimuth_deg, ", elevation ", c.view.elevation_deg);
}

edit::EditOptions edit_options(const BenchRunOptions& o, sampling::Pipeline& pipe,
                               edit::Preset preset) {
  edit::EditOptions e;
  e.params = edit::preset_params(pipe, preset);
  e.params.edit_seed = o.seed;
  edit::set_params(e.params, o.edit_params);
  e.frame = sampling::FrameMode::kBench;
  e.encode.surface_points = o.surface_points;
  e.encode.seed = o.seed;
  e.extract.resolutions = sampling::resolution_ladder(o.resolution);
  e.mask_patch_threshold = o.mask_threshold;
  return e;
}

MethodResult run_method(const std::string& m, const toy::ToyCase& c, sampling::Pipeline& pipe,
                        const BenchRunOptions& o) {
  MethodResult r;
  const auto bench_frame = sampling::choose_frame(c.source_mesh, sampling::FrameMode::kBench);
  if (m == "roundtrip") {
    auto e = edit_options(o, pipe, edit::Preset::kPaper);
    r.mesh = toy_roundtrip(pipe, c, e.encode, e.extract);
    return r;
  }
  if (m == "regenerate") {
    require_front_view(c, m);
    auto e = edit_options(o, pipe, edit::Preset::kPaper);
    sampling::GenerateOptions g;
    g.seed = o.seed;
    g.steps = e.params.num_steps;
    g.guidance = e.params.edit_guidance;
    g.extract = e.extract;
    auto gen = pipe.generate(c.edited_view, g);
    r.mesh = geometry::transformed(gen.decoded.mesh, bench_frame.to_user());
    return r;
  }
  edit::Preset preset = m == "full-official" ? edit::Preset::kOfficial : edit::Preset::kPaper;
  auto e = edit_options(o, pipe, preset);
  if (m == "repaint") {
    e.params.use_pruning = false;
    e.editable_override = [](const sampling::EncodedMesh& enc) {
      edit::TokenSet all(static_cast<size_t>(enc.latents.size(1)));
      for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int64_t>(i);
      return all;
    };
  } else if (m == "oracle-box") {
    require_front_view(c, m);
    e.params.use_pruning = false;
    e.editable_override = [&c](const sampling::EncodedMesh& enc) {
      return tokens_inside(c.region_mesh, points_of(enc.query_points), 1.f / toy::kModelScale);
    };
  } else if (m == "seeding") {
    e.params.use_gating = false;
    e.params.use_pruning = false;
  } else if (m == "seeding-gating") {
    e.params.use_pruning = false;
  } else if (m != "full" && m != "full-official") {
    fail(ErrorCode::kUsage, "unknown bench method ", m);
  }
  auto out = edit::run_edit(pipe, toy_edit_job(c), e);
  r.mesh = std::move(out.edited);
  r.kept = std::move(out.kept_source);
  r.has_selection = true;
  r.selected = out.result.editable;
  r.query_points = out.query_points;
  r.details = {{"tokens", out.report["edit"]["tokens"]},
               {"dit_forwards", out.report["edit"]["dit_forwards"]},
               {"statistics_bytes_peak", out.report["edit"]["statistics_bytes_peak"]},
               {"explicit_maps_bytes", out.report["edit"]["explicit_maps_bytes"]}};
  return r;
}

std::string pair_path(const BenchRunOptions& o, const std::string& name, const std::string& m,
                      const char* ext) {
  return fs::join(fs::join(o.work_dir, name), m + ext);
}

render::Camera thumb_camera(const toy::ToyCase& c, int size) {
  return edit::view_camera(toy_edit_job(c).inputs, size, size);
}

// The result baked with the source's colours and I_E, scored on the unedited pixels of the 16
// benchmark views (the edit region's silhouette excluded), against the source.
void score_texture(const toy::ToyCase& c, MethodResult& r, const BenchRunOptions& o, json& j) {
  const auto cam =
      edit::view_camera(toy_edit_job(c).inputs, c.edited_view.width, c.edited_view.height);
  texture::BakeOptions bo;
  bo.frame_scale = toy::kModelScale;  // benchmark frame -> model frame
  texture::BakeStats stats;
  const auto baked = edit::bake_result(c.source_mesh, r.mesh, r.kept ? &*r.kept : nullptr,
                                       c.edited_view, cam, bo, &stats);
  std::vector<Image> masks;
  render::RenderOptions ro;
  for (const auto& view : render::benchmark_views(o.texture_view_size))
    masks.push_back(render::render(c.region_mesh, view, ro).mask);
  texture::PreservationOptions po;
  po.size = o.texture_view_size;
  po.supersample = 1;
  po.masks = &masks;
  const auto pm = texture::measure_preservation(baked, c.source_mesh, po);
  j["psnr_masked"] = number(pm.psnr_masked);
  j["ssim_masked"] = number(pm.ssim_masked);
  j["bake"] = stats.to_json();
}

// A work folder's run.json: {"format": kRunFormat, "options": {...}}, else kCorrupt naming it.
json read_run_json(const std::string& path) {
  const json have = fs::read_json(path, "bench work folder run.json");
  const bool ours = have.is_object() && have.contains("format") && have["format"] == kRunFormat;
  VECSET_CHECK(ours, ErrorCode::kCorrupt, path, ": not a bench work folder (format ",
               have.is_object() && have.contains("format") ? have["format"].dump() : "missing",
               "; expected \"", kRunFormat, "\")");
  VECSET_CHECK(have.contains("options") && have["options"].is_object(), ErrorCode::kCorrupt, path,
               ": field 'options' is missing or not an object");
  return have["options"];
}

void check_run_folder(const BenchRunOptions& o) {
  fs::make_dirs(o.work_dir);
  const std::string path = fs::join(o.work_dir, "run.json");
  const json want = o.to_json();
  if (fs::exists(path)) {
    const json have = read_run_json(path);
    for (const auto& [k, v] : want.items())
      VECSET_CHECK(have.contains(k) && have[k] == v, ErrorCode::kUsage, "the work folder ",
                   o.work_dir, " holds results made with another ", k, " (",
                   have.contains(k) ? have[k].dump() : "none", ", now ", v.dump(),
                   "): use another --work folder or remove it");
    return;
  }
  fs::write_json_atomic(path, json{{"format", kRunFormat}, {"options", want}});
}

}  // namespace

const std::vector<std::string>& bench_method_names() {
  static const std::vector<std::string> names = {"roundtrip",  "regenerate",   "repaint",
                                                 "oracle-box", "seeding",      "seeding-gating",
                                                 "full",       "full-official"};
  return names;
}

std::vector<std::string> parse_bench_methods(const std::string& list) {
  if (list == "all") return bench_method_names();
  std::vector<std::string> out;
  std::stringstream ss(list);
  std::string m;
  const auto& known = bench_method_names();
  while (std::getline(ss, m, ',')) {
    if (m.empty()) continue;
    if (std::find(known.begin(), known.end(), m) == known.end()) {
      std::string all;
      for (const auto& k : known) all += (all.empty() ? "" : ", ") + k;
      fail(ErrorCode::kUsage, "--methods: unknown method '", m, "' (known: ", all, ", or all)");
    }
    if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(m);
  }
  VECSET_CHECK(!out.empty(), ErrorCode::kUsage, "--methods: no method given");
  return out;
}

json BenchRunOptions::to_json() const {
  json j = {{"cases_dir", cases_dir},
            {"model_dir", model_dir},
            {"seed", seed},
            {"resolution", resolution},
            {"mask_threshold", mask_threshold},
            {"surface_points", surface_points},
            {"chamfer_samples", chamfer.samples},
            {"chamfer_voxel", chamfer.voxel},
            {"chamfer_seed", chamfer.seed},
            {"texture", texture},
            {"texture_view_size", texture_view_size}};
  // Recorded only when given, so that work folders of runs without overrides stay valid.
  if (!edit_params.empty()) j["edit_params"] = edit_params;
  return j;
}

BenchRunOptions read_run_folder(const std::string& work_dir) {
  const std::string path = fs::join(work_dir, "run.json");
  fs::require_file(path, "--work (a folder that `vecset bench run` or its shards wrote)");
  const json j = read_run_json(path);
  const std::string what = path + " options";
  BenchRunOptions o;
  // Every field but edit_params must be there; each is read only when it fits its member.
  auto field = [&](const char* key, auto& out) {
    VECSET_CHECK(j.contains(key) && !j[key].is_null(), ErrorCode::kCorrupt, what, ": field '", key,
                 "' is missing");
    read_field(j, key, out, what);
  };
  field("cases_dir", o.cases_dir);
  field("model_dir", o.model_dir);
  field("seed", o.seed);
  field("resolution", o.resolution);
  field("mask_threshold", o.mask_threshold);
  field("surface_points", o.surface_points);
  field("chamfer_samples", o.chamfer.samples);
  field("chamfer_voxel", o.chamfer.voxel);
  field("chamfer_seed", o.chamfer.seed);
  field("texture", o.texture);
  field("texture_view_size", o.texture_view_size);
  if (j.contains("edit_params")) {
    VECSET_CHECK(j["edit_params"].is_object(), ErrorCode::kCorrupt, what,
                 ": field 'edit_params' has the wrong type (", j["edit_params"].dump(),
                 "; expected an object of numbers)");
    for (const auto& [name, value] : j["edit_params"].items())
      o.edit_params[name] = detail::json_number<double>(value, "edit_params." + name, what);
  }
  o.work_dir = work_dir;
  // What a run of these options would record: a folder written by another version is refused.
  VECSET_CHECK(o.to_json() == j, ErrorCode::kCorrupt, path,
               ": options this version does not read back exactly");
  return o;
}

std::vector<std::string> methods_with_results(const BenchRunOptions& o) {
  const auto names = toy::list_toy_cases(o.cases_dir);
  std::vector<std::string> out;
  for (const auto& m : bench_method_names())
    for (const auto& n : names)
      if (fs::exists(pair_path(o, n, m, ".json"))) {
        out.push_back(m);
        break;
      }
  return out;
}

int run_bench(const BenchRunOptions& o,
              const std::function<void(long, long, const std::string&)>& progress) {
  VECSET_CHECK(o.shards >= 1 && o.shard >= 0 && o.shard < o.shards, ErrorCode::kUsage,
               "bench shard ", o.shard, " of ", o.shards, " does not exist");
  VECSET_CHECK(!o.methods.empty(), ErrorCode::kUsage, "bench run: no method");
  // A bad value would otherwise become every pair's recorded error.
  edit::check_params(edit::Preset::kOfficial, o.edit_params);
  const auto names = toy::list_toy_cases(o.cases_dir);
  check_run_folder(o);
  std::vector<std::pair<size_t, std::string>> todo;
  for (size_t i = 0; i < names.size(); ++i) {
    if (static_cast<int>(i % static_cast<size_t>(o.shards)) != o.shard) continue;
    for (const auto& m : o.methods)
      if (!fs::exists(pair_path(o, names[i], m, ".json"))) todo.emplace_back(i, m);
  }
  if (todo.empty()) return 0;
  sampling::Pipeline pipe(o.model_dir);
  toy::ToyCase c;
  size_t loaded = names.size();
  long done = 0;
  for (const auto& [i, m] : todo) {
    if (loaded != i) {
      c = toy::read_toy_case(fs::join(o.cases_dir, names[i]));
      loaded = i;
      fs::make_dirs(fs::join(o.work_dir, names[i]));
    }
    json j = {{"case", names[i]}, {"method", m}};
    const auto t0 = Clock::now();
    try {
      MethodResult r = run_method(m, c, pipe, o);
      const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
      VECSET_CHECK(!r.mesh.empty(), ErrorCode::kRuntime, "the result decoded to an empty surface");
      const auto s = score_toy_case(c, r.mesh, o.chamfer);
      put_geometry(j, s);
      if (r.has_selection) {
        const auto relevant =
            tokens_inside(c.region_mesh, points_of(r.query_points), 1.f / toy::kModelScale);
        const auto sel = selection_score(r.selected, relevant);
        j["selection_precision"] = number(sel.precision);
        j["selection_recall"] = number(sel.recall);
        j["selected_tokens"] = sel.selected;
        j["relevant_tokens"] = sel.relevant;
      } else {
        j["selection_precision"] = j["selection_recall"] = nullptr;
      }
      if (o.texture) score_texture(c, r, o, j);
      j["seconds"] = secs;
      j["peak_rss_mb"] = peak_rss_mb();
      j["details"] = r.details;
      if (r.kept) j["details"]["keep_source"] = r.kept->to_json();
      io::write_glb(pair_path(o, names[i], m, ".glb"), r.mesh);
      write_png(pair_path(o, names[i], m, ".png"),
                edit::render_shaded(r.mesh, thumb_camera(c, o.thumbnail)));
    } catch (const Error& e) {
      // The pair is done (a resumed run does not retry it); the error is part of the result.
      j["error"] = e.what();
      j["seconds"] = std::chrono::duration<double>(Clock::now() - t0).count();
      log::warn("bench ", names[i], " ", m, ": ", e.what());
    }
    fs::write_json_atomic(pair_path(o, names[i], m, ".json"), j);
    if (progress) progress(++done, static_cast<long>(todo.size()), names[i] + " " + m);
  }
  return static_cast<int>(done);
}

int rescore_bench(const BenchRunOptions& o) {
  check_run_folder(o);
  const auto names = toy::list_toy_cases(o.cases_dir);
  int scored = 0;
  for (const auto& n : names) {
    std::optional<toy::ToyCase> c;
    for (const auto& m : o.methods) {
      const auto path = pair_path(o, n, m, ".json");
      const auto glb = pair_path(o, n, m, ".glb");
      if (!fs::exists(path) || !fs::exists(glb)) continue;
      json j = fs::read_json(path, "bench result");
      if (j.contains("error")) continue;
      if (!c) c = toy::read_toy_case(fs::join(o.cases_dir, n));
      const auto s = score_toy_case(*c, io::read_mesh(glb, "bench result mesh"), o.chamfer);
      put_geometry(j, s);
      fs::write_json_atomic(path, j);
      ++scored;
    }
  }
  return scored;
}

json collect_bench(const BenchRunOptions& o) {
  const auto names = toy::list_toy_cases(o.cases_dir);
  json out = {{"format", "vecset-bench/1"}, {"options", o.to_json()},   {"methods_run", o.methods},
              {"cases", json::object()},    {"missing", json::array()}, {"errors", json::array()}};
  std::map<std::string, std::map<std::string, json>> found;  // case -> method -> result
  for (const auto& n : names)
    for (const auto& m : o.methods) {
      const auto path = pair_path(o, n, m, ".json");
      if (!fs::exists(path)) {
        out["missing"].push_back(n + "/" + m);
        continue;
      }
      json j = fs::read_json(path, "bench result");
      if (j.contains("error"))
        out["errors"].push_back({{"case", n}, {"method", m}, {"error", j["error"]}});
      out["cases"][n][m] = j;
      found[n][m] = j;
    }
  // Per method: the mean over the cases where it has the figure (<metric>_cases of them), and
  // <metric>_common: the mean over the cases where every method has it (same cases for all;
  // selection figures among the methods that select tokens).
  auto has = [&](const std::string& n, const std::string& m, const std::string& k) {
    auto it = found[n].find(m);
    return it != found[n].end() && it->second.contains(k) && it->second[k].is_number();
  };
  for (const auto& metric : kMetrics) {
    std::vector<std::string> ms;
    for (const auto& m : o.methods) {
      const bool selects = m != "roundtrip" && m != "regenerate";
      if (metric.rfind("selection_", 0) == 0 && !selects) continue;
      ms.push_back(m);
    }
    std::map<std::string, double> sum, common;
    std::map<std::string, int64_t> count;
    int64_t ncommon = 0;
    for (const auto& n : names) {
      bool all = !ms.empty();
      for (const auto& m : ms) {
        if (!has(n, m, metric)) {
          all = false;
          continue;
        }
        sum[m] += found[n][m][metric].get<double>();
        ++count[m];
      }
      if (!all) continue;
      ++ncommon;
      for (const auto& m : ms) common[m] += found[n][m][metric].get<double>();
    }
    for (const auto& m : ms) {
      auto& row = out["methods"][m];
      row[metric] = count[m] ? json(sum[m] / static_cast<double>(count[m])) : json(nullptr);
      row[metric + "_cases"] = count[m];
      row[metric + "_common"] =
          ncommon ? json(common[m] / static_cast<double>(ncommon)) : json(nullptr);
      row[metric + "_common_cases"] = ncommon;
    }
  }
  // The goals compare methods on the same cases.
  auto mean = [&](const std::string& m, const std::string& k) -> double {
    if (!out.contains("methods") || !out["methods"].contains(m)) return NAN;
    const auto& v = out["methods"][m][k + "_common"];
    return v.is_number() ? v.get<double>() : NAN;
  };
  // The goals of docs/benchmarks.md, where the methods ran.
  json goals = json::object();
  const double full_u = mean("full", "unedited_chamfer");
  if (std::isfinite(full_u) && std::isfinite(mean("roundtrip", "unedited_chamfer")))
    goals["full_unedited_over_roundtrip"] = full_u / mean("roundtrip", "unedited_chamfer");
  if (std::isfinite(full_u) && std::isfinite(mean("repaint", "unedited_chamfer")))
    goals["full_unedited_over_repaint"] = full_u / mean("repaint", "unedited_chamfer");
  const double full_e = mean("full", "edited_chamfer_to_target");
  if (std::isfinite(full_e) && std::isfinite(mean("regenerate", "edited_chamfer_to_target")))
    goals["full_edited_minus_regenerate"] = full_e - mean("regenerate", "edited_chamfer_to_target");
  out["goals"] = goals;
  return out;
}

void write_bench_report(const json& summary, const BenchRunOptions& o, const std::string& dir) {
  fs::make_dirs(dir);
  const auto& methods = o.methods;
  std::ostringstream md;
  md << "# Toy benchmark\n\n"
     << "Cases: `" << o.cases_dir << "` (" << summary["cases"].size() << " with results), model: `"
     << o.model_dir << "`, seed " << o.seed << ", extraction to " << o.resolution
     << " cells. Chamfer figures in the benchmark frame (docs/benchmarks.md). Each figure is the "
        "mean over the cases where the method has it (count in brackets); the goals compare "
        "methods on the cases where all of them have it (`*_common` in the JSON).\n\n";
  md << "| method |";
  for (const auto& k : kMetrics) md << " " << k << " |";
  md << "\n|---|";
  for (size_t i = 0; i < kMetrics.size(); ++i) md << "---|";
  md << "\n";
  for (const auto& m : methods) {
    md << "| " << m << " |";
    for (const auto& k : kMetrics) {
      const auto& v = summary["methods"][m].value(k, json());
      char buf[64];
      if (v.is_number())
        std::snprintf(buf, sizeof(buf), " %.4g (%lld) |", v.get<double>(),
                      static_cast<long long>(summary["methods"][m].value(k + "_cases", 0)));
      else
        std::snprintf(buf, sizeof(buf), " - |");
      md << buf;
    }
    md << "\n";
  }
  md << "\n## Goals\n\n";
  const auto& g = summary["goals"];
  auto line = [&](const char* key, const char* text) {
    if (g.contains(key)) md << "- " << text << ": " << g[key].get<double>() << "\n";
  };
  line("full_unedited_over_roundtrip", "full unedited Chamfer / roundtrip (goal <= 1.5)");
  line("full_unedited_over_repaint", "full unedited Chamfer / repaint (goal <= 0.3)");
  line("full_edited_minus_regenerate",
       "full edited-to-target Chamfer minus regenerate's (goal <= 0)");
  if (!summary["errors"].empty()) {
    md << "\n## Errors\n\n";
    for (const auto& e : summary["errors"])
      md << "- " << e["case"].get<std::string>() << " / " << e["method"].get<std::string>() << ": "
         << e["error"].get<std::string>() << "\n";
  }
  md << "\nPlots: one PNG per metric beside this file; `sheet.png`: I_S, I_E, source, target, then "
        "each method, one case per row.\n";
  fs::write_text_atomic(fs::join(dir, "report.md"), md.str());

  for (const auto& k : kMetrics) {
    std::vector<std::string> labels;
    std::vector<double> values;
    for (const auto& m : methods) {
      if (!summary["methods"][m].contains(k)) continue;
      labels.push_back(m);
      const auto& v = summary["methods"][m][k];
      values.push_back(v.is_number() ? v.get<double>() : NAN);
    }
    BarOptions bo;
    bo.title = k;
    write_png(fs::join(dir, k + ".png"), bar_plot(labels, values, bo));
  }

  // Picture sheet: one row per case.
  const int t = o.thumbnail;
  std::vector<Image> rows;
  {
    std::vector<Image> head;
    std::vector<std::string> titles = {"I_S", "I_E", "SOURCE", "TARGET"};
    titles.insert(titles.end(), methods.begin(), methods.end());
    for (const auto& s : titles) {
      Image cell(t, 16, 3, 1.f);
      draw_text(cell, 3, 3, s, {0.f, 0.f, 0.f}, 2);
      head.push_back(cell);
    }
    rows.push_back(hstack(head));
  }
  for (const auto& n : toy::list_toy_cases(o.cases_dir)) {
    if (!summary["cases"].contains(n)) continue;
    const auto c = toy::read_toy_case(fs::join(o.cases_dir, n));
    const auto cam = thumb_camera(c, t);
    std::vector<Image> row = {
        // Thumbnails by stb_image_resize (core/image.h) instead of a nearest-neighbour resize of
        // our own: the contact sheet's views are now averaged, not point-sampled.
        resize_linear(c.source_view, t, t), resize_linear(c.edited_view, t, t),
        edit::render_shaded(c.source_mesh, cam), edit::render_shaded(c.target_mesh, cam)};
    for (const auto& m : methods) {
      const auto png = pair_path(o, n, m, ".png");
      row.push_back(fs::exists(png) ? to_rgb(read_image(png, "bench thumbnail"))
                                    : Image(t, t, 3, 0.85f));
    }
    rows.push_back(hstack(row));
  }
  write_png(fs::join(dir, "sheet.png"), vstack(rows));
}

}  // namespace vecset::eval
