// Uploaded files under <data>/assets, named by the SHA-256 of their bytes: <id>.<ext> and
// <id>.json (kind, format, size, and the mesh's or image's summary). A file is stored only after
// it was read back as what it claims to be.
#pragma once

#include <map>
#include <mutex>
#include <string>

#include <vecset/vecset.h>
#include <nlohmann/json.hpp>

namespace vecset::serve {

class AssetStore {
 public:
  explicit AssetStore(std::string folder);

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
  // The mesh of asset `id`, read once and kept (a few recent ones).
  std::shared_ptr<const MeshBuffer> mesh(const std::string& id, const std::string& field);

  static bool valid_id(const std::string& id);

 private:
  std::string folder_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<const MeshBuffer>> cache_;
  std::vector<std::string> cache_order_;
};

}  // namespace vecset::serve
