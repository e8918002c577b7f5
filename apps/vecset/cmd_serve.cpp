// vecset serve: the HTTP API and the web editor over one loaded model (docs/api.md).
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "cli.h"
#include "serve/server.h"

#ifndef VECSET_WEB_DIR
#define VECSET_WEB_DIR ""
#endif

namespace vecset::cli {

void add_serve_command(CLI::App& root) {
  auto o = std::make_shared<serve::ServeOptions>();
  o->web_dir = VECSET_WEB_DIR;
  auto upload_mb = std::make_shared<double>(64);
  auto data_gb = std::make_shared<double>(0);
  auto* cmd = root.add_subcommand(
      "serve", "HTTP API with a job queue and the web editor (docs/api.md); Ctrl-C stops it");
  auto engine = std::make_shared<EngineOptions>();
  add_model_options(cmd, *engine);
  cmd->add_option("--host", o->host, "address to listen on (127.0.0.1: this machine only)")
      ->capture_default_str();
  cmd->add_option("--port", o->port, "port (0: any free one)")
      ->capture_default_str()
      ->check(CLI::Range(0, 65535));
  cmd->add_option("--data", o->data_dir, "folder of assets and jobs (kept across restarts)")
      ->capture_default_str();
  cmd->add_option("--max-upload-mb", *upload_mb, "largest request body, MB")
      ->capture_default_str()
      ->check(CLI::Range(0.001, 65536.0));
  cmd->add_option("--max-data-gb", *data_gb,
                  "quota of the data folder, GB: past it the oldest ended jobs, then unused "
                  "assets, are removed (default: none)")
      ->check(CLI::Validator(
          [](std::string& v) -> std::string {
            char* end = nullptr;
            const double gb = std::strtod(v.c_str(), &end);
            if (end == v.c_str() || *end != '\0' || !(gb > 0) || gb > 1e9)
              return "'" + v +
                     "' is not a positive number of GB (a quota of 0 would remove "
                     "every job and asset; leave the option out for none)";
            return "";
          },
          "GB > 0"));
  cmd->add_option("--max-queue", o->max_queue, "jobs that may wait")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--token", o->token, "require this token on every request (also $VECSET_TOKEN)");
  cmd->add_flag("--no-token", o->no_token,
                "serve a --host that is not this machine only without a token (refused otherwise)");
  cmd->add_option("--allow-host", o->allow_hosts,
                  "a host name that requests may name in Host and Origin besides the bound "
                  "address, 127.0.0.1, localhost and [::1] (repeatable)");
  cmd->add_option("--web", o->web_dir, "the editor's files (index.html, node_modules/three)")
      ->capture_default_str();
  cmd->callback([o, engine, upload_mb, data_gb] {
    o->model_dir = engine->model_dir;
    o->device = engine->device;
    o->dtype = engine->dtype;
    o->adaptive_kv = engine->adaptive_kv;
    o->max_upload_bytes = static_cast<int64_t>(*upload_mb * 1024 * 1024);
    o->max_data_bytes = static_cast<int64_t>(*data_gb * 1024 * 1024 * 1024);
    if (o->token.empty())
      if (const char* t = std::getenv("VECSET_TOKEN")) o->token = t;
    // Ctrl-C and SIGTERM are taken by this thread (sigwait), not by whichever thread they hit.
    sigset_t stop_signals;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGINT);
    sigaddset(&stop_signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
    serve::Server server(*o);
    server.start();
    std::printf("vecset serve: %s (model %s; Ctrl-C stops)\n", server.url().c_str(),
                o->model_dir.c_str());
    std::fflush(stdout);
    int sig = 0;
    sigwait(&stop_signals, &sig);
    write_log(LogLevel::kInfo, "serve: stopping (the running job is cancelled)");
    server.stop();
  });
}

}  // namespace vecset::cli
