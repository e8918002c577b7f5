// The job queue of `vecset serve`: each job a folder <data>/jobs/<id>/ with job.json (the request
// as accepted) and state.json (rewritten atomically on every change of state or stage), one
// worker thread that runs them first in first out, cancel, and the events a client follows.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <vecset/vecset.h>
#include <nlohmann/json.hpp>

namespace vecset::serve {

// Runs one job: the request as accepted, the job's folder (outputs go there), progress and cancel.
using JobRunner = std::function<void(const nlohmann::json& request, const std::string& folder,
                                     const JobControl& control)>;

// What a follower of a job has seen so far (GET /jobs/{id}/events).
struct EventCursor {
  uint64_t version = 0;
  size_t logs = 0;
};
struct Events {
  nlohmann::json job;                // the job now
  std::vector<nlohmann::json> logs;  // log messages since the cursor
  bool changed = false;              // progress or state since the cursor
  bool ended = false;                // done, failed or cancelled
  bool stopped = false;              // the server is stopping and the job has not ended
};

class JobQueue {
 public:
  // Reads <folder>/*/ (queued jobs are queued again in id order; running ones are marked failed).
  JobQueue(std::string folder, int max_queue, JobRunner runner);
  ~JobQueue();

  void start();  // the worker thread
  void stop();   // cancels the running job and joins the worker

  // Queues a job (503 when the queue is full); `command` makes its command line from its folder.
  // Returns the job's object.
  nlohmann::json submit(const nlohmann::json& request,
                        const std::function<std::string(const std::string&)>& command);
  nlohmann::json get(const std::string& id) const;
  // At most `limit` jobs, newest first, from the one after `after` (empty: from the newest; an id
  // that was removed meanwhile still marks the place). `next` becomes the last one's id when
  // older jobs remain, else empty.
  nlohmann::json list(size_t limit, const std::string& after, std::string* next) const;
  nlohmann::json cancel(const std::string& id);
  // Removes an ended job's folder and record (409 for a queued or running job). Returns the job's
  // object as it was.
  nlohmann::json remove(const std::string& id);
  // The ended jobs, oldest first, and the assets that the jobs (any state) name as inputs.
  std::vector<std::string> ended_oldest_first() const;
  std::set<std::string> referenced_assets() const;
  // Called on the worker thread, outside the queue's lock, each time a job has ended.
  void on_ended(std::function<void()> f) { on_ended_ = std::move(f); }
  // The path of file `name` of job `id` (validated: one of its files).
  std::string file(const std::string& id, const std::string& name) const;
  // Waits up to `timeout` for something new after `cursor`, and moves the cursor.
  Events wait(const std::string& id, EventCursor& cursor, std::chrono::milliseconds timeout);
  // A log message, attached to the running job when the worker thread wrote it (messages of the
  // HTTP threads, a render's for instance, are not the job's).
  void log(const std::string& level, const std::string& message);

  int queue_length() const;
  int capacity() const { return max_queue_; }
  std::string running() const;  // id or empty

  static bool valid_id(const std::string& id);
  static bool valid_file_name(const std::string& name);

 private:
  struct Job;
  Job& find(const std::string& id) const;  // kNotFound
  nlohmann::json to_json(const Job& job) const;
  void persist(const Job& job) const;
  // persist() for the worker and cancel: a write that fails (a full disk) becomes the returned
  // message instead of an exception.
  std::string try_persist(const Job& job) const;
  void worker();
  void run(Job& job);

  std::string folder_;
  int max_queue_;
  JobRunner runner_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  // Shared: an event stream and the worker keep a job alive while it is removed.
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  std::deque<std::string> queue_;
  std::string running_;
  uint64_t next_id_ = 1;
  bool stopping_ = false;
  std::thread worker_;
  std::atomic<std::thread::id> worker_id_{};
  std::function<void()> on_ended_;
};

}  // namespace vecset::serve
