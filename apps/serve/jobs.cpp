#include "jobs.h"

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "http_error.h"

namespace vecset::serve {
namespace sfs = std::filesystem;

namespace {

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string format_id(uint64_t n) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%012llu", static_cast<unsigned long long>(n));
  return buf;
}

bool ended(const std::string& state) {
  return state == "done" || state == "failed" || state == "cancelled";
}

// Files a job wrote (its outputs): everything in its folder but its own records and temporaries.
std::vector<std::string> output_files(const std::string& folder) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : sfs::directory_iterator(folder, ec)) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || name == "job.json" || name == "state.json" ||
        !JobQueue::valid_file_name(name) || name.find(".tmp") != std::string::npos ||
        name.find(".part") != std::string::npos)
      continue;
    out.push_back(name);
  }
  std::sort(out.begin(), out.end(), [](const std::string& a, const std::string& b) {
    // The result first, then the report, then the rest by name.
    auto rank = [](const std::string& n) {
      return n == "result.glb" ? 0 : n == "report.json" ? 1 : 2;
    };
    return rank(a) != rank(b) ? rank(a) < rank(b) : a < b;
  });
  return out;
}

}  // namespace

struct JobQueue::Job {
  std::string id;
  nlohmann::json request;
  std::string command;
  std::string state = "queued";
  std::string stage;
  int step = 0, steps = 0;
  std::string created, started, finished;
  double seconds = 0;
  nlohmann::json error = nullptr;
  std::vector<std::string> files;
  // Live only.
  std::atomic<bool> cancel{false};
  bool cancel_requested = false;
  std::chrono::steady_clock::time_point t_start, t_stage;
  int stage_first_step = 0;
  double eta = -1;
  uint64_t version = 1;
  std::vector<nlohmann::json> logs;
  std::string folder;
  std::string write_error;  // a state write that failed while the job ran (it then fails)
};

bool JobQueue::valid_id(const std::string& id) {
  return id.size() == 12 &&
         std::all_of(id.begin(), id.end(), [](char c) { return c >= '0' && c <= '9'; });
}

bool JobQueue::valid_file_name(const std::string& name) {
  if (name.empty() || name.size() > 128 || name[0] == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '.' || c == '-';
  });
}

JobQueue::JobQueue(std::string folder, int max_queue, JobRunner runner)
    : folder_(std::move(folder)), max_queue_(max_queue), runner_(std::move(runner)) {
  sfs::create_directories(folder_);
  std::vector<std::string> requeue;
  for (const auto& e : sfs::directory_iterator(folder_)) {
    const std::string id = e.path().filename().string();
    if (e.is_directory() && id.rfind(".removed-", 0) == 0) {
      std::error_code ec;  // a removal that the server did not finish
      sfs::remove_all(e.path(), ec);
      continue;
    }
    if (!e.is_directory() || !valid_id(id)) continue;
    next_id_ = std::max<uint64_t>(next_id_, std::stoull(id) + 1);
    auto job = std::make_shared<Job>();
    job->id = id;
    job->folder = e.path().string();
    try {
      job->request = nlohmann::json::parse(read_file((e.path() / "job.json").string()));
      const auto st = nlohmann::json::parse(read_file((e.path() / "state.json").string()));
      job->state = st.value("state", "failed");
      job->stage = st.value("stage", "");
      job->step = st.value("step", 0);
      job->steps = st.value("steps", 0);
      job->created = st.value("created", "");
      job->started = st.value("started", "");
      job->finished = st.value("finished", "");
      job->seconds = st.value("seconds", 0.0);
      job->command = st.value("command", "");
      job->error = st.contains("error") ? st["error"] : nlohmann::json(nullptr);
    } catch (const std::exception& ex) {
      job->state = "failed";
      job->error = {{"code", static_cast<int>(ErrorCode::kCorrupt)},
                    {"message", std::string("the job's records are unreadable: ") + ex.what()}};
    }
    if (job->state == "running") {
      job->state = "failed";
      job->finished = now_utc();
      job->error = {{"code", static_cast<int>(ErrorCode::kRuntime)},
                    {"message", "the server stopped while the job ran"}};
    }
    job->files = output_files(job->folder);
    if (job->state == "queued") requeue.push_back(id);
    // A full disk does not keep the server from starting; the state is rewritten at the next
    // change.
    const std::string failed = try_persist(*job);
    if (!failed.empty()) write_log(LogLevel::kWarn, "serve: job " + id + ": " + failed);
    jobs_[id] = std::move(job);
  }
  std::sort(requeue.begin(), requeue.end());
  queue_.assign(requeue.begin(), requeue.end());
}

