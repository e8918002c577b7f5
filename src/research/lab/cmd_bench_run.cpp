// vecset bench run --cases DIR --methods LIST --json OUT [--report DIR] [--jobs N]: every method on
// the same toy cases (docs/benchmarks.md). Results are kept per (case, method) in the work folder,
// so a stopped run continues where it was; --jobs runs shards of the cases in child processes.
// vecset bench geometry-property --cases DIR --json OUT: the VecSet geometry property check.
// vecset bench edit3d --data DIR --out EXP: predictions in the Edit3D-Bench layout.
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "edit/vecset_edit.h"
#include "eval/bench_run.h"
#include "eval/edit3d.h"
#include "eval/toy_edit.h"
#include "lab/bench_args.h"
#include "lab/lab_cli.h"
#include "toy/cases.h"

extern char** environ;

namespace {
using namespace vecset;

using lab::RunArgs;

// A progress line (stage, step, ETA) that learns the total at the first report.
std::function<void(long, long, const std::string&)> progress_printer(const std::string& stage) {
  auto p = std::make_shared<std::unique_ptr<log::Progress>>();
  return [p, stage](long done, long total, const std::string& what) {
    if (!*p) *p = std::make_unique<log::Progress>(stage, total, 0.0);
    (*p)->step(done, what);
  };
}

// Runs shards 0..jobs-1 as child processes of this program and waits for all of them.
void run_children(const RunArgs& a) {
  const std::string exe = lab::self_exe();
  const int threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / a.jobs);
  std::vector<pid_t> pids;
  for (int k = 0; k < a.jobs; ++k) {
    auto args = lab::shard_command(a, exe, std::to_string(threads),
                                   std::to_string(k) + "/" + std::to_string(a.jobs));
    std::vector<char*> argv;
    for (auto& s : args) argv.push_back(s.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, exe.c_str(), nullptr, nullptr, argv.data(), environ);
    VECSET_CHECK(rc == 0, ErrorCode::kRuntime, "bench run: could not start shard ", k, " (",
                 std::strerror(rc), ")");
    pids.push_back(pid);
  }
  int failed = 0;
  for (size_t k = 0; k < pids.size(); ++k) {
    int status = 0;
    waitpid(pids[k], &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) ++failed;
  }
  VECSET_CHECK(failed == 0, ErrorCode::kRuntime, "bench run: ", failed, " of ", a.jobs,
               " shards failed (their messages are above); results so far are kept in ",
               a.o.work_dir, ", rerun to continue");
}

void run(RunArgs a) {
  a.o.methods = eval::parse_bench_methods(a.methods);
  a.o.edit_params = *a.params;
  edit::check_params(edit::Preset::kOfficial, a.o.edit_params);  // before any shard starts
  fs::require_dir(a.o.cases_dir, "--cases (a folder written by `vecset bench make-toy`)");
  fs::require_dir(a.o.model_dir, "--model");
  if (a.o.work_dir.empty()) {
    VECSET_CHECK(!a.json.empty(), ErrorCode::kUsage, "bench run: give --json or --work");
    a.o.work_dir = a.json + ".work";
  }
  if (!a.shard.empty()) {  // one shard of a parallel run: results only
    int k = 0, n = 0;
    VECSET_CHECK(std::sscanf(a.shard.c_str(), "%d/%d", &k, &n) == 2, ErrorCode::kUsage,
                 "--shard must be K/N, got ", a.shard);
    a.o.shard = k;
    a.o.shards = n;
    eval::run_bench(a.o, progress_printer("bench shard " + a.shard));
    return;
  }
  VECSET_CHECK(!a.json.empty(), ErrorCode::kUsage, "bench run: --json is required");
  if (a.rescore)
    log::info("bench run: ", eval::rescore_bench(a.o), " results scored again in ", a.o.work_dir);
  if (a.jobs > 1) {
    log::info("bench run: ", a.jobs, " shards in parallel; results in ", a.o.work_dir);
    run_children(a);
  } else {
    const int n = eval::run_bench(a.o, progress_printer("bench run"));
    if (n == 0) log::info("bench run: every result was already in ", a.o.work_dir);
  }
  const auto summary = eval::collect_bench(a.o);
  fs::write_json_atomic(a.json, summary);
  if (!a.report.empty()) eval::write_bench_report(summary, a.o, a.report);
  std::printf("%s\n", summary["methods"].dump(2).c_str());
  if (!summary["missing"].empty())
    log::warn("bench run: ", summary["missing"].size(), " (case, method) pairs have no result");
}

