// `vecset serve`: an HTTP API over one loaded vecset::Engine, a job queue whose state lives in a
// data folder, and the web editor's files (docs/api.md).
//
//   Server server(options);   loads the model, reads the data folder (jobs survive a restart)
//   server.start();           binds (port 0: any free one) and serves on its own threads
//   server.port(); ...        the bound port
//   server.stop();            stops listening, cancels the running job, joins every thread
//
// One worker thread runs the jobs one at a time, first in first out, from a bounded queue; the
// HTTP threads answer status, lists, renders and uploads meanwhile.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <vecset/vecset.h>

namespace vecset::serve {

struct ServeOptions {
  std::string model_dir;
  Device device;
  Dtype dtype = Dtype::kAuto;
  float adaptive_kv = 0.f;  // EngineOptions::adaptive_kv
  std::string host = "127.0.0.1";
  int port = 8080;  // 0: any free port
  std::string data_dir = "vecset-data";
  std::string web_dir;  // the editor's files (index.html, ...); empty: no editor
  int64_t max_upload_bytes = 64ll << 20;
  // The data folder's quota (assets and jobs), 0: none. Past it, the oldest ended jobs are
  // removed, then the assets no job names; never a queued or running job's files.
  int64_t max_data_bytes = 0;
  int max_queue = 16;
  std::string token;  // when set, required on every request
  // A bind to an address that is not a loopback one needs a token, unless this says otherwise.
  bool no_token = false;
  // Host names that requests may name besides the bound address and the loopback names
  // (127.0.0.1, localhost, [::1]): in Host, and as http://NAME:PORT in Origin.
  std::vector<std::string> allow_hosts;
  int http_threads = 32;
  int mesh_slots = 0;  // meshes requests may load or hold at once (0: max(2, the cores))
};

// Whether `host` (an address or name to bind to) is this machine only: localhost, ::1, 127.x.
bool is_loopback(const std::string& host);

class Server {
 public:
  explicit Server(const ServeOptions& options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  void start();
  int port() const;
  std::string url() const;
  // Blocks until stop() is called from another thread (or a signal handler's thread).
  void wait();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vecset::serve
