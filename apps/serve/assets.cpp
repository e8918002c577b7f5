#include "assets.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "http_error.h"
#include "sha256.h"

namespace vecset::serve {
namespace sfs = std::filesystem;

namespace {

constexpr size_t kMaxIgnoredListed = 64;           // names of ignored references in an asset's info
constexpr const char* kJobInputs = ".job-inputs";  // meshes handed to jobs alone (job_input)

bool starts_with(const std::string& s, std::string_view prefix) {
  return s.size() >= prefix.size() && std::equal(prefix.begin(), prefix.end(), s.begin());
}

// The format of an upload from its first bytes; OBJ (text) from a vertex or face line in its
// first 64 KiB. Empty when we do not read it.
std::string sniff_format(const std::string& b) {
  if (starts_with(b, "glTF")) return "glb";
  if (starts_with(b, "ply\n") || starts_with(b, "ply\r\n")) return "ply";
  if (starts_with(b, "\x89PNG\r\n\x1a\n")) return "png";
  if (starts_with(b, "\xff\xd8\xff")) return "jpg";
  const std::string head = b.substr(0, 65536);
  if (head.find('\0') != std::string::npos) return "";
  std::istringstream in(head);
  std::string line;
  while (std::getline(in, line)) {
    if (starts_with(line, "v ") || starts_with(line, "f ") || starts_with(line, "vn ") ||
        starts_with(line, "vt ") || starts_with(line, "o ") || starts_with(line, "g ") ||
        starts_with(line, "mtllib "))
      return "obj";
  }
  return "";
}

}  // namespace

bool Slots::acquire(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (!freed_.wait_for(lock, timeout, [&] { return free_ > 0; })) return false;
  --free_;
  return true;
}

void Slots::release() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++free_;
  }
  freed_.notify_one();
}

int Slots::available() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return free_;
}

AssetStore::AssetStore(std::string folder, int mesh_slots, std::chrono::milliseconds slot_wait)
    : folder_(std::move(folder)),
      mesh_slots_(mesh_slots > 0
                      ? mesh_slots
                      : std::max(2, static_cast<int>(std::thread::hardware_concurrency()))),
      slot_wait_(slot_wait) {
  sfs::create_directories(folder_);
  std::error_code ec;  // what the jobs of a server that was stopped held
  sfs::remove_all(folder_ + "/" + kJobInputs, ec);
}