vecset::lab::Registrar registered_bench_run("bench_run", [](CLI::App& root) {
  CLI::App* bench = vecset::lab::group(root, "bench", "measure performance on this machine");
  auto a = std::make_shared<RunArgs>();
  auto* c = bench->add_subcommand("run", "run edit methods on toy cases and score them");
  lab::add_run_options(c, a);
  c->add_option("--json", a->json, "summary JSON");
  c->add_option("--report", a->report, "folder for report.md, plots and sheet.png");
  c->add_option("--work", a->work, "per-case results (default: <json>.work); reused when rerun");
  c->add_option("--jobs", a->jobs, "shards run in parallel processes")->check(CLI::Range(1, 64));
  c->add_option("--shard", a->shard, "run only shard K/N (what --jobs starts)");
  c->add_flag("--rescore", a->rescore,
              "score the geometry of the results already in the work folder again (their .glb) "
              "with this build's metrics, then run what is missing");
  c->callback([a] {
    RunArgs args = *a;
    args.o.work_dir = a->work;
    run(args);
  });
});
// vecset bench geometry-property: paper Table 1 on toy cases.
struct PropertyArgs {
  std::string cases, json;
  std::string model = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  std::vector<double> eps{0.005, 0.01, 0.02, 0.05};
  int resolution = 96;
  uint64_t seed = 0;
};

void run_property(const PropertyArgs& a) {
  fs::require_dir(a.cases, "--cases (a folder written by `vecset bench make-toy`)");
  fs::require_dir(a.model, "--model");
  const auto names = toy::list_toy_cases(a.cases);
  sampling::Pipeline pipe(a.model);
  sampling::EncodeOptions enc;
  enc.surface_points = 20480;
  enc.seed = a.seed;
  geometry::ExtractOptions ex;
  ex.resolutions = sampling::resolution_ladder(a.resolution);
  nlohmann::json out = {{"format", "vecset-geometry-property/1"},
                        {"cases_dir", a.cases},
                        {"model_dir", a.model},
                        {"cases", nlohmann::json::object()}};
  std::vector<double> values;
  log::Progress p("bench geometry-property", static_cast<long>(names.size()), 0.0);
  long done = 0;
  for (const auto& n : names) {
    const auto c = toy::read_toy_case(fs::join(a.cases, n));
    const auto f = eval::geometry_property(pipe, c, enc, ex);
    out["cases"][n] = f.to_json();
    if (std::isfinite(f.chamfer.chamfer)) values.push_back(f.chamfer.chamfer);
    p.step(++done, n);
  }
  out["measured_cases"] = values.size();
  for (double e : a.eps) {
    size_t under = 0;
    for (double v : values) under += v < e;
    out["share_under"][std::to_string(e)] =
        values.empty() ? nlohmann::json(nullptr) : nlohmann::json(double(under) / values.size());
  }
  fs::write_json_atomic(a.json, out);
  std::printf("%s\n", out["share_under"].dump(2).c_str());
}

vecset::lab::Registrar reg_property("bench_property", [](CLI::App& root) {
  auto a = std::make_shared<PropertyArgs>();
  auto* c = vecset::lab::group(root, "bench", "measure performance on this machine")
                ->add_subcommand("geometry-property",
                                 "decode from the tokens in each case's edit region alone and "
                                 "compare with the full decode there (paper Table 1)");
  c->add_option("--cases", a->cases, "folder written by `vecset bench make-toy`")->required();
  c->add_option("--json", a->json, "output JSON")->required();
  c->add_option("--model", a->model, "model folder (default: the bundled vecset-tiny)");
  c->add_option("--eps", a->eps, "Chamfer thresholds of the shares");
  c->add_option("--resolution", a->resolution, "finest extraction level")
      ->check(CLI::Range(16, 1024));
  c->add_option("--seed", a->seed, "encode seed");
  c->callback([a] { run_property(*a); });
});

// vecset bench edit3d: VecSet-Edit over an Edit3D-Bench data folder.
struct Edit3dArgs {
  vecset::eval::Edit3dOptions o;
  std::string model = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  std::string preset = "official", json, shard;
  bool summary_only = false;
  float mask_threshold = 0.5f;
  int resolution = 0;
};

