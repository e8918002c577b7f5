#include "server.h"

#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>

#include <sys/socket.h>
#include <sys/stat.h>

#include "assets.h"
#include "http_error.h"
#include "jobs.h"
#include "requests.h"

namespace vecset::serve {
namespace sfs = std::filesystem;

namespace {

const char* content_type(const std::string& path) {
  const std::string ext = sfs::path(path).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  // A JavaScript type that the HTTP layer does not brotli-compress on every request (three.js is
  // 1.3 MB: 3 s of compression per load on this kind of machine, against 3 ms sent as it is).
  if (ext == ".js" || ext == ".mjs") return "application/x-javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".png") return "image/png";
  if (ext == ".jpg") return "image/jpeg";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".glb") return "model/gltf-binary";
  if (ext == ".obj") return "text/plain; charset=utf-8";
  if (ext == ".ply") return "application/octet-stream";
  if (ext == ".wasm") return "application/wasm";
  return "application/octet-stream";
}

void send_json(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void send_error(httplib::Response& res, int status, ErrorCode code, const std::string& message) {
  send_json(res, status, {{"error", {{"code", static_cast<int>(code)}, {"message", message}}}});
}

// A JSON endpoint's body must say so: a page of another site can send a text/plain or form body
// without asking first, never an application/json one.
nlohmann::json parse_body(const httplib::Request& req) {
  std::string type = req.get_header_value("Content-Type");
  type = type.substr(0, type.find(';'));
  while (!type.empty() && type.back() == ' ') type.pop_back();
  std::transform(type.begin(), type.end(), type.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (type != "application/json")
    throw HttpError(415, ErrorCode::kUsage,
                    "Content-Type: expected application/json for the JSON body of " + req.method +
                        " " + req.path.substr(0, 100) + ", got '" + type.substr(0, 60) + "'");
  try {
    return nlohmann::json::parse(req.body);
  } catch (const nlohmann::json::exception& e) {
    throw Error(ErrorCode::kUsage, std::string("the request body is not valid JSON: ") + e.what());
  }
}

// A path below `base` from request components: each one a plain name (no '.', '..', empty or
// hidden part). Empty when the path is not allowed.
std::string safe_join(const std::string& base, const std::string& rel) {
  std::string out = base;
  std::stringstream s(rel);
  std::string part;
  int parts = 0;
  while (std::getline(s, part, '/')) {
    if (!JobQueue::valid_file_name(part)) return "";
    out += "/" + part;
    ++parts;
  }
  return parts > 0 ? out : "";
}

long rss_bytes() {
  std::ifstream in("/proc/self/statm");
  long pages = 0, resident = 0;
  in >> pages >> resident;
  return resident * 4096;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// A Host value (or an Origin's host and port) split into its name, lower-case, with the brackets
// of an IPv6 address, and its port (empty when absent). False when it is malformed.
bool split_host(const std::string& value, std::string* name, std::string* port) {
  const std::string v = lower(value);
  size_t end = 0;
  if (!v.empty() && v[0] == '[') {
    end = v.find(']');
    if (end == std::string::npos) return false;
    ++end;
  } else {
    end = std::min(v.find(':'), v.size());
  }
  *name = v.substr(0, end);
  *port = end < v.size() ? v.substr(end + 1) : "";
  if (name->empty() || (end < v.size() && v[end] != ':')) return false;
  if (end < v.size() && (port->empty() || port->size() > 5)) return false;
  return std::all_of(port->begin(), port->end(), [](char c) { return c >= '0' && c <= '9'; });
}

// A name as Host writes it: an IPv6 address in brackets.
std::string host_form(const std::string& host) {
  const std::string h = lower(host);
  return std::count(h.begin(), h.end(), ':') > 1 && h[0] != '[' ? "[" + h + "]" : h;
}

// The bytes of the regular files below `folder` (symbolic links and the rest are not counted; a
// file of several hard links, as a mesh handed to a job is, counts once).
int64_t folder_bytes(const std::string& folder) {
  int64_t total = 0;
  std::set<std::pair<dev_t, ino_t>> linked;
  std::error_code ec;
  for (sfs::recursive_directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code fec;
    if (it->symlink_status(fec).type() != sfs::file_type::regular) continue;
    const auto n = it->file_size(fec);
    if (fec) continue;
    struct stat st {};
    if (it->hard_link_count(fec) > 1 && ::lstat(it->path().c_str(), &st) == 0 &&
        !linked.emplace(st.st_dev, st.st_ino).second)
      continue;
    total += static_cast<int64_t>(n);
  }
  return total;
}

// A query parameter that must be a whole number in [lo, hi] (400 naming it otherwise).
size_t count_param(const httplib::Request& req, const std::string& name, size_t def, size_t lo,
                   size_t hi) {
  if (!req.has_param(name)) return def;
  const std::string v = req.get_param_value(name);
  if (v.empty() || v.size() > 9 ||
      !std::all_of(v.begin(), v.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
      std::stoul(v) < lo || std::stoul(v) > hi)
    throw Error(ErrorCode::kUsage, name + ": '" + v.substr(0, 40) +
                                       "' is not a whole number from " + std::to_string(lo) +
                                       " to " + std::to_string(hi));
  return std::stoul(v);
}

bool same_secret(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

}  // namespace

bool is_loopback(const std::string& host) {
  const std::string h = lower(host);
  const bool v4 = h.rfind("127.", 0) == 0 && std::all_of(h.begin(), h.end(), [](char c) {
                    return (c >= '0' && c <= '9') || c == '.';
                  });
  return v4 || h == "localhost" || h == "::1" || h == "[::1]";
}

namespace {

// Refuses to serve a network without a token unless asked to (before anything is loaded).
const ServeOptions& checked(const ServeOptions& o) {
  if (!is_loopback(o.host) && o.token.empty() && !o.no_token)
    throw Error(ErrorCode::kUsage,
                "--host " + o.host +
                    " serves other machines, and without --token anyone who reaches this port "
                    "can upload files, run jobs and read every result: give --token T (or "
                    "$VECSET_TOKEN), or --no-token to serve without one anyway");
  return o;
}

}  // namespace

struct Server::Impl {
  ServeOptions options;
  Engine engine;
  nlohmann::json camera_info;  // the model's camera (model_camera_json)
  AssetStore assets;
  std::unique_ptr<JobKinds> job_kinds;
  std::unique_ptr<JobQueue> jobs;
  httplib::Server http;
  std::thread listener;
  int port = 0;
  nlohmann::json model_info;
  nlohmann::json demos = nlohmann::json::array();
  std::atomic<int> open_streams{0};  // event streams being served
  int listen_socket = -1;            // the bound socket, recorded by the socket-options hook
  // Held while the quota is enforced and while a job is accepted and queued, so that an asset
  // a new job names is not removed in between.
  std::mutex quota_mutex;
  std::mutex stop_mutex;
  std::condition_variable stopped_cv;
  bool stopped = false;

  std::vector<std::string> host_names;  // the names Host may give (host_form)

  explicit Impl(const ServeOptions& o)
      : options(checked(o)),
        engine(EngineOptions{o.model_dir, o.device, o.dtype, o.adaptive_kv}),
        assets(o.data_dir + "/assets", o.mesh_slots) {
    if (o.max_upload_bytes <= 0) throw Error(ErrorCode::kUsage, "--max-upload-mb must be positive");
    if (o.max_data_bytes < 0) throw Error(ErrorCode::kUsage, "--max-data-gb must be positive");
    if (o.max_queue < 1) throw Error(ErrorCode::kUsage, "--max-queue must be at least 1");
    host_names = {"127.0.0.1", "localhost", "[::1]"};
    if (!known_host(host_form(o.host))) host_names.push_back(host_form(o.host));
    for (const auto& h : o.allow_hosts) {
      std::string name, port;
      if (!split_host(host_form(h), &name, &port) || !port.empty())
        throw Error(ErrorCode::kUsage,
                    "--allow-host '" + h + "': expected a host name or address, without a port");
      host_names.push_back(name);
    }
    engine.load();
    model_info = nlohmann::json::parse(engine.describe_json());
    camera_info = nlohmann::json::parse(model_camera_json(engine.camera()));
    job_kinds = std::make_unique<JobKinds>(assets, engine.transformer_blocks(), o.model_dir);
    jobs = std::make_unique<JobQueue>(
        o.data_dir + "/jobs", o.max_queue,
        [this](const nlohmann::json& request, const std::string& folder, const JobControl& c) {
          job_kinds->run(engine, request, folder, c);
        });
    jobs->on_ended([this] {
      try {
        std::lock_guard<std::mutex> lock(quota_mutex);
        enforce_quota("");
      } catch (const std::exception& e) {
        write_log(LogLevel::kWarn, std::string("serve: the data folder's quota: ") + e.what());
      }
    });
    import_demos();
    // A data folder already over the quota (a smaller --max-data-gb, files put there by hand) is
    // trimmed by the same rules before anything is served, and reported when it stays over.
    if (o.max_data_bytes > 0) {
      std::lock_guard<std::mutex> lock(quota_mutex);
      const int64_t before = data_bytes();
      const int64_t after = enforce_quota("");
      if (before > o.max_data_bytes)
        write_log(LogLevel::kInfo, "serve: the data folder held " + std::to_string(before) +
                                       " bytes at start, over --max-data-gb (" +
                                       std::to_string(o.max_data_bytes) + " bytes); now " +
                                       std::to_string(after));
      if (after > o.max_data_bytes)
        write_log(LogLevel::kWarn,
                  "serve: the data folder holds " + std::to_string(after) +
                      " bytes, over --max-data-gb (" + std::to_string(o.max_data_bytes) +
                      " bytes), in what no rule removes: queued jobs, their inputs and the "
                      "demos; it is trimmed again as jobs end and files are uploaded");
    }
    routes();
  }

  int64_t data_bytes() const {
    return folder_bytes(options.data_dir + "/assets") + folder_bytes(options.data_dir + "/jobs");
  }

  // Under --max-data-gb: when assets/ and jobs/ together pass the quota, removes the oldest
  // ended jobs, then the assets that no job (of any state) names and no demo is, oldest first,
  // until under it. Never a queued or running job's folder or inputs, nor `keep` (the upload
  // being answered). The caller holds quota_mutex. Returns the size it leaves (0 without a quota).
  int64_t enforce_quota(const std::string& keep) {
    const int64_t quota = options.max_data_bytes;
    if (quota <= 0) return 0;
    const std::string jobs_dir = options.data_dir + "/jobs";
    int64_t size = data_bytes();
    if (size <= quota) return size;
    for (const auto& id : jobs->ended_oldest_first()) {
      if (size <= quota) return size;
      const int64_t bytes = folder_bytes(jobs_dir + "/" + id);
      try {
        jobs->remove(id);
        size -= bytes;
        write_log(LogLevel::kInfo, "serve: removed job " + id + " (over --max-data-gb)");
      } catch (const Error&) {
        // Running again or already removed: left as it is.
      }
    }
    std::set<std::string> used = jobs->referenced_assets();
    for (const auto& d : demos) used.insert(d.value("mesh", ""));
    used.insert(keep);
    for (const auto& id : assets.oldest_first()) {
      if (size <= quota) return size;
      if (used.count(id)) continue;
      size -= assets.remove(id);
      write_log(LogLevel::kInfo, "serve: removed asset " + id + " (over --max-data-gb)");
    }
    return size;
  }

  // The editor's demo objects (web/demos/demos.json) become assets.
  void import_demos() {
    const std::string index = options.web_dir + "/demos/demos.json";
    if (options.web_dir.empty() || !sfs::exists(index)) return;
    try {
      const auto j = nlohmann::json::parse(read_file(index));
      for (const auto& d : j.at("demos")) {
        const std::string file = d.at("file");
        const std::string path = safe_join(options.web_dir + "/demos", file);
        if (path.empty() || !sfs::exists(path)) continue;
        auto [info, fresh] = assets.add(read_file(path), file);
        nlohmann::json entry = d;
        entry["mesh"] = info["id"];
        entry.erase("file");
        demos.push_back(entry);
      }
    } catch (const std::exception& e) {
      write_log(LogLevel::kWarn,
                std::string("serve: the demo objects are not usable: ") + e.what());
    }
  }

  bool known_host(const std::string& name) const {
    return std::find(host_names.begin(), host_names.end(), name) != host_names.end();
  }

  // Host must name this server, so that a page of another site that got its name pointed at
  // this machine (DNS rebinding) is refused; Origin, when a browser sends it, must be the page's
  // own. Empty when the request may go on, else the message of its 403.
  std::string foreign(const httplib::Request& req) const {
    auto names = [&] {
      std::string out;
      for (const auto& n : host_names) out += (out.empty() ? "" : ", ") + n;
      return out + " or a name given by --allow-host";
    };
    std::string name, named_port;
    const std::string host = req.get_header_value("Host");
    if (!split_host(host, &name, &named_port) || !known_host(name))
      return "Host: '" + host.substr(0, 100) + "' is not a name of this server (expected " +
             names() + ", with or without the port)";
    if (!req.has_header("Origin")) return "";
    const std::string origin = lower(req.get_header_value("Origin"));
    const std::string own_port = std::to_string(port);
    if (origin.rfind("http://", 0) == 0 && split_host(origin.substr(7), &name, &named_port) &&
        known_host(name) && (named_port == own_port || (named_port.empty() && own_port == "80")))
      return "";
    return "Origin: '" + origin.substr(0, 100) +
           "' is not this server's page (expected no Origin or http://<host>:" + own_port +
           ", the host one of " + names() + ")";
  }

  bool authorised(const httplib::Request& req, httplib::Response& res) {
    if (options.token.empty()) return true;
    const std::string auth = req.get_header_value("Authorization");
    if (auth.rfind("Bearer ", 0) == 0 && same_secret(auth.substr(7), options.token)) return true;
    if (req.has_param("token") && same_secret(req.get_param_value("token"), options.token)) {
      // The page keeps it as a cookie, for the module imports and pictures it loads.
      if (req.path == "/")
        res.set_header("Set-Cookie",
                       "vecset_token=" + options.token + "; Path=/; HttpOnly; SameSite=Strict");
      return true;
    }
    const std::string cookie = req.get_header_value("Cookie");
    std::stringstream s(cookie);
    std::string part;
    while (std::getline(s, part, ';')) {
      while (!part.empty() && part[0] == ' ') part.erase(0, 1);
      if (part.rfind("vecset_token=", 0) == 0 && same_secret(part.substr(13), options.token))
        return true;
    }
    return false;
  }

  void send_file(httplib::Response& res, const std::string& path, bool cache = false) {
    if (path.empty() || !sfs::is_regular_file(path))
      throw Error(ErrorCode::kNotFound, "no such file");
    res.set_content(read_file(path), content_type(path));
    // Assets and job files never change under their names; three.js changes with the install.
    if (cache) res.set_header("Cache-Control", "max-age=86400");
  }

  void routes() {
    auto& h = http;
    h.set_payload_max_length(static_cast<size_t>(options.max_upload_bytes));
    h.new_task_queue = [n = options.http_threads] {
      return new httplib::ThreadPool(static_cast<size_t>(n));
    };
    // cpp-httplib's default sets SO_REUSEPORT, with which a second server binds the same port and
    // the kernel shares the connections between the two. SO_REUSEADDR alone still lets a server
    // restart at once on a port whose old connections wait in TIME_WAIT.
    h.set_socket_options([this](int sock) {
      const int yes = 1;
      ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
      listen_socket = sock;
    });
    h.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      res.set_header("X-Content-Type-Options", "nosniff");
      const std::string refused = foreign(req);
      if (!refused.empty()) {
        res.set_header("Connection", "close");  // its body, if any, is not read
        send_error(res, 403, ErrorCode::kUsage, refused);
        return httplib::Server::HandlerResponse::Handled;
      }
      if (!authorised(req, res)) {
        send_error(res, 401, ErrorCode::kUsage,
                   "this server needs its token: 'Authorization: Bearer <token>' or '?token='");
        return httplib::Server::HandlerResponse::Handled;
      }
      // Answered before the body is read. The HTTP layer limits a body by its Content-Length
      // alone: a chunked body of any size would be read into memory, and a Content-Length that
      // is not a number waits for its read timeout.
      if (req.has_header("Transfer-Encoding")) {
        res.set_header("Connection", "close");
        send_error(res, 411, ErrorCode::kUsage,
                   "request bodies need a Content-Length (Transfer-Encoding is not accepted)");
        return httplib::Server::HandlerResponse::Handled;
      }
      if (req.has_header("Content-Length")) {
        const std::string n = req.get_header_value("Content-Length");
        if (n.empty() || n.size() > 18 ||
            !std::all_of(n.begin(), n.end(), [](char c) { return c >= '0' && c <= '9'; })) {
          res.set_header("Connection", "close");
          send_error(res, 400, ErrorCode::kUsage,
                     "Content-Length '" + n.substr(0, 40) + "' is not a number of bytes");
          return httplib::Server::HandlerResponse::Handled;
        }
      }
      return httplib::Server::HandlerResponse::Unhandled;
    });
    h.set_exception_handler(
        [](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
          try {
            std::rethrow_exception(ep);
          } catch (const HttpError& e) {
            // Busy (a full queue, no mesh slot): worth asking again in a few seconds.
            if (e.status() == 503 && !res.has_header("Retry-After"))
              res.set_header("Retry-After", "5");
            send_error(res, e.status(), e.code(), e.what());
          } catch (const Error& e) {
            send_error(res, status_of(e.code()), e.code(), e.what());
          } catch (const std::exception& e) {
            send_error(res, 500, ErrorCode::kRuntime, e.what());
          } catch (...) {
            send_error(res, 500, ErrorCode::kRuntime, "unknown error");
          }
        });
    // Statuses set by the HTTP layer itself (413, 400 on a malformed request, 404 on no route).
    h.set_error_handler(httplib::Server::HandlerWithResponse(
        [](const httplib::Request& req, httplib::Response& res) {
          if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
          std::string msg = "HTTP " + std::to_string(res.status);
          ErrorCode code = ErrorCode::kUsage;
          if (res.status == 413)
            msg = "the request is larger than this server accepts (--max-upload-mb)";
          if (res.status == 404) {
            msg = "no endpoint " + req.method + " " + req.path.substr(0, 200) + " (docs/api.md)";
            code = ErrorCode::kNotFound;
          }
          if (res.status == 400) msg = "malformed request";
          send_error(res, res.status, code, msg);
          return httplib::Server::HandlerResponse::Handled;
        }));

    // The editor.
    h.Get("/", [this](const httplib::Request&, httplib::Response& res) {
      if (options.web_dir.empty())
        throw Error(ErrorCode::kNotFound, "this server has no editor (--web)");
      send_file(res, options.web_dir + "/index.html");
    });
    h.Get(R"(/static/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
      send_file(res, options.web_dir.empty() ? "" : safe_join(options.web_dir, req.matches[1]));
    });
    h.Get(R"(/vendor/three/(.+))", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string rel = req.matches[1];
      const bool allowed = rel.rfind("build/", 0) == 0 || rel.rfind("examples/jsm/", 0) == 0;
      send_file(res,
                allowed && !options.web_dir.empty()
                    ? safe_join(options.web_dir + "/node_modules/three", rel)
                    : "",
                true);
    });

    h.Get("/api/v1/health", [this](const httplib::Request&, httplib::Response& res) {
      const std::string running = jobs->running();
      send_json(res, 200,
                {{"status", "ok"},
                 {"version", version_string()},
                 {"model", options.model_dir},
                 {"device", to_string(options.device)},
                 {"dtype", to_string(resolve_dtype(options.dtype, options.device))},
                 {"model_info", model_info},
                 {"camera", camera_info},
                 {"domain", engine.domain().domain},
                 {"queue", {{"length", jobs->queue_length()}, {"capacity", jobs->capacity()}}},
                 {"running", running.empty() ? nlohmann::json(nullptr) : nlohmann::json(running)},
                 {"memory", {{"rss_bytes", rss_bytes()}}}});
    });
    h.Get("/api/v1/schema", [this](const httplib::Request&, httplib::Response& res) {
      auto s = job_kinds->schema();
      s["camera"] = camera_info;
      s["domain"] = {{"domain", engine.domain().domain}, {"notice", engine.domain().notice}};
      s["limits"] = {{"max_upload_bytes", options.max_upload_bytes},
                     {"max_render_size", 2048},
                     {"max_queue", options.max_queue}};
      send_json(res, 200, s);
    });
    h.Get("/api/v1/demos", [this](const httplib::Request&, httplib::Response& res) {
      send_json(res, 200, {{"demos", demos}});
    });

    h.Post("/api/v1/assets", [this](const httplib::Request& req, httplib::Response& res) {
      if (!req.is_multipart_form_data())
        throw HttpError(
            415, ErrorCode::kUsage,
            "POST /api/v1/assets takes multipart/form-data with the file in field 'file'");
      if (!req.has_file("file"))
        throw Error(ErrorCode::kUsage, "the multipart field 'file' is missing");
      const auto f = req.get_file_value("file");
      const int64_t quota = options.max_data_bytes;
      if (quota > 0 && static_cast<int64_t>(f.content.size()) > quota)
        throw HttpError(507, ErrorCode::kUsage,
                        "the file (" + std::to_string(f.content.size()) +
                            " bytes) cannot fit in the data folder's quota (--max-data-gb: " +
                            std::to_string(quota) + " bytes)");
      // Stored and the quota enforced at once: the new asset is kept, and no job can be
      // accepted between the two with an input about to be removed.
      std::unique_lock<std::mutex> lock(quota_mutex, std::defer_lock);
      if (quota > 0) lock.lock();
      auto [info, fresh] = assets.add(f.content, f.filename);
      if (quota > 0) enforce_quota(info.value("id", ""));
      send_json(res, fresh ? 201 : 200, info);
    });
    h.Get(R"(/api/v1/assets/([^/]+)/info)",
          [this](const httplib::Request& req, httplib::Response& res) {
            send_json(res, 200, assets.info(req.matches[1]));
          });
    h.Get(R"(/api/v1/assets/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
      send_file(res, assets.path(req.matches[1]), true);
    });

    h.Post("/api/v1/render", [this](const httplib::Request& req, httplib::Response& res) {
      std::string camera;
      res.set_content(render(parse_body(req), &camera), "image/png");
      res.set_header("X-Vecset-Camera", camera);
    });

    h.Post("/api/v1/jobs", [this](const httplib::Request& req, httplib::Response& res) {
      const auto body = parse_body(req);
      std::lock_guard<std::mutex> lock(quota_mutex);  // its inputs stay until it is queued
      const auto accepted = job_kinds->accept(body);
      auto job = jobs->submit(accepted, [&](const std::string& folder) {
        return job_kinds->command(accepted, folder);
      });
      send_json(res, 202, job);
    });
    h.Get("/api/v1/jobs", [this](const httplib::Request& req, httplib::Response& res) {
      const size_t limit = count_param(req, "limit", 50, 1, 500);
      const std::string after = req.has_param("after") ? req.get_param_value("after") : "";
      if (req.has_param("after") && !JobQueue::valid_id(after))
        throw Error(ErrorCode::kUsage, "after: '" + after.substr(0, 40) +
                                           "' is not a job id (12 digits: the previous page's "
                                           "next)");
      std::string next;
      auto page = jobs->list(limit, after, &next);
      send_json(res, 200,
                {{"jobs", std::move(page)},
                 {"next", next.empty() ? nlohmann::json(nullptr) : nlohmann::json(next)}});
    });
    h.Get(R"(/api/v1/jobs/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
      send_json(res, 200, jobs->get(req.matches[1]));
    });
    h.Post(R"(/api/v1/jobs/([^/]+)/cancel)",
           [this](const httplib::Request& req, httplib::Response& res) {
             send_json(res, 200, jobs->cancel(req.matches[1]));
           });
    h.Delete(R"(/api/v1/jobs/([^/]+))",
             [this](const httplib::Request& req, httplib::Response& res) {
               send_json(res, 200, jobs->remove(req.matches[1]));
             });
    h.Get(R"(/api/v1/jobs/([^/]+)/files/([^/]+))",
          [this](const httplib::Request& req, httplib::Response& res) {
            send_file(res, jobs->file(req.matches[1], req.matches[2]));
          });
    h.Get(R"(/api/v1/jobs/([^/]+)/events)",
          [this](const httplib::Request& req, httplib::Response& res) {
            const std::string id = req.matches[1];
            jobs->get(id);  // an unknown id is a 404 before the stream starts
            // Each open stream holds one HTTP thread: at most half of them stream, so that a
            // client opening many streams cannot stop the server from answering anything else.
            if (open_streams.fetch_add(1) >= std::max(1, options.http_threads / 2)) {
              open_streams.fetch_sub(1);
              res.set_header("Retry-After", "5");
              res.set_header("Connection", "close");  // frees the thread at once
              throw HttpError(503, ErrorCode::kUsage,
                              "too many event streams are open; poll GET /api/v1/jobs/" + id +
                                  " instead, or retry later");
            }
            auto cursor = std::make_shared<EventCursor>();
            auto quiet = std::make_shared<int>(0);
            res.set_header("Cache-Control", "no-cache");
            res.set_chunked_content_provider(
                "text/event-stream",
                [this, id, cursor, quiet](size_t, httplib::DataSink& sink) {
                  // Waits in 1 s slices so that a client that has gone away frees its thread
                  // within a second; a heartbeat every 5 s keeps idle connections open.
                  if (!sink.is_writable()) return false;
                  Events ev;
                  try {
                    ev = jobs->wait(id, *cursor, std::chrono::seconds(1));
                  } catch (const Error&) {
                    return false;  // removed (DELETE) after the stream began
                  }
                  std::string out;
                  for (const auto& l : ev.logs) out += "event: log\ndata: " + l.dump() + "\n\n";
                  if (ev.ended || ev.stopped) {
                    // done: the job has ended; stopped: the server is stopping, the job has not.
                    out += std::string(ev.ended ? "event: done" : "event: stopped") +
                           "\ndata: " + ev.job.dump() + "\n\n";
                    sink.write(out.data(), out.size());
                    sink.done();
                    return true;
                  }
                  if (ev.changed) out += "event: progress\ndata: " + ev.job.dump() + "\n\n";
                  if (out.empty() && ++*quiet % 5 != 0) return true;
                  if (out.empty()) out = ": heartbeat\n\n";
                  return sink.write(out.data(), out.size());
                },
                [this](bool) { open_streams.fetch_sub(1); });
          });
  }

  // The PNG of a render, and in `camera` where its camera sat (PlacedCamera::to_json).
  std::string render(const nlohmann::json& b, std::string* camera) {
    if (!b.is_object()) throw Error(ErrorCode::kUsage, "the request body: expected a JSON object");
    for (auto it = b.begin(); it != b.end(); ++it) {
      static const std::vector<std::string> known = {"mesh",       "azimuth",  "elevation",
                                                     "projection", "distance", "fov",
                                                     "ortho_half", "size",     "pass"};
      if (std::find(known.begin(), known.end(), it.key()) == known.end())
        throw Error(ErrorCode::kUsage, it.key().substr(0, 60) +
                                           ": unknown key (known: mesh, azimuth, elevation, "
                                           "projection, distance, fov, ortho_half, size, pass)");
    }
    if (!b.contains("mesh") || !b["mesh"].is_string())
      throw Error(ErrorCode::kUsage, "mesh is required: an asset id");
    auto num = [&](const char* k, double def, double lo, double hi, bool integer) {
      return b.contains(k) ? number_field(b[k], k, lo, hi, integer) : def;
    };
    RenderSettings s;
    s.camera = ViewCamera{};
    s.camera.azimuth_deg = static_cast<float>(num("azimuth", 0, -360, 360, false));
    s.camera.elevation_deg = static_cast<float>(num("elevation", 0, -89.9, 89.9, false));
    s.camera.distance = static_cast<float>(num("distance", 1.8, 0.01, 1000, false));
    s.camera.fov_deg = static_cast<float>(num("fov", 49.13, 1, 179, false));
    s.camera.ortho_half = static_cast<float>(num("ortho_half", 0.5, 0.001, 1000, false));
    if (b.contains("projection")) {
      if (!b["projection"].is_string())
        throw Error(ErrorCode::kUsage, "projection: expected model | perspective | orthographic");
      s.camera.projection = parse_projection(b["projection"].get<std::string>());
    } else {
      s.camera.projection = Projection::kModel;
    }
    s.model = engine.camera();
    s.size = static_cast<int>(num("size", engine.camera().image_size, 16, 2048, true));
    const std::string pass = b.value("pass", std::string("color"));
    static const std::map<std::string, RenderPass> passes = {{"color", RenderPass::kView},
                                                             {"normal", RenderPass::kNormal},
                                                             {"depth", RenderPass::kDepth},
                                                             {"mask", RenderPass::kMask}};
    auto p = passes.find(pass);
    if (p == passes.end())
      throw Error(ErrorCode::kUsage, "pass: expected color | normal | depth | mask");
    s.pass = p->second;
    const auto mesh = assets.mesh(b["mesh"], "mesh");
    const ImageBuffer img = render_view(*mesh, s);
    *camera = place_camera(*mesh, s).to_json();
    const auto png = encode_png(img);
    return std::string(png.begin(), png.end());
  }
};

