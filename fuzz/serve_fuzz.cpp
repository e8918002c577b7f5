// The request checks of `vecset serve` (apps/serve), against an asset store that holds one mesh
// and three images. The first byte picks the request:
//   0: a POST /api/v1/jobs body: parsed as the server parses it (a body that is not JSON gets 400
//      before any check), then JobKinds::accept, and for an accepted request its command line;
//   1: ids in paths: the rest, split at '/', as asset ids (AssetStore::info and path) and as a
//      job's id and file names (JobQueue::valid_id, valid_file_name);
//   2: an upload (POST /api/v1/assets): AssetStore::add on the bytes, which sniffs the format and
//      reads the file back through the library before storing it; a new asset is removed again.
// vecset::Error (HttpError included) is a clean refusal, as the server answers it with a 4xx.
// Built by fuzz/build_over_library.sh over a normal build (the store reads uploads through the public
// library, which links LibTorch).
#include <vecset/error.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "fuzz_common.h"
#include "serve/assets.h"
#include "serve/jobs.h"
#include "serve/requests.h"

namespace {

// A 64 x 64 PNG of one level, rows alternating by one step (the library's own writer).
std::string flat_png(int channels, uint8_t level) {
  vecset::Image im(64, 64, channels);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      for (int c = 0; c < channels; ++c) im.at(x, y, c) = float(level + y % 2) / 255.f;
  const auto bytes = vecset::encode_png(im);
  return std::string(bytes.begin(), bytes.end());
}

struct World {
  std::string folder;
  std::unique_ptr<vecset::serve::AssetStore> assets;
  std::unique_ptr<vecset::serve::JobKinds> kinds;
};

World& world() {
  static World w = [] {
    World out;
    out.folder = vecset::fuzz::scratch_dir() + "/data";
    out.assets = std::make_unique<vecset::serve::AssetStore>(out.folder + "/assets");
    const std::string tetra =
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    const std::pair<std::string, std::string> files[] = {{tetra, "tetra.obj"},
                                                         {flat_png(3, 200), "edited.png"},
                                                         {flat_png(1, 255), "mask.png"},
                                                         {flat_png(3, 100), "source.png"}};
    for (const auto& [bytes, name] : files) {
      const auto info = out.assets->add(bytes, name).first;
      // fuzz/seeds/serve/ and fuzz/dict/serve.dict name these ids (VECSET_FUZZ_VERBOSE prints
      // them, and every refusal).
      if (std::getenv("VECSET_FUZZ_VERBOSE"))
        std::printf("%s %s\n", name.c_str(), info.at("id").get<std::string>().c_str());
    }
    out.kinds = std::make_unique<vecset::serve::JobKinds>(*out.assets, 4, "models/vecset-tiny");
    return out;
  }();
  return w;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  World& w = world();
  const std::string rest(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    switch (data[0] % 3) {
      case 0: {
        nlohmann::json body;
        try {
          body = nlohmann::json::parse(rest);
        } catch (const nlohmann::json::exception&) {
          return 0;  // 400 before any check
        }
        const auto accepted = w.kinds->accept(body);
        (void)w.kinds->command(accepted, w.folder + "/jobs/fuzz");
        break;
      }
      case 1: {
        std::stringstream parts(rest);
        std::string part;
        while (std::getline(parts, part, '/')) {
          (void)vecset::serve::JobQueue::valid_id(part);
          (void)vecset::serve::JobQueue::valid_file_name(part);
          try {
            (void)w.assets->info(part);
          } catch (const vecset::Error&) {
          }
          (void)w.assets->path(part);
        }
        break;
      }
      case 2: {
        const auto [info, added] = w.assets->add(rest, "upload");
        if (added) {
          const std::string id = info.at("id").get<std::string>();
          for (const auto& e : std::filesystem::directory_iterator(w.folder + "/assets"))
            if (e.path().filename().string().rfind(id, 0) == 0) std::filesystem::remove(e.path());
        }
        break;
      }
    }
  } catch (const vecset::Error& e) {
    if (std::getenv("VECSET_FUZZ_VERBOSE")) std::printf("refused: %s\n", e.what());
  }
  return 0;
}
