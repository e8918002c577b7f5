// The benchmark files that vecset reads back (research/eval): the first byte picks the file, the
// rest is its text:
//   0: a work folder's run.json through read_run_folder (`vecset bench merge` and `report`);
//   1: the same file through rescore_bench, whose check of the folder compares it with the
//      options of a new run before anything is scored (`vecset bench run` and `rescore`);
//   2: a (case, method) result, <work>/<case>/<method>.json, through collect_bench and the
//      summary's JSON text (`vecset bench report` writes it);
//   3: an Edit3D-Bench metadata.json through list_edit3d_samples (`vecset edit3d`).
// The toy case index beside them is fixed (one case, "c"). vecset::Error is a clean refusal.
// Built by fuzz/build_over_library.sh over a normal build (research/eval links LibTorch).
#include <vecset/error.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "eval/bench_run.h"
#include "eval/edit3d.h"
#include "fuzz_common.h"

namespace {

struct Folders {
  std::string cases, work, edit3d;
};

const Folders& folders() {
  static const Folders f = [] {
    const std::string root = vecset::fuzz::scratch_dir();
    Folders out{root + "/cases", root + "/work", root + "/edit3d"};
    for (const auto& d : {out.cases, out.work + "/c", out.edit3d})
      std::filesystem::create_directories(d);
    const std::string index = R"({"format": "vecset-toy-cases/1", "cases": ["c"]})";
    vecset::fuzz::write_input("cases/cases.json", reinterpret_cast<const uint8_t*>(index.data()),
                              index.size());
    return out;
  }();
  return f;
}

vecset::eval::BenchRunOptions options() {
  vecset::eval::BenchRunOptions o;
  o.cases_dir = folders().cases;
  o.work_dir = folders().work;
  o.model_dir = "model";
  o.methods = {"full", "roundtrip"};
  return o;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const Folders& f = folders();
  const int kind = data[0] % 4;
  ++data;
  --size;
  std::filesystem::remove(f.work + "/run.json");
  std::filesystem::remove(f.work + "/c/full.json");
  try {
    switch (kind) {
      case 0:
        vecset::fuzz::write_input("work/run.json", data, size);
        vecset::eval::read_run_folder(f.work);
        break;
      case 1:
        vecset::fuzz::write_input("work/run.json", data, size);
        vecset::eval::rescore_bench(options());
        break;
      case 2:
        vecset::fuzz::write_input("work/c/full.json", data, size);
        (void)vecset::eval::collect_bench(options()).dump(2);
        break;
      default:
        vecset::fuzz::write_input("edit3d/metadata.json", data, size);
        vecset::eval::list_edit3d_samples(f.edit3d);
        break;
    }
  } catch (const vecset::Error&) {
  }
  return 0;
}
