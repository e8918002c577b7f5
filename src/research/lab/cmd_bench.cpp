// vecset bench make-toy --seed-base N --count K -o DIR: held-out toy edit cases with ground truth
// (source, true edited mesh, edit-region volume, views, masks; docs/toy-cases.md) for the toy
// benchmark (docs/benchmarks.md).
// vecset bench score-toy --cases DIR --json OUT: geometry scores of the reference results of every
// case (no-edit: the source returned unchanged; oracle: the true target), docs/bench-format.md.
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <string>

#include "core/fs.h"
#include "core/log.h"
#include "eval/metrics.h"
#include "lab/lab_cli.h"
#include "toy/cases.h"

namespace {

struct MakeToyArgs {
  uint64_t seed_base = 1000000000;  // held out from the training seeds [0, 1000000)
  int count = 8;
  int size = 64;
  int resolution = 128;
  std::string out;
};

struct ScoreArgs {
  std::string cases, json;
  vecset::eval::ChamferOptions opt;
};

void run_score(const ScoreArgs& a) {
  const auto names = vecset::toy::list_toy_cases(a.cases);
  const char* methods[] = {"no-edit", "oracle"};
  nlohmann::json per_case = nlohmann::json::object();
  std::map<std::string, std::map<std::string, std::pair<double, int>>> sums;
  vecset::log::Progress progress("bench score-toy", long(names.size()));
  long done = 0;
  for (const auto& name : names) {
    const auto c = vecset::toy::read_toy_case(a.cases + "/" + name);
    for (const char* m : methods) {
      const auto& result = std::string(m) == "oracle" ? c.target_mesh : c.source_mesh;
      const auto s = vecset::eval::score_toy_case(c, result, a.opt);
      const std::pair<const char*, double> vals[] = {
          {"unedited_chamfer", s.unedited.chamfer}, {"edited_chamfer_to_target", s.edited.chamfer}};
      for (const auto& [k, v] : vals) {
        per_case[name][m][k] = std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v);
        if (!std::isnan(v)) {
          sums[m][k].first += v;
          sums[m][k].second += 1;
        }
      }
    }
    progress.step(++done, name);
  }
  nlohmann::json out;
  out["format"] = "vecset-bench/1";
  out["cases_dir"] = a.cases;
  out["samples"] = a.opt.samples;
  out["seed"] = a.opt.seed;
  for (const char* m : methods)
    for (const auto& [k, sum] : sums[m]) {
      out["methods"][m][k] = sum.second ? nlohmann::json(sum.first / sum.second) : nullptr;
      out["methods"][m][k + std::string("_cases")] = sum.second;
    }
  out["cases"] = per_case;
  vecset::fs::write_json_atomic(a.json, out);
  std::printf("%s\n", out["methods"].dump(2).c_str());
}

vecset::lab::Registrar registered_bench_toy("bench_toy", [](CLI::App& root) {
  auto args = std::make_shared<MakeToyArgs>();
  auto* cmd = vecset::lab::group(root, "bench", "measure performance on this machine")
                  ->add_subcommand("make-toy",
                                   "write held-out toy edit cases with ground truth into a folder");
  cmd->add_option("--seed-base", args->seed_base,
                  "first seed (default 1000000000; training uses [0, 1000000))");
  cmd->add_option("--count", args->count, "number of cases")->check(CLI::Range(1, 100000));
  cmd->add_option("--size", args->size, "view size in pixels")->check(CLI::Range(16, 2048));
  cmd->add_option("--resolution", args->resolution, "mesh grid resolution")
      ->check(CLI::Range(16, 512));
  cmd->add_option("-o,--output", args->out, "output folder")->required();
  cmd->callback([args] {
    vecset::toy::CaseOptions opt;
    opt.image_size = args->size;
    opt.mesh_resolution = args->resolution;
    const auto names = vecset::toy::make_toy_cases(args->seed_base, args->count, args->out, opt);
    vecset::log::info("bench make-toy: ", names.size(), " cases (seeds ", args->seed_base, "..",
                      args->seed_base + uint64_t(args->count) - 1, ") in ", args->out);
    std::printf("%zu toy cases in %s\n", names.size(), args->out.c_str());
  });

  auto score = std::make_shared<ScoreArgs>();
  auto* sc =
      vecset::lab::group(root, "bench", "measure performance on this machine")
          ->add_subcommand(
              "score-toy",
              "score the no-edit and oracle results of toy cases (metric floor and ceiling)");
  sc->add_option("--cases", score->cases, "folder written by bench make-toy")->required();
  sc->add_option("--json", score->json, "output JSON")->required();
  sc->add_option("--samples", score->opt.samples, "surface samples per mesh")
      ->check(CLI::Range(int64_t(16), int64_t(10000000)));
  sc->add_option("--seed", score->opt.seed, "sampling seed");
  sc->callback([score] { run_score(*score); });
});

}  // namespace