JobQueue::~JobQueue() {
  stop();
}

void JobQueue::start() {
  if (!worker_.joinable()) worker_ = std::thread([this] { worker(); });
}

void JobQueue::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    if (!running_.empty()) jobs_.at(running_)->cancel = true;
  }
  changed_.notify_all();
  if (worker_.joinable()) worker_.join();
}

JobQueue::Job& JobQueue::find(const std::string& id) const {
  if (!valid_id(id))
    throw Error(ErrorCode::kUsage,
                "job id '" + id.substr(0, 80) + "' is malformed (expected 12 digits)");
  auto it = jobs_.find(id);
  if (it == jobs_.end()) throw Error(ErrorCode::kNotFound, "no job " + id);
  return *it->second;
}

nlohmann::json JobQueue::to_json(const Job& j) const {
  nlohmann::json out = {
      {"id", j.id},
      {"kind", j.request.is_object() ? j.request.value("kind", "") : ""},
      {"state", j.state},
      {"stage", j.stage},
      {"step", j.step},
      {"steps", j.steps},
      {"queue_position", nullptr},
      {"eta_s", nullptr},
      {"created", j.created},
      {"started", j.started.empty() ? nlohmann::json(nullptr) : nlohmann::json(j.started)},
      {"finished", j.finished.empty() ? nlohmann::json(nullptr) : nlohmann::json(j.finished)},
      {"seconds", j.seconds},
      {"cancel_requested", j.cancel_requested},
      {"error", j.error},
      {"files", j.files},
      {"request", j.request},
      {"command", j.command}};
  if (j.state == "queued") {
    auto it = std::find(queue_.begin(), queue_.end(), j.id);
    if (it != queue_.end()) out["queue_position"] = it - queue_.begin();
  }
  if (j.state == "running") {
    out["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - j.t_start).count();
    if (j.eta >= 0) out["eta_s"] = j.eta;
  }
  return out;
}

void JobQueue::persist(const Job& j) const {
  nlohmann::json st = {{"state", j.state},       {"stage", j.stage},     {"step", j.step},
                       {"steps", j.steps},       {"created", j.created}, {"started", j.started},
                       {"finished", j.finished}, {"seconds", j.seconds}, {"error", j.error},
                       {"command", j.command}};
  save_text(j.folder + "/state.json", st.dump(2) + "\n");
}

std::string JobQueue::try_persist(const Job& j) const {
  try {
    persist(j);
    return "";
  } catch (const std::exception& e) {
    return std::string("cannot record the job's state: ") + e.what();
  }
}

nlohmann::json JobQueue::submit(const nlohmann::json& request,
                                const std::function<std::string(const std::string&)>& command) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (stopping_) throw HttpError(503, ErrorCode::kRuntime, "the server is stopping");
  if (static_cast<int>(queue_.size()) >= max_queue_)
    throw HttpError(503, ErrorCode::kRuntime,
                    "the queue is full (" + std::to_string(max_queue_) +
                        " jobs waiting); try again when one has finished");
  auto job = std::make_shared<Job>();
  job->id = format_id(next_id_++);
  job->request = request;
  job->created = now_utc();
  job->folder = folder_ + "/" + job->id;
  job->command = command(job->folder);
  sfs::create_directories(job->folder);
  save_text(job->folder + "/job.json", request.dump(2) + "\n");
  persist(*job);
  const std::string id = job->id;
  jobs_[id] = std::move(job);
  queue_.push_back(id);
  auto out = to_json(*jobs_[id]);
  lock.unlock();
  changed_.notify_all();
  return out;
}

nlohmann::json JobQueue::get(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return to_json(find(id));
}

