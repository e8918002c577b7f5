// vecset selftest golden DIR: runs every case of a golden folder (see model/golden.h) and prints
// the largest error per tensor group against its tolerance; fails on any mismatch.
#include <torch/torch.h>

#include <cstdio>
#include <string>

#include "core/error.h"
#include "core/log.h"
#include "lab/lab_cli.h"
#include "model/golden.h"

namespace {

struct SelftestArgs {
  std::string dir;
  int64_t chunk = 0;
  bool all = false;
};

void run(const SelftestArgs& a) {
  using namespace vecset;
  model::GoldenOptions opts;
  opts.decode_chunk = a.chunk;
  log::Progress progress("selftest", 1);
  auto report = model::run_golden(a.dir, opts);
  progress.step(1);
  std::printf("%-16s %8s %12s %10s  %s\n", "group", "tensors", "max abs err", "tolerance",
              "result");
  for (const auto& g : report.groups())
    std::printf("%-16s %8d %12.3g %10.1g  %s\n", g.name.c_str(), g.count, g.max_abs, g.tol,
                g.failed ? "FAIL" : "ok");
  int failed = 0;
  for (const auto& c : report.checks) {
    if (a.all || !c.pass)
      std::printf("  %s %s:%s max abs %.3g (tol %.1g)%s%s\n", c.pass ? "ok  " : "FAIL",
                  c.file.c_str(), c.name.c_str(), c.max_abs, c.tol, c.note.empty() ? "" : " ",
                  c.note.c_str());
    failed += c.pass ? 0 : 1;
  }
  for (const auto& u : report.unchecked) log::warn("selftest: no check for ", u);
  std::printf("%zu tensors checked, %zu inputs, %zu unchecked, %d failed\n", report.checks.size(),
              report.inputs.size(), report.unchecked.size(), failed);
  VECSET_CHECK(failed == 0 && !report.checks.empty(), ErrorCode::kRuntime,
               "selftest golden: ", failed, " of ", report.checks.size(),
               " tensors outside tolerance in ", a.dir);
}

vecset::lab::Registrar registered_selftest("selftest", [](CLI::App& root) {
  auto* cmd = root.add_subcommand("selftest", "check this build against reference data");
  cmd->require_subcommand(1);
  auto args = std::make_shared<SelftestArgs>();
  auto* golden = cmd->add_subcommand(
      "golden", "run every case of a golden folder (vae/, transformer/, manifest-*.json)");
  golden->add_option("dir", args->dir, "golden folder, e.g. tests/data/golden/triposg")->required();
  golden->add_option("--chunk", args->chunk, "VAE decoder query chunk (0: all at once)");
  golden->add_flag("--all", args->all, "print every tensor, not only failures");
  golden->callback([args] {
    torch::NoGradGuard no_grad;
    run(*args);
  });
});

}  // namespace
