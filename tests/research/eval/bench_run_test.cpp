// The bench runner's bookkeeping: method lists, resumable work folders and the summary (means per
// method, means on common cases, goal ratios) from result files with known figures.
#include "eval/bench_run.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "cli_run.h"
#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "toy/cases.h"
#include "toy/world.h"

namespace {
namespace stdfs = std::filesystem;
using namespace vecset;

std::string tmp_dir(const std::string& name) {
  auto dir = stdfs::temp_directory_path() / "vecset_bench_test" / name;
  stdfs::remove_all(dir);
  stdfs::create_directories(dir);
  return dir.string();
}

// Two small cases on disk (once per test binary).
const std::string& cases_dir() {
  static const std::string dir = [] {
    const std::string d = tmp_dir("cases");
    toy::CaseOptions co;
    co.mesh_resolution = 40;
    co.image_size = 32;
    toy::make_toy_cases(toy::kEvalSeedBase + 100, 2, d, co);
    return d;
  }();
  return dir;
}

void put(const eval::BenchRunOptions& o, const std::string& c, const std::string& m,
         const nlohmann::json& j) {
  fs::make_dirs(fs::join(o.work_dir, c));
  fs::write_json_atomic(fs::join(fs::join(o.work_dir, c), m + ".json"), j);
}

TEST(UnitBenchRun, ParsesMethodLists) {
  EXPECT_EQ(eval::parse_bench_methods("all"), eval::bench_method_names());
  EXPECT_EQ(eval::parse_bench_methods("full,roundtrip,full"),
            (std::vector<std::string>{"full", "roundtrip"}));
  vecset::testing::expect_error([] { eval::parse_bench_methods("full,magic"); }, ErrorCode::kUsage,
                                "magic");
  EXPECT_THROW(eval::parse_bench_methods(","), Error);
}

// Work folders of runs without parameter overrides keep matching; runs with them record them, so
// a resumed run with other overrides is refused.
TEST(UnitBenchRun, EditParamsAreCheckedFirstAndRecordedOnlyWhenGiven) {
  eval::BenchRunOptions o;
  EXPECT_FALSE(o.to_json().contains("edit_params"));
  o.edit_params = {{"duplicate", 1}, {"no-gating", 1}};
  const auto j = o.to_json();
  ASSERT_TRUE(j.contains("edit_params"));
  EXPECT_EQ(j["edit_params"]["duplicate"], 1);
  EXPECT_EQ(j["edit_params"].size(), 2u);
  // A bad value stops the run before anything is written.
  o.cases_dir = cases_dir();
  o.model_dir = "/nonexistent/model";
  o.work_dir = tmp_dir("work_bad_params");
  stdfs::remove_all(o.work_dir);
  o.methods = {"full-official"};
  o.edit_params = {{"duplicate", 0}};
  vecset::testing::expect_error([&] { eval::run_bench(o); }, ErrorCode::kUsage, "duplicate");
  EXPECT_FALSE(fs::exists(o.work_dir));
}

TEST(UnitBenchRun, SummaryMeansCommonCasesAndGoals) {
  eval::BenchRunOptions o;
  o.cases_dir = cases_dir();
  o.model_dir = "/nonexistent/model";  // nothing is run: every result is present
  o.work_dir = tmp_dir("work");
  o.methods = {"roundtrip", "repaint", "full"};
  const auto names = toy::list_toy_cases(o.cases_dir);
  ASSERT_EQ(names.size(), 2u);
  // Case 0: all figures. Case 1: full has no unedited figure (an error).
  put(o, names[0], "roundtrip", {{"unedited_chamfer", 0.01}, {"seconds", 1.0}});
  put(o, names[0], "repaint",
      {{"unedited_chamfer", 0.10}, {"selection_precision", 0.2}, {"seconds", 3.0}});
  put(o, names[0], "full",
      {{"unedited_chamfer", 0.012}, {"selection_precision", 0.8}, {"seconds", 2.0}});
  put(o, names[1], "roundtrip", {{"unedited_chamfer", 0.03}, {"seconds", 1.0}});
  put(o, names[1], "repaint", {{"unedited_chamfer", 0.20}, {"seconds", 3.0}});
  put(o, names[1], "full", {{"error", "token seeding selected no token"}, {"seconds", 0.5}});
  // run.json as a run with these options writes it; the run then has nothing left to do.
  EXPECT_EQ(eval::run_bench(o), 0);

  const auto s = eval::collect_bench(o);
  const auto& m = s["methods"];
  EXPECT_NEAR(m["roundtrip"]["unedited_chamfer"].get<double>(), 0.02, 1e-12);
  EXPECT_EQ(m["roundtrip"]["unedited_chamfer_cases"].get<int>(), 2);
  EXPECT_NEAR(m["full"]["unedited_chamfer"].get<double>(), 0.012, 1e-12);
  EXPECT_EQ(m["full"]["unedited_chamfer_cases"].get<int>(), 1);
  // On the common case (case 0 only): 0.01, 0.10, 0.012.
  EXPECT_NEAR(m["roundtrip"]["unedited_chamfer_common"].get<double>(), 0.01, 1e-12);
  EXPECT_NEAR(s["goals"]["full_unedited_over_roundtrip"].get<double>(), 1.2, 1e-9);
  EXPECT_NEAR(s["goals"]["full_unedited_over_repaint"].get<double>(), 0.12, 1e-9);
  // Selection figures exist for the selecting methods only.
  EXPECT_FALSE(m["roundtrip"].contains("selection_precision"));
  EXPECT_NEAR(m["full"]["selection_precision"].get<double>(), 0.8, 1e-12);
  EXPECT_NEAR(m["full"]["seconds"].get<double>(), 1.25, 1e-12);
  ASSERT_EQ(s["errors"].size(), 1u);
  EXPECT_EQ(s["errors"][0]["method"], "full");
  EXPECT_TRUE(s["missing"].empty());

  const std::string report = tmp_dir("report");
  eval::write_bench_report(s, o, report);
  for (const char* f : {"report.md", "sheet.png", "unedited_chamfer.png", "seconds.png"})
    EXPECT_TRUE(fs::exists(fs::join(report, f))) << f;
  EXPECT_NE(fs::read_text(fs::join(report, "report.md"), "report").find("| full |"),
            std::string::npos);

  // Another seed against the same work folder is refused (its results would mix).
  auto other = o;
  other.seed = 7;
  vecset::testing::expect_error([&] { eval::run_bench(other); }, ErrorCode::kUsage, "seed");
  // A missing pair is listed.
  stdfs::remove(fs::join(fs::join(o.work_dir, names[1]), "repaint.json"));
  EXPECT_EQ(eval::collect_bench(o)["missing"].size(), 1u);
}

// The same check at the command line, before any shard process starts: exit 2, nothing written.
TEST(E2EBenchRunCli, BadEditParameterIsAUsageErrorBeforeAnyShardStarts) {
  const std::string json = tmp_dir("cli_bad_params") + "/bench.json";
  const auto r = vecset::testing::run_vecset("bench run --cases " + cases_dir() +
                                             " --methods full-official --jobs 2 --json " + json +
                                             " --duplicate 0");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("edit parameter duplicate: 0 is out of range"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(json + ".work"));
  EXPECT_FALSE(fs::exists(json));
}

}  // namespace