Server::Server(const ServeOptions& options) : impl_(std::make_unique<Impl>(options)) {}

Server::~Server() {
  stop();
}

void Server::start() {
  Impl& m = *impl_;
  m.port = m.options.port == 0
               ? m.http.bind_to_any_port(m.options.host)
               : (m.http.bind_to_port(m.options.host, m.options.port) ? m.options.port : -1);
  if (m.port <= 0)
    throw Error(ErrorCode::kUsage, "cannot listen on " + m.options.host + ":" +
                                       std::to_string(m.options.port) +
                                       " (in use, or not an address of this machine)");
  // cpp-httplib listens with a backlog of 5: clients that connect at once beyond it (a page's
  // requests while the listener waits for a core) wait a second per SYN retransmission. Listening
  // again on the bound socket only raises the queue's length.
  if (m.listen_socket >= 0) ::listen(m.listen_socket, SOMAXCONN);
  set_log_sink([this](LogLevel level, const std::string& message) {
    static const char* names[] = {"debug", "info", "warn", "error", "quiet"};
    std::cerr << "vecset " << names[static_cast<int>(level)] << ": " << message << "\n";
    if (impl_) impl_->jobs->log(names[static_cast<int>(level)], message);
  });
  m.jobs->start();
  m.listener = std::thread([&m] { m.http.listen_after_bind(); });
}

int Server::port() const {
  return impl_->port;
}

std::string Server::url() const {
  return "http://" + host_form(impl_->options.host) + ":" + std::to_string(impl_->port) + "/";
}

void Server::wait() {
  std::unique_lock<std::mutex> lock(impl_->stop_mutex);
  impl_->stopped_cv.wait(lock, [&] { return impl_->stopped; });
}

void Server::stop() {
  if (!impl_) return;
  {
    std::lock_guard<std::mutex> lock(impl_->stop_mutex);
    if (impl_->stopped) return;
    impl_->stopped = true;
  }
  impl_->jobs->stop();  // wakes the event streams too
  impl_->http.stop();
  if (impl_->listener.joinable()) impl_->listener.join();
  set_log_sink({});
  impl_->stopped_cv.notify_all();
}

}  // namespace vecset::serve
