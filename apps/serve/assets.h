// Uploaded files under <data>/assets, named by the SHA-256 of their bytes: <id>.<ext> and
// <id>.json (kind, format, size, and the mesh's or image's summary). A file is stored only after
// it was read back as what it claims to be.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <vecset/vecset.h>
#include <nlohmann/json.hpp>

namespace vecset::serve {

// A counting semaphore (C++17 has none): at most `n` holders at once.
class Slots {
 public:
  explicit Slots(int n) : free_(n) {}
  // Takes a slot, waiting up to `timeout` for one; false when none came free.
  bool acquire(std::chrono::milliseconds timeout);
  void release();
  int available() const;

 private:
  mutable std::mutex mutex_;
  std::condition_variable freed_;
  int free_;
};

class AssetStore {
 public:
  // `mesh_slots`: how many meshes requests may load or hold at once (0: max(2, the cores));
  // a request waits up to `slot_wait` for one.
  explicit AssetStore(std::string folder, int mesh_slots = 0,
                      std::chrono::milliseconds slot_wait = std::chrono::seconds(30));

  // Checks and stores `bytes` (from the upload `filename`, which only helps name errors). Returns
  // the asset's info and whether it was new. Throws HttpError 415 for a kind we do not read and
  // 422 for a file its reader refuses.
  std::pair<nlohmann::json, bool> add(const std::string& bytes, const std::string& filename);

  // The info of asset `id` (kNotFound / kUsage for a malformed id, naming `field`).
  nlohmann::json info(const std::string& id, const std::string& field = "id") const;
  // Its info, checking that it is a `kind` ("mesh" | "image").
  nlohmann::json require(const std::string& id, const std::string& kind,
                         const std::string& field) const;
  std::string path(const std::string& id, const std::string& field = "id") const;

  // A file a job reads, for as long as the job holds it (see job_input).
  struct JobInput {
    std::string path;
    std::string folder;  // the folder made for it, removed with it ("" when none)
    JobInput() = default;
    JobInput(JobInput&& o) noexcept;
    JobInput(const JobInput&) = delete;
    JobInput& operator=(const JobInput&) = delete;
    JobInput& operator=(JobInput&&) = delete;
    ~JobInput();
  };
  // Where a job reads asset `id` from. The library's file jobs read the files a mesh names from
  // the mesh's own folder, and the store's folder holds every other asset: so a mesh that names
  // files (its info lists them) is handed over alone, linked (or copied) into a folder of its own
  // under .job-inputs/, where nothing it names is found. A job reads it as its upload was read,
  // without them. Images and meshes that name nothing: the stored file.
  JobInput job_input(const std::string& id, const std::string& field) const;
  // The mesh of asset `id`, read once and kept (a few recent ones). The pointer holds one of
  // the mesh slots until it is released; 503 (with Retry-After) when none comes free in time.
  std::shared_ptr<const MeshBuffer> mesh(const std::string& id, const std::string& field);

  // The stored assets, oldest first (by when they were stored).
  std::vector<std::string> oldest_first() const;
  // Removes asset `id` (its file and record); returns the bytes freed.
  int64_t remove(const std::string& id);

  static bool valid_id(const std::string& id);

 private:
  std::string folder_;
  Slots mesh_slots_;
  std::chrono::milliseconds slot_wait_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<const MeshBuffer>> cache_;
  std::vector<std::string> cache_order_;
};

}  // namespace vecset::serve
