// vecset bench slurm: the toy benchmark as a Slurm job array, each task one shard of the same
// `bench run` into a shared work folder, and a merge job that depends on the array.
// vecset bench merge: the summary, report, plots and sheet from a work folder filled by any number
// of shards (docs/benchmarks.md, "On a cluster").
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "edit/vecset_edit.h"
#include "eval/bench_run.h"
#include "lab/bench_args.h"
#include "lab/lab_cli.h"

namespace {
using namespace vecset;

std::string absolute_path(const std::string& p) {
  return std::filesystem::absolute(p).lexically_normal().string();
}

// A word for a POSIX shell: kept as it is when plain, else in single quotes. A word that starts
// with "$SLURM_" is left to the shell's expansion (double quotes).
std::string shell_word(const std::string& w) {
  if (w.rfind("$SLURM_", 0) == 0) return "\"" + w + "\"";
  return fs::shell_quote(w);
}

std::string shell_line(const std::vector<std::string>& words) {
  std::string out;
  for (const auto& w : words) out += (out.empty() ? "" : " ") + shell_word(w);
  return out;
}

// Runs `command` and returns its standard output; kRuntime naming it when it fails.
std::string run_capture(const std::string& command) {
  FILE* p = popen(command.c_str(), "r");
  VECSET_CHECK(p != nullptr, ErrorCode::kRuntime, "cannot run ", command);
  std::string out;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) out += buf;
  const int status = pclose(p);
  VECSET_CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0, ErrorCode::kRuntime, command,
               " failed (", out, ")");
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

struct SlurmArgs {
  std::shared_ptr<lab::RunArgs> run = std::make_shared<lab::RunArgs>();
  std::string data, out;           // Edit3D-Bench instead of toy cases
  std::vector<std::string> extra;  // further `bench edit3d` options
  int array = 2;
  int cpus_per_task = 1;
  int gpus_per_task = 0;
  std::string partition, time_limit = "04:00:00", mem;
  bool submit = false;
};

// The array task's and the merge job's command lines, and the folder of the scripts and logs.
struct SlurmCommands {
  std::vector<std::string> task, merge;
  std::string dir;
};

SlurmCommands toy_commands(const SlurmArgs& s) {
  lab::RunArgs a = *s.run;
  VECSET_CHECK(!a.o.cases_dir.empty(), ErrorCode::kUsage,
               "bench slurm: give --cases (toy cases) or --data (Edit3D-Bench)");
  VECSET_CHECK(s.extra.empty(), ErrorCode::kUsage,
               "bench slurm: options after -- go to bench "
               "edit3d (--data), not to toy cases");
  a.o.methods = eval::parse_bench_methods(a.methods);
  a.o.edit_params = *a.params;
  edit::check_params(edit::Preset::kOfficial, a.o.edit_params);
  fs::require_dir(a.o.cases_dir, "--cases (a folder written by `vecset bench make-toy`)");
  fs::require_dir(a.o.model_dir, "--model");
  VECSET_CHECK(!a.o.work_dir.empty(), ErrorCode::kUsage,
               "bench slurm: --work is required (a folder every task can reach)");
  // Paths as every node sees them: absolute.
  a.o.cases_dir = absolute_path(a.o.cases_dir);
  a.o.model_dir = absolute_path(a.o.model_dir);
  a.o.work_dir = absolute_path(a.o.work_dir);
  if (a.json.empty()) a.json = fs::join(a.o.work_dir, "summary.json");
  a.json = absolute_path(a.json);
  if (!a.report.empty()) a.report = absolute_path(a.report);
  const std::string exe = lab::self_exe();
  SlurmCommands c;
  c.dir = fs::join(a.o.work_dir, "slurm");
  c.task = lab::shard_command(a, exe, "$SLURM_CPUS_PER_TASK",
                              "$SLURM_ARRAY_TASK_ID/" + std::to_string(s.array));
  c.merge = {exe,      "bench", "merge",     "--work", a.o.work_dir,
             "--json", a.json,  "--methods", a.methods};
  if (!a.report.empty()) {
    c.merge.push_back("--report");
    c.merge.push_back(a.report);
  }
  return c;
}

