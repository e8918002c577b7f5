// The vecset program: the product commands (cli.h) and the research tier's (<vecset/lab.h>);
// every error becomes a message and an exit code here, once (docs/cli.md).
#include <cstdio>
#include <string>

#include <vecset/lab.h>
#include <vecset/vecset.h>

#include "cli.h"

int main(int argc, char** argv) {
  using namespace vecset;
  restart_with_tuned_allocator(argv);  // returns in the restarted program, or when not wanted
  keep_freed_memory_for_reuse();       // before the first large tensor
  CLI::App app{"vecset: VecSet 3D generative models and VecSet-Edit, native C++"};
  app.require_subcommand(1);
  auto& g = cli::globals();
  app.add_option("--threads", g.threads, "CPU threads (0: all cores)");
  app.add_flag("-v,--verbose", g.verbose, "debug logging");
  app.add_flag("-q,--quiet", g.quiet, "warnings and errors only");
  app.parse_complete_callback([&g] {
    if (g.verbose) set_log_level(LogLevel::kDebug);
    if (g.quiet) set_log_level(LogLevel::kWarn);
    // Every core unless told otherwise, shared between LibTorch and its BLAS.
    set_threads(g.threads);
  });
  cli::add_commands(app);
  lab::add_commands(app);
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
    if (!unknown.empty() && unknown[0] == '-')  // an option no command has, e.g. a misspelling
      std::fprintf(stderr,
                   "vecset: usage error: unknown option '%s'; %s (add --help for the options)\n",
                   unknown.c_str(), e.what());
    else if (!unknown.empty() && dynamic_cast<const CLI::RequiredError*>(&e))
      std::fprintf(stderr, "vecset: usage error: unknown command '%s' (vecset --help lists them)\n",
                   unknown.c_str());
    else
      std::fprintf(stderr, "vecset: usage error: %s (add --help for the options)\n", e.what());
    return static_cast<int>(ErrorCode::kUsage);
  } catch (const Error& e) {
    std::fprintf(stderr, "vecset: %s: %s\n", error_code_name(e.code()), e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    // The message without a backtrace (LibTorch appends one after "Exception raised from").
    std::string what = e.what();
    const auto cut = what.find("\nException raised from");
    if (cut != std::string::npos) what.resize(cut);
    std::fprintf(stderr, "vecset: error: %s\n", what.c_str());
    return 1;
  }
  return 0;
}