nlohmann::json JobQueue::list(size_t limit, const std::string& after, std::string* next) const {
  std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::json out = nlohmann::json::array();
  next->clear();
  // Ids sort as numbers (12 digits): the page starts at the newest job older than `after`.
  auto it = after.empty() ? jobs_.rbegin() : std::make_reverse_iterator(jobs_.lower_bound(after));
  for (; it != jobs_.rend() && out.size() < limit; ++it) out.push_back(to_json(*it->second));
  if (it != jobs_.rend() && !out.empty()) *next = out.back()["id"].get<std::string>();
  return out;
}

nlohmann::json JobQueue::cancel(const std::string& id) {
  std::unique_lock<std::mutex> lock(mutex_);
  Job& j = find(id);
  if (ended(j.state))
    throw HttpError(409, ErrorCode::kUsage, "job " + id + " has already ended (" + j.state + ")");
  if (j.state == "queued") {
    queue_.erase(std::remove(queue_.begin(), queue_.end(), id), queue_.end());
    j.state = "cancelled";
    j.finished = now_utc();
    j.error = {{"code", static_cast<int>(ErrorCode::kCancelled)},
               {"message", "cancelled before it started"}};
    // Cancelled in memory even when the disk is full (a restart would queue it again).
    try_persist(j);
  } else {
    j.cancel = true;
    j.cancel_requested = true;
  }
  ++j.version;
  auto out = to_json(j);
  lock.unlock();
  changed_.notify_all();
  return out;
}

nlohmann::json JobQueue::remove(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  Job& j = find(id);
  if (!ended(j.state))
    throw HttpError(409, ErrorCode::kUsage,
                    "job " + id + " is " + j.state +
                        ": only a job that has ended (done, failed, cancelled) can be removed; "
                        "cancel it first (POST /api/v1/jobs/" +
                        id + "/cancel)");
  auto out = to_json(j);
  // Renamed first, so that a removal cut short never leaves half a job; a restart removes what
  // is left of it.
  const std::string gone = folder_ + "/.removed-" + id;
  std::error_code ec;
  sfs::remove_all(gone, ec);
  sfs::rename(j.folder, gone, ec);
  if (ec && sfs::exists(j.folder))
    throw Error(ErrorCode::kRuntime, "cannot remove job " + id + "'s folder: " + ec.message());
  sfs::remove_all(gone, ec);
  jobs_.erase(id);
  return out;
}

std::vector<std::string> JobQueue::ended_oldest_first() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> out;
  for (const auto& [id, j] : jobs_)
    if (ended(j->state)) out.push_back(id);
  return out;
}

std::set<std::string> JobQueue::referenced_assets() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::set<std::string> out;
  for (const auto& [id, j] : jobs_) {
    if (!j->request.is_object() || !j->request.contains("inputs") ||
        !j->request["inputs"].is_object())
      continue;
    for (const auto& v : j->request["inputs"]) {
      if (v.is_string()) out.insert(v.get<std::string>());
      if (v.is_array())  // inputs.more_views: each view's image assets
        for (const auto& view : v)
          if (view.is_object())
            for (const auto& id : view)
              if (id.is_string()) out.insert(id.get<std::string>());
    }
  }
  return out;
}

std::string JobQueue::file(const std::string& id, const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const Job& j = find(id);
  if (!valid_file_name(name))
    throw Error(ErrorCode::kUsage, "file name '" + name.substr(0, 80) +
                                       "' is malformed (letters, digits, '_', '.', '-')");
  if (std::find(j.files.begin(), j.files.end(), name) == j.files.end())
    throw Error(ErrorCode::kNotFound, "job " + id + " has no file '" + name + "'");
  return j.folder + "/" + name;
}

Events JobQueue::wait(const std::string& id, EventCursor& cursor,
                      std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  find(id);
  const std::shared_ptr<Job> keep = jobs_.at(id);  // alive even when it is removed meanwhile
  Job* j = keep.get();
  changed_.wait_for(lock, timeout, [&] {
    return stopping_ || j->version != cursor.version || j->logs.size() != cursor.logs ||
           ended(j->state);
  });
  Events ev;
  ev.changed = j->version != cursor.version;
  ev.logs.assign(j->logs.begin() + static_cast<long>(std::min(cursor.logs, j->logs.size())),
                 j->logs.end());
  ev.ended = ended(j->state);
  ev.stopped = stopping_ && !ev.ended;
  ev.job = to_json(*j);
  cursor.version = j->version;
  cursor.logs = j->logs.size();
  return ev;
}