// Edit3D-Bench: each task runs `bench edit3d --shard K/N`; the merge job summarises the results
// (`bench edit3d --summary-only`, which lists the samples that have none).
SlurmCommands edit3d_commands(const SlurmArgs& s) {
  const lab::RunArgs& a = *s.run;
  VECSET_CHECK(a.o.cases_dir.empty(), ErrorCode::kUsage,
               "bench slurm: give --cases (toy cases) or --data (Edit3D-Bench), not both");
  VECSET_CHECK(!s.out.empty(), ErrorCode::kUsage, "bench slurm --data: --out is required");
  fs::require_dir(s.data, "--data (the benchmark's data/ folder)");
  fs::require_dir(a.o.model_dir, "--model");
  const std::string exe = lab::self_exe();
  const std::vector<std::string> base = {exe,
                                         "bench",
                                         "edit3d",
                                         "--data",
                                         absolute_path(s.data),
                                         "--out",
                                         absolute_path(s.out),
                                         "--model",
                                         absolute_path(a.o.model_dir)};
  SlurmCommands c;
  c.dir = fs::join(absolute_path(a.o.work_dir.empty() ? s.out : a.o.work_dir), "slurm");
  c.task = {exe, "--threads", "$SLURM_CPUS_PER_TASK", "--quiet"};
  c.task.insert(c.task.end(), base.begin() + 1, base.end());
  c.task.insert(c.task.end(), s.extra.begin(), s.extra.end());
  c.task.push_back("--shard");
  c.task.push_back("$SLURM_ARRAY_TASK_ID/" + std::to_string(s.array));
  c.merge = base;
  c.merge.insert(c.merge.end(), s.extra.begin(), s.extra.end());
  c.merge.push_back("--summary-only");
  if (!a.json.empty()) {
    c.merge.push_back("--json");
    c.merge.push_back(absolute_path(a.json));
  }
  return c;
}

void write_slurm(const SlurmArgs& s) {
  const SlurmCommands cmds = s.data.empty() ? toy_commands(s) : edit3d_commands(s);
  const std::string& dir = cmds.dir;
  fs::make_dirs(dir);

  std::ostringstream head;
  head << "#!/bin/bash\n";
  if (!s.partition.empty()) head << "#SBATCH --partition=" << s.partition << "\n";
  head << "#SBATCH --time=" << s.time_limit << "\n";
  if (!s.mem.empty()) head << "#SBATCH --mem=" << s.mem << "\n";
  std::ostringstream array;
  array << head.str() << "#SBATCH --job-name=vecset-bench\n"
        << "#SBATCH --array=0-" << s.array - 1 << "\n"
        << "#SBATCH --cpus-per-task=" << s.cpus_per_task << "\n";
  if (s.gpus_per_task > 0) array << "#SBATCH --gpus-per-task=" << s.gpus_per_task << "\n";
  // A requeued or resubmitted task finds its finished pairs in the work folder and skips them.
  array << "#SBATCH --requeue\n#SBATCH --open-mode=append\n"
        << "#SBATCH --output=" << dir << "/task-%a.log\n"
        << "# One shard of the benchmark per array task (written by `vecset bench slurm`).\n"
        << "set -euo pipefail\n"
        << shell_line(cmds.task) << "\n";
  std::ostringstream merge;
  merge << head.str() << "#SBATCH --job-name=vecset-bench-merge\n#SBATCH --cpus-per-task=1\n"
        << "#SBATCH --output=" << dir << "/merge.log\n"
        << "# The summary of every shard's results (written by `vecset bench slurm`).\n"
        << "set -euo pipefail\n"
        << shell_line(cmds.merge) << "\n";
  const std::string array_path = fs::join(dir, "array.sbatch");
  const std::string merge_path = fs::join(dir, "merge.sbatch");
  fs::write_text_atomic(array_path, array.str());
  fs::write_text_atomic(merge_path, merge.str());
  std::printf("bench slurm: %s (%d tasks) and %s\n", array_path.c_str(), s.array,
              merge_path.c_str());
  if (!s.submit) {
    std::printf(
        "submit with:\n  id=$(sbatch --parsable %s)\n  sbatch --dependency=afterany:$id %s\n",
        array_path.c_str(), merge_path.c_str());
    return;
  }
  const std::string array_id = run_capture("sbatch --parsable " + shell_word(array_path));
  const std::string merge_id =
      run_capture("sbatch --parsable --dependency=afterany:" + shell_word(array_id) + " " +
                  shell_word(merge_path));
  std::printf("array job %s\nmerge job %s\n", array_id.c_str(), merge_id.c_str());
}