vecset::lab::Registrar reg_edit3d("bench_edit3d", [](CLI::App& root) {
  auto a = std::make_shared<Edit3dArgs>();
  auto* c = vecset::lab::group(root, "bench", "measure performance on this machine")
                ->add_subcommand("edit3d",
                                 "edit every Edit3D-Bench sample and write edit.glb where the "
                                 "benchmark's evaluation reads it");
  c->add_option("--data", a->o.data_root, "the benchmark's data/ folder (with metadata.json)")
      ->required();
  c->add_option("--out", a->o.out_root, "predictions root: <out>/<method>/<dataset>/...")
      ->required();
  c->add_option("--method", a->o.method, "method folder name");
  c->add_option("--model", a->model, "model folder (TripoSG or vecset-tiny)");
  c->add_option("--preset", a->preset, "paper | official");
  c->add_option("--azimuth", a->o.azimuth_deg, "edit view azimuth in degrees (0: front)");
  c->add_option("--elevation", a->o.elevation_deg, "edit view elevation in degrees");
  c->add_option("--mask-threshold", a->mask_threshold, "share of a patch the mask must cover")
      ->check(CLI::Range(0.0f, 0.99f));
  c->add_flag("--texture", a->o.texture, "bake the source's colours onto each result");
  c->add_option("--resolution", a->resolution,
                "finest extraction level (default: the model's ladder up to 504 cells)")
      ->check(CLI::Range(0, 1024));
  c->add_option("--limit", a->o.limit, "at most this many samples");
  c->add_option("--json", a->json, "summary JSON (default: <out>/<method>/summary.json)");
  c->add_option("--shard", a->shard, "edit only shard K/N of the samples (bench slurm --data)");
  c->add_flag("--summary-only", a->summary_only,
              "edit nothing: summarise the results there are and list the missing samples (exit "
              "1 when any is missing)");
  c->callback([a] {
    fs::require_dir(a->o.data_root, "--data");
    sampling::Pipeline pipe(a->model);
    auto o = a->o;
    if (!a->shard.empty())
      VECSET_CHECK(std::sscanf(a->shard.c_str(), "%d/%d", &o.shard, &o.shards) == 2,
                   ErrorCode::kUsage, "--shard must be K/N, got ", a->shard);
    o.run = !a->summary_only;
    o.edit.params = edit::preset_params(pipe, edit::parse_preset(a->preset));
    o.edit.mask_patch_threshold = a->mask_threshold;
    if (a->resolution > 0) o.edit.extract.resolutions = sampling::resolution_ladder(a->resolution);
    auto p = progress_printer("bench edit3d");
    const auto summary = eval::run_edit3d(pipe, o, p);
    // A shard's summary covers its samples only: by default it does not take the merged name.
    const std::string json = !a->json.empty() ? a->json
                             : o.shards > 1
                                 ? fs::join(fs::join(o.out_root, o.method),
                                            "summary-shard-" + std::to_string(o.shard) + "-of-" +
                                                std::to_string(o.shards) + ".json")
                                 : fs::join(fs::join(o.out_root, o.method), "summary.json");
    fs::write_json_atomic(json, summary);
    std::printf("%s\n", summary.dump(2).c_str());
    VECSET_CHECK(summary["missing"].empty(), ErrorCode::kRuntime,
                 "bench edit3d: ", summary["missing"].size(),
                 " samples have no result yet (listed in ", json, ")");
  });
});

}  // namespace

namespace vecset::lab {

std::string self_exe() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  VECSET_CHECK(n > 0, ErrorCode::kRuntime, "bench: cannot find the vecset program");
  return std::string(buf, static_cast<size_t>(n));
}

void add_run_options(CLI::App* c, const std::shared_ptr<RunArgs>& a, bool cases_required) {
  a->o.model_dir = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  c->add_option("--cases", a->o.cases_dir, "folder written by `vecset bench make-toy`")
      ->required(cases_required);
  c->add_option("--model", a->o.model_dir, "model folder (default: the bundled vecset-tiny)");
  c->add_option("--methods", a->methods,
                "comma-separated: roundtrip, regenerate, repaint, oracle-box, seeding, "
                "seeding-gating, full, full-official, or all");
  c->add_option("--seed", a->o.seed, "encode, sampling and RePaint seed");
  c->add_option("--resolution", a->o.resolution, "finest extraction level (cells)")
      ->check(CLI::Range(16, 1024));
  c->add_option("--mask-threshold", a->o.mask_threshold, "share of a patch the mask must cover")
      ->check(CLI::Range(0.0f, 0.99f));
  c->add_option("--surface-points", a->o.surface_points, "surface samples encoded per mesh")
      ->check(CLI::Range(int64_t(1024), int64_t(10000000)));
  c->add_flag("--texture", a->o.texture,
              "bake each result and score psnr_masked / ssim_masked on the unedited pixels");
  c->add_option("--texture-size", a->o.texture_view_size, "pixels of the 16 scoring views")
      ->check(CLI::Range(32, 2048));
  add_edit_param_options(c, a->params);
}

std::vector<std::string> shard_command(const RunArgs& a, const std::string& exe,
                                       const std::string& threads, const std::string& shard) {
  std::vector<std::string> args = {exe,
                                   "--threads",
                                   threads,
                                   "--quiet",
                                   "bench",
                                   "run",
                                   "--cases",
                                   a.o.cases_dir,
                                   "--model",
                                   a.o.model_dir,
                                   "--methods",
                                   a.methods,
                                   "--work",
                                   a.o.work_dir,
                                   "--seed",
                                   std::to_string(a.o.seed),
                                   "--resolution",
                                   std::to_string(a.o.resolution),
                                   "--mask-threshold",
                                   std::to_string(a.o.mask_threshold),
                                   "--surface-points",
                                   std::to_string(a.o.surface_points),
                                   "--texture-size",
                                   std::to_string(a.o.texture_view_size)};
  if (a.o.texture) args.push_back("--texture");
  const auto extra = edit_param_args(*a.params);
  args.insert(args.end(), extra.begin(), extra.end());
  args.push_back("--shard");
  args.push_back(shard);
  return args;
}

}  // namespace vecset::lab