void JobQueue::log(const std::string& level, const std::string& message) {
  if (std::this_thread::get_id() != worker_id_.load()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (running_.empty()) return;
    auto& logs = jobs_.at(running_)->logs;
    if (logs.size() < 2000) logs.push_back({{"level", level}, {"message", message}});
  }
  changed_.notify_all();
}

int JobQueue::queue_length() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(queue_.size());
}

std::string JobQueue::running() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return running_;
}

void JobQueue::worker() {
  worker_id_ = std::this_thread::get_id();
  for (;;) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      job = jobs_.at(queue_.front());
      queue_.pop_front();
      running_ = job->id;
      job->state = "running";
      job->started = now_utc();
      job->t_start = job->t_stage = std::chrono::steady_clock::now();
      ++job->version;
      // A job whose state cannot be written is not run: it fails, and the worker goes on.
      job->write_error = try_persist(*job);
    }
    changed_.notify_all();
    run(*job);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      running_.clear();
      ++job->version;
    }
    changed_.notify_all();
    if (on_ended_) on_ended_();
  }
}

void JobQueue::run(Job& job) {
  JobControl control;
  control.cancel = &job.cancel;
  control.on_progress = [this, &job](const Progress& p) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const auto now = std::chrono::steady_clock::now();
      const bool new_stage = p.stage != job.stage;
      if (new_stage || p.step < job.step) {
        job.t_stage = now;
        job.stage_first_step = p.step;
        job.eta = -1;
      } else if (p.steps > 0 && p.step > job.stage_first_step) {
        // The stage's remaining steps at its rate so far.
        const double per_step = std::chrono::duration<double>(now - job.t_stage).count() /
                                (p.step - job.stage_first_step);
        job.eta = per_step * (p.steps - p.step);
      }
      job.stage = p.stage;
      job.step = p.step;
      job.steps = p.steps;
      ++job.version;
      // A failed state write stops the job at its next step (it is reported failed below).
      if (new_stage && job.write_error.empty()) {
        job.write_error = try_persist(job);
        if (!job.write_error.empty()) job.cancel = true;
      }
    }
    changed_.notify_all();
  };
  std::string state = "done";
  nlohmann::json error = nullptr;
  try {
    if (job.write_error.empty()) runner_(job.request, job.folder, control);
  } catch (const Error& e) {
    state = e.code() == ErrorCode::kCancelled ? "cancelled" : "failed";
    error = {{"code", e.exit_code()}, {"message", e.what()}};
  } catch (const std::exception& e) {
    state = "failed";
    error = {{"code", static_cast<int>(ErrorCode::kRuntime)}, {"message", e.what()}};
  } catch (...) {
    state = "failed";
    error = {{"code", static_cast<int>(ErrorCode::kRuntime)}, {"message", "unknown error"}};
  }
  release_freed_memory();  // the job's freed blocks back to the system before it is reported done
  std::string write_error;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job.finished = now_utc();
    job.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - job.t_start).count();
    job.eta = -1;
    job.files = output_files(job.folder);
    job.state = state;
    job.error = error;
    // A state write that failed, before or now: the job is failed with its reason (state.json
    // may still say "running", which a restart reports as failed too).
    if (job.write_error.empty()) job.write_error = try_persist(job);
    if (!job.write_error.empty()) {
      write_error = job.write_error;
      job.state = "failed";
      job.error = {{"code", static_cast<int>(ErrorCode::kRuntime)}, {"message", write_error}};
      try_persist(job);
    }
  }
  // Outside the lock: the log sink attaches the worker's messages to the job under it.
  if (!write_error.empty())
    write_log(LogLevel::kError, "serve: job " + job.id + " failed: " + write_error);
}

}  // namespace vecset::serve