bool AssetStore::valid_id(const std::string& id) {
  return id.size() == 64 && std::all_of(id.begin(), id.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

std::pair<nlohmann::json, bool> AssetStore::add(const std::string& bytes,
                                                const std::string& filename) {
  const std::string what = filename.empty() ? std::string("file") : "file '" + filename + "'";
  if (bytes.empty()) throw HttpError(400, ErrorCode::kUsage, "the " + what + " is empty");
  const std::string format = sniff_format(bytes);
  if (format.empty())
    throw HttpError(415, ErrorCode::kUsage,
                    "the " + what +
                        " is not a mesh or image vecset reads: expected GLB, OBJ or PLY, PNG or "
                        "JPEG");
  const std::string id = sha256_hex(bytes);
  const std::string info_path = folder_ + "/" + id + ".json";
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (sfs::exists(info_path)) return {nlohmann::json::parse(read_file(info_path)), false};
  }
  // Written under a name of its own first (one per upload: two uploads of the same bytes may run
  // at once), so that a refused file never becomes an asset; removed on every way out but the
  // rename.
  static std::atomic<uint64_t> uploads{0};
  const std::string staged =
      folder_ + "/incoming-" + id + "-" + std::to_string(uploads++) + "." + format;
  struct Staged {
    const std::string& path;
    bool kept = false;
    ~Staged() {
      std::error_code ec;
      if (!kept) sfs::remove(path, ec);
    }
  } guard{staged};
  // What a client reads of a refusal names its own file, never where the server keeps it.
  const std::string shown = "'" + filename.substr(0, 200) + "'";
  auto client_text = [&](std::string m) {
    for (const std::string& inner : {staged, folder_ + "/"}) {
      const std::string by = inner == staged ? shown : std::string();
      for (size_t at = m.find(inner); at != std::string::npos; at = m.find(inner, at + by.size()))
        m.replace(at, inner.size(), by);
    }
    return m;
  };
  // Bytes, not only text: written whole or not at all. A full disk is the server's state, not
  // the file's: 507, and nothing is left of it.
  try {
    save_text(staged, bytes);
  } catch (const Error& e) {
    throw HttpError(507, ErrorCode::kRuntime,
                    client_text("cannot store the " + what + ": " + e.what()));
  }
  nlohmann::json info = {{"id", id},
                         {"format", format},
                         {"bytes", bytes.size()},
                         {"filename", filename.substr(0, 200)}};
  try {
    if (format == "png" || format == "jpg") {
      const ImageBuffer img = load_image(staged, what);
      info["kind"] = "image";
      info["width"] = img.width;
      info["height"] = img.height;
      info["channels"] = img.channels;
    } else {
      // Read alone: the files an upload names (an OBJ's mtllib, a GLB's external buffers and
      // images) are never read; the info lists them.
      std::vector<std::string> ignored;
      MeshReadOptions read;
      read.external_references = false;
      read.ignored_references = &ignored;
      const MeshBuffer m = load_mesh(staged, what, read);
      if (m.empty()) throw Error(ErrorCode::kInvalidInput, "the " + what + " has no triangles");
      info["kind"] = "mesh";
      info["vertices"] = m.vertex_count();
      info["triangles"] = m.triangle_count();
      info["colors"] = !m.colors.empty();
      info["textured"] = !m.texture.empty();
      // A toy model's notice is for meshes that are not toy-world objects (the editor shows it).
      info["toy_world"] = is_toy_world_mesh(staged);
      nlohmann::json names = nlohmann::json::array();
      for (size_t i = 0; i < ignored.size() && i < kMaxIgnoredListed; ++i)
        names.push_back(ignored[i].substr(0, 200));
      info["external_references_ignored"] = names;
    }
  } catch (const HttpError&) {
    throw;
  } catch (const Error& e) {
    throw HttpError(422, e.code() == ErrorCode::kRuntime ? ErrorCode::kCorrupt : e.code(),
                    client_text(e.what()));
  }
  std::lock_guard<std::mutex> lock(mutex_);
  // The same bytes, stored by another upload meanwhile: that one is the asset.
  if (sfs::exists(info_path)) return {nlohmann::json::parse(read_file(info_path)), false};
  const std::string stored = folder_ + "/" + id + "." + format;
  std::error_code ec;
  sfs::rename(staged, stored, ec);
  if (ec)
    throw HttpError(507, ErrorCode::kRuntime, "cannot store the " + what + ": " + ec.message());
  guard.kept = true;
  try {
    save_text(info_path, info.dump(2) + "\n");
  } catch (const Error& e) {
    // Without its record the file would be no asset, and no quota would ever remove it.
    sfs::remove(stored, ec);
    throw HttpError(507, ErrorCode::kRuntime,
                    client_text("cannot store the " + what + ": " + e.what()));
  }
  return {info, true};
}

nlohmann::json AssetStore::info(const std::string& id, const std::string& field) const {
  if (!valid_id(id))
    throw Error(ErrorCode::kUsage, field + ": '" + id.substr(0, 80) +
                                       "' is not an asset id (64 lower-case hex digits)");
  const std::string p = folder_ + "/" + id + ".json";
  std::lock_guard<std::mutex> lock(mutex_);
  if (!sfs::exists(p)) throw Error(ErrorCode::kNotFound, field + ": no asset " + id);
  try {
    return nlohmann::json::parse(read_file(p));
  } catch (const nlohmann::json::exception&) {
    throw Error(ErrorCode::kCorrupt, field + ": the record of asset " + id + " is unreadable");
  }
}

nlohmann::json AssetStore::require(const std::string& id, const std::string& kind,
                                   const std::string& field) const {
  auto i = info(id, field);
  if (i.value("kind", "") != kind)
    throw Error(ErrorCode::kUsage,
                field + ": asset " + id + " is a " + i.value("kind", "?") + ", expected a " + kind);
  return i;
}

std::string AssetStore::path(const std::string& id, const std::string& field) const {
  const auto i = info(id, field);
  return folder_ + "/" + id + "." + i.value("format", "bin");
}

AssetStore::JobInput::JobInput(JobInput&& o) noexcept
    : path(std::move(o.path)), folder(std::move(o.folder)) {
  o.folder.clear();
}

AssetStore::JobInput::~JobInput() {
  std::error_code ec;
  if (!folder.empty()) sfs::remove_all(folder, ec);
}

AssetStore::JobInput AssetStore::job_input(const std::string& id, const std::string& field) const {
  const auto i = info(id, field);
  JobInput in;
  in.path = folder_ + "/" + id + "." + i.value("format", "bin");
  if (i.value("kind", "") != "mesh") return in;
  // A record of a mesh that names no file; an older record without the list counts as naming
  // some.
  const auto names = i.find("external_references_ignored");
  if (names != i.end() && names->is_array() && names->empty()) return in;
  static std::atomic<uint64_t> handed{0};
  in.folder = folder_ + "/" + kJobInputs + "/" + std::to_string(handed++);
  const std::string alone = in.folder + "/" + sfs::path(in.path).filename().string();
  std::error_code ec;
  sfs::remove_all(in.folder, ec);
  sfs::create_directories(in.folder, ec);
  if (!ec) {
    sfs::create_hard_link(in.path, alone, ec);  // the same bytes, no second copy on disk
    if (ec) sfs::copy_file(in.path, alone, ec);
  }
  if (ec)
    throw Error(ErrorCode::kRuntime, field + ": cannot hand asset " + id + " to the job (" +
                                         in.folder + "): " + ec.message());
  in.path = alone;
  return in;
}

std::shared_ptr<const MeshBuffer> AssetStore::mesh(const std::string& id,
                                                   const std::string& field) {
  require(id, "mesh", field);
  // Loaded outside the lock, so every HTTP thread could hold a large mesh at once: a slot is
  // taken first and given back when the request lets go of the mesh.
  if (!mesh_slots_.acquire(slot_wait_))
    throw HttpError(
        503, ErrorCode::kRuntime,
        field + ": the server is busy reading other meshes; try again in a few seconds");
  struct Lease {
    explicit Lease(Slots* s) : slots(s) {}
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ~Lease() { slots->release(); }
    Slots* slots;
    std::shared_ptr<const MeshBuffer> mesh;
  };
  auto lease = std::make_shared<Lease>(&mesh_slots_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = cache_.find(id);
    if (it != cache_.end()) lease->mesh = it->second;
  }
  if (!lease->mesh) {
    // As the upload was read: without the files it names.
    MeshReadOptions read;
    read.external_references = false;
    lease->mesh = std::make_shared<const MeshBuffer>(load_mesh(path(id, field), field, read));
    std::lock_guard<std::mutex> lock(mutex_);
    if (cache_.emplace(id, lease->mesh).second) cache_order_.push_back(id);
    if (cache_order_.size() > 4) {
      cache_.erase(cache_order_.front());
      cache_order_.erase(cache_order_.begin());
    }
  }
  return std::shared_ptr<const MeshBuffer>(lease, lease->mesh.get());
}

std::vector<std::string> AssetStore::oldest_first() const {
  std::vector<std::pair<sfs::file_time_type, std::string>> found;
  std::lock_guard<std::mutex> lock(mutex_);
  std::error_code ec;
  for (const auto& e : sfs::directory_iterator(folder_, ec)) {
    const std::string id = e.path().stem().string();
    if (e.path().extension() != ".json" || !valid_id(id)) continue;
    std::error_code tec;
    const auto t = sfs::last_write_time(e.path(), tec);
    if (!tec) found.emplace_back(t, id);
  }
  std::sort(found.begin(), found.end());
  std::vector<std::string> out;
  for (const auto& f : found) out.push_back(f.second);
  return out;
}

int64_t AssetStore::remove(const std::string& id) {
  if (!valid_id(id)) return 0;
  std::lock_guard<std::mutex> lock(mutex_);
  int64_t freed = 0;
  std::error_code ec;
  std::vector<sfs::path> files;  // <id>.<format>; the record <id>.json last
  for (const auto& e : sfs::directory_iterator(folder_, ec))
    if (e.path().stem() == id && e.path().extension() != ".json") files.push_back(e.path());
  for (const auto& f : files) {
    std::error_code fec;
    const auto bytes = sfs::file_size(f, fec);
    if (!fec && sfs::remove(f, fec)) freed += static_cast<int64_t>(bytes);
  }
  const std::string info_path = folder_ + "/" + id + ".json";
  const auto bytes = sfs::file_size(info_path, ec);
  if (!ec && sfs::remove(info_path, ec)) freed += static_cast<int64_t>(bytes);
  cache_.erase(id);
  cache_order_.erase(std::remove(cache_order_.begin(), cache_order_.end(), id), cache_order_.end());
  return freed;
}

}  // namespace vecset::serve
