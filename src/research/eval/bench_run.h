// The toy benchmark runner behind `vecset bench run` (docs/benchmarks.md): every method on the same
// toy edit cases, one result file per (case, method) so that a run resumes where it stopped and
// shards of it can run in parallel processes, then one summary JSON, a Markdown report, bar plots
// and a picture sheet.
//
// Methods (all from the same encoded source, same seeds):
//   roundtrip       encode -> decode of the source: the preservation floor
//   regenerate      image to 3D from I_E (no source geometry)
//   repaint         RePaint with every token editable (no selection, no pruning)
//   oracle-box      RePaint of the tokens whose query points lie in the true edit region
//   seeding         Token Seeding only (paper preset, no gating, no pruning)
//   seeding-gating  Seeding + Gating (paper preset, no pruning)
//   full            the whole method, paper preset
//   full-official   the whole method, official preset
// Per (case, method): unedited_chamfer, edited_chamfer_to_target, selection_precision and
// selection_recall (against the tokens in the edit region), seconds, peak_rss_mb, and with
// --texture psnr_masked and ssim_masked.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "eval/metrics.h"

namespace vecset::eval {

const std::vector<std::string>& bench_method_names();
// Parses "a,b,c" (or "all"); throws kUsage naming an unknown method.
std::vector<std::string> parse_bench_methods(const std::string& list);

struct BenchRunOptions {
  std::string cases_dir;  // written by `vecset bench make-toy`
  std::string model_dir;
  std::string work_dir;  // per-case results: <work>/<case>/<method>.json, .glb, .png
  std::vector<std::string> methods;
  int shard = 0, shards = 1;  // this process runs cases i with i % shards == shard
  uint64_t seed = 0;          // encode, sampling and RePaint seed
  int resolution = 96;        // finest extraction level
  float mask_threshold = 0.25f;
  int64_t surface_points = 20480;
  int thumbnail = 128;  // pixels of the per-method render kept for the sheet
  // --texture: bake each result (source colours where the geometry is unchanged, I_E where it
  // changed, diffusion elsewhere) and score psnr_masked / ssim_masked over the 16 benchmark views
  // on the pixels outside the edit region's silhouette.
  bool texture = false;
  int texture_view_size = 256;
  ChamferOptions chamfer;
  // Single edit parameters set on top of every method's preset (edit::set_param names), before
  // the method's own ablation settings.
  std::map<std::string, double> edit_params;

  nlohmann::json to_json() const;  // what must match for a resumed run to reuse results
};

// Runs the (case, method) pairs of this shard that have no result yet. `progress` gets
// (done, total, label) after each pair. Returns the number of pairs run now.
int run_bench(const BenchRunOptions& options,
              const std::function<void(long, long, const std::string&)>& progress = {});

// Scores the geometry of every result already in the work folder again from its .glb (the
// metrics of score_toy_case and the selection figures as they are), for results made by a build
// with other metrics. Returns the number of results scored.
int rescore_bench(const BenchRunOptions& options);

// The summary of all results found in the work folder: "methods".<name>.<metric> means (and
// <metric>_cases counts), "cases".<case>.<method> per-case figures, "missing" pairs.
nlohmann::json collect_bench(const BenchRunOptions& options);

// The options a work folder's results were made with (its run.json; methods are not recorded),
// for `bench merge`. kNotFound when the folder has no run.json.
BenchRunOptions read_run_folder(const std::string& work_dir);
// The methods with at least one result in the work folder, in bench_method_names() order.
std::vector<std::string> methods_with_results(const BenchRunOptions& options);

// report.md (tables and goal checks), one bar plot per metric (<metric>.png) and sheet.png.
void write_bench_report(const nlohmann::json& summary, const BenchRunOptions& options,
                        const std::string& report_dir);

}  // namespace vecset::eval
