#include <torch/torch.h>

#include <cstdio>
#include <map>

#include "cli.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/log.h"
#include "core/threads.h"

namespace vecset::cli {

Globals& globals() {
  static Globals g;
  return g;
}

static std::map<std::string, Setup>& registry() {
  static std::map<std::string, Setup> r;
  return r;
}

Registrar::Registrar(const char* name, Setup setup) {
  registry()[name] = std::move(setup);
}

CLI::App* group(CLI::App& root, const std::string& name, const std::string& description) {
  for (auto* sub : root.get_subcommands([](CLI::App*) { return true; }))
    if (sub->get_name() == name) return sub;
  auto* g = root.add_subcommand(name, description);
  g->require_subcommand(1);
  return g;
}

}  // namespace vecset::cli

int main(int argc, char** argv) {
  using namespace vecset;
  keep_freed_memory_for_reuse();  // before the first large tensor (core/allocator.h)
  CLI::App app{"vecset: VecSet 3D generative models and VecSet-Edit, native C++"};
  app.require_subcommand(1);
  auto& g = cli::globals();
  app.add_option("--threads", g.threads, "CPU threads (0: all cores)");
  app.add_flag("-v,--verbose", g.verbose, "debug logging");
  app.add_flag("-q,--quiet", g.quiet, "warnings and errors only");
  app.parse_complete_callback([&g] {
    if (g.verbose) log::set_level(log::Level::kDebug);
    if (g.quiet) log::set_level(log::Level::kWarn);
    // Every core unless told otherwise, shared between LibTorch and its BLAS (core/threads.h).
    set_cpu_threads(g.threads);
  });
  for (auto& [name, setup] : cli::registry()) setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    // Command-line mistakes are usage errors (exit 2), naming what was not understood.
    std::string unknown;
    for (CLI::App* a = &app; a != nullptr;) {
      for (const auto& r : a->remaining()) unknown += (unknown.empty() ? "" : " ") + r;
      const auto parsed = a->get_subcommands();
      a = parsed.empty() ? nullptr : parsed.front();
    }
    if (!unknown.empty() && dynamic_cast<const CLI::RequiredError*>(&e))
      std::fprintf(stderr, "vecset: usage error: unknown command '%s' (vecset --help lists them)\n",
                   unknown.c_str());
    else
      std::fprintf(stderr, "vecset: usage error: %s (add --help for the options)\n", e.what());
    return static_cast<int>(ErrorCode::kUsage);
  } catch (const Error& e) {
    std::fprintf(stderr, "vecset: %s: %s\n", error_code_name(e.code()), e.what());
    return e.exit_code();
  } catch (const c10::Error& e) {
    std::fprintf(stderr, "vecset: tensor error: %s\n", e.what_without_backtrace());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vecset: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
