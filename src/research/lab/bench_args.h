// The options of `vecset bench run`, shared by the commands that start runs of it elsewhere:
// `bench run --jobs N` (child processes), `bench slurm` (a Slurm job array) and `bench merge`.
#pragma once

#include <CLI/CLI.hpp>

#include <memory>
#include <string>
#include <vector>

#include "eval/bench_run.h"
#include "lab/lab_cli.h"

namespace vecset::lab {

struct RunArgs {
  eval::BenchRunOptions o;
  std::string methods = "all";
  std::string json, report, work, shard;
  int jobs = 1;
  bool rescore = false;  // score the results already in the work folder again first
  std::shared_ptr<EditParamValues> params = std::make_shared<EditParamValues>();
};

// --cases, --model, --methods and the options that decide the results (seed, resolution, mask
// threshold, surface points, texture, the edit parameters): what every shard must be given alike.
void add_run_options(CLI::App* cmd, const std::shared_ptr<RunArgs>& a, bool cases_required = true);

// The command line of one shard of `a`: `exe --threads T --quiet bench run ... --shard S`, where
// T and S are words as given (a number, or a shell expansion such as "$SLURM_ARRAY_TASK_ID/4").
std::vector<std::string> shard_command(const RunArgs& a, const std::string& exe,
                                       const std::string& threads, const std::string& shard);

// The program's own path (/proc/self/exe).
std::string self_exe();

}  // namespace vecset::lab