struct MergeArgs {
  std::string work, json, report, methods;
};

void merge(const MergeArgs& m) {
  auto o = eval::read_run_folder(m.work);
  o.methods =
      m.methods.empty() ? eval::methods_with_results(o) : eval::parse_bench_methods(m.methods);
  VECSET_CHECK(!o.methods.empty(), ErrorCode::kNotFound, "bench merge: ", m.work,
               " holds no result yet");
  const auto summary = eval::collect_bench(o);
  fs::write_json_atomic(m.json, summary);
  if (!m.report.empty()) eval::write_bench_report(summary, o, m.report);
  std::printf("%s\n", summary["methods"].dump(2).c_str());
  const size_t missing = summary["missing"].size();
  VECSET_CHECK(missing == 0, ErrorCode::kRuntime, "bench merge: ", missing,
               " (case, method) pairs have no result (listed under \"missing\" in ", m.json,
               "); run the missing shards again (finished pairs are kept) and merge again");
}

vecset::lab::Registrar registered_bench_slurm("bench_slurm", [](CLI::App& root) {
  CLI::App* bench = vecset::lab::group(root, "bench", "measure performance on this machine");
  auto s = std::make_shared<SlurmArgs>();
  auto* c = bench->add_subcommand(
      "slurm",
      "write (and with --submit, submit) a Slurm job array of `bench run` shards and a "
      "merge job that depends on it");
  lab::add_run_options(c, s->run, false);
  c->add_option("--data", s->data,
                "Edit3D-Bench data/ folder instead of --cases (tasks run bench edit3d)");
  c->add_option("--out", s->out, "with --data: the predictions root (bench edit3d --out)");
  c->add_option("--work", s->run->o.work_dir,
                "work folder on storage every node reaches (with --data: default --out)");
  c->add_option("edit3d-options", s->extra,
                "with --data, after --: further bench edit3d options (--method, --preset, ...)");
  c->add_option("--json", s->run->json, "merged summary JSON (default: <work>/summary.json)");
  c->add_option("--report", s->run->report, "folder for the merged report, plots and sheet");
  c->add_option("--array", s->array, "array tasks (shards)")->check(CLI::Range(1, 10000));
  c->add_option("--partition", s->partition, "Slurm partition");
  c->add_option("--cpus-per-task", s->cpus_per_task, "CPU threads of each task")
      ->check(CLI::Range(1, 1024));
  c->add_option("--gpus-per-task", s->gpus_per_task, "GPUs of each task")->check(CLI::Range(0, 64));
  c->add_option("--time", s->time_limit, "time limit of each task (Slurm format)");
  c->add_option("--mem", s->mem, "memory of each task (Slurm format, e.g. 8G)");
  c->add_flag("--submit", s->submit, "submit both with sbatch and print their job ids");
  c->callback([s] { write_slurm(*s); });

  auto m = std::make_shared<MergeArgs>();
  auto* mc = bench->add_subcommand(
      "merge", "the summary, report, plots and sheet of a work folder filled by any shards");
  mc->add_option("--work", m->work, "work folder (bench run --work, bench slurm --work)")
      ->required();
  mc->add_option("--json", m->json, "summary JSON")->required();
  mc->add_option("--report", m->report, "folder for report.md, plots and sheet.png");
  mc->add_option("--methods", m->methods,
                 "methods to summarise (default: every method with a result)");
  mc->callback([m] { merge(*m); });
});

}  // namespace
