// The bench runner's bookkeeping: method lists, resumable work folders and the summary (means per
// method, means on common cases, goal ratios) from result files with known figures.
#include "eval/bench_run.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <functional>

#include "cli_run.h"
#include "core/error.h"
#include "core/fs.h"
#include "eval/metrics.h"
#include "expect_error.h"
#include "io/mesh_io.h"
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

// --rescore: the geometry of a stored result is scored again from its .glb with this build's
// metrics; a result that is an error stays as it was.
TEST(UnitBenchRun, RescoreScoresTheStoredMeshAgain) {
  eval::BenchRunOptions o;
  o.cases_dir = cases_dir();
  o.model_dir = "/nonexistent/model";
  o.work_dir = tmp_dir("rescore");
  o.methods = {"roundtrip", "full"};
  const auto names = toy::list_toy_cases(o.cases_dir);
  const auto c = toy::read_toy_case(fs::join(o.cases_dir, names[0]));
  put(o, names[0], "roundtrip",
      {{"unedited_chamfer", 0.5}, {"edited_chamfer_to_target", 0.5}, {"seconds", 1.0}});
  io::write_glb(fs::join(fs::join(o.work_dir, names[0]), "roundtrip.glb"), c.source_mesh);
  put(o, names[0], "full", {{"error", "token seeding selected no token"}, {"seconds", 0.5}});
  put(o, names[1], "roundtrip", {{"unedited_chamfer", 0.03}, {"seconds", 1.0}});  // no .glb
  put(o, names[1], "full", {{"unedited_chamfer", 0.04}, {"seconds", 1.0}});
  EXPECT_EQ(eval::run_bench(o), 0);  // writes run.json

  EXPECT_EQ(eval::rescore_bench(o), 1);
  const auto j = fs::read_json(fs::join(fs::join(o.work_dir, names[0]), "roundtrip.json"), "r");
  // The result is the source itself: nothing outside the region differs.
  EXPECT_NEAR(j["unedited_chamfer"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(j["unedited_surface_chamfer"].get<double>(), 0.0, 1e-6);  // float closest points
  EXPECT_NEAR(j["edited_chamfer_to_target"].get<double>(),
              eval::score_toy_case(c, c.source_mesh).edited.chamfer, 1e-12);
  EXPECT_EQ(j["seconds"].get<double>(), 1.0);  // the rest of the record is kept
  const auto e = fs::read_json(fs::join(fs::join(o.work_dir, names[0]), "full.json"), "r");
  EXPECT_FALSE(e.contains("unedited_chamfer"));
  const auto k = fs::read_json(fs::join(fs::join(o.work_dir, names[1]), "full.json"), "r");
  EXPECT_EQ(k["unedited_chamfer"].get<double>(), 0.04);
}

// A work folder's run.json as a run writes it, then edited in hostile ways: read_run_folder
// (bench merge, report) and the check before a run or rescore (run_bench, rescore_bench) refuse
// each with vecset::Error naming the field; before, a missing "options" let nlohmann's type_error
// escape from the check (found by the bench fuzz target), and a seed of 1e30 was cast.
TEST(UnitBenchRun, HostileRunFilesAreRefusedNamingTheField) {
  eval::BenchRunOptions o;
  o.cases_dir = cases_dir();
  o.model_dir = "/nonexistent/model";
  o.work_dir = tmp_dir("hostile_run");
  o.methods = {"full"};
  o.edit_params = {{"steps", 4}};
  const std::string path = fs::join(o.work_dir, "run.json");
  EXPECT_EQ(eval::rescore_bench(o), 0);  // writes run.json
  const nlohmann::json good = fs::read_json(path, "run.json");
  EXPECT_EQ(eval::read_run_folder(o.work_dir).to_json(), o.to_json());

  struct Case {
    std::string name;
    std::function<void(nlohmann::json&)> edit;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"not an object",
       [](nlohmann::json& j) {
         j = nlohmann::json::array({1, 2});
       },
       "not a bench work folder (format missing"},
      {"format a number", [](nlohmann::json& j) { j["format"] = 7; },
       "not a bench work folder (format 7"},
      {"no options", [](nlohmann::json& j) { j.erase("options"); },
       "field 'options' is missing or not an object"},
      {"options a list", [](nlohmann::json& j) { j["options"] = nlohmann::json::array(); },
       "field 'options' is missing or not an object"},
      {"seed 1e30", [](nlohmann::json& j) { j["options"]["seed"] = 1e30; },
       "field 'seed' is 1e+30; expected an integer from 0 to 18446744073709551615"},
      {"seed -1", [](nlohmann::json& j) { j["options"]["seed"] = -1; },
       "field 'seed' is -1; expected an integer"},
      {"resolution missing", [](nlohmann::json& j) { j["options"].erase("resolution"); },
       "field 'resolution' is missing"},
      {"texture a string", [](nlohmann::json& j) { j["options"]["texture"] = "yes"; },
       "field 'texture' has the wrong type"},
      {"edit_params a list",
       [](nlohmann::json& j) {
         j["options"]["edit_params"] = {1, 2};
       },
       "field 'edit_params' has the wrong type"},
      {"edit_params a string",
       [](nlohmann::json& j) { j["options"]["edit_params"]["steps"] = "4"; },
       "field 'edit_params.steps' has the wrong type"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    nlohmann::json j = good;
    c.edit(j);
    fs::write_json_atomic(path, j);
    vecset::testing::expect_error([&] { eval::read_run_folder(o.work_dir); }, ErrorCode::kCorrupt,
                                  c.message);
    // The check before a run reads the same file: the folder's own problems are corrupt files,
    // options that differ from this run's a usage error.
    try {
      eval::rescore_bench(o);
      ADD_FAILURE() << "rescore_bench accepted it";
    } catch (const Error& e) {
      EXPECT_TRUE(e.code() == ErrorCode::kCorrupt || e.code() == ErrorCode::kUsage) << e.what();
    }
  }
}

// bench merge reads the options back from the work folder's run.json and gives the summary a run
// with them gives; bench slurm (without --submit) writes the array and merge scripts.
TEST(E2EBenchRunCli, MergeSummarisesAWorkFolderAndSlurmWritesItsScripts) {
  eval::BenchRunOptions o;
  o.cases_dir = cases_dir();
  o.model_dir = "/nonexistent/model";
  o.work_dir = tmp_dir("merge_work");
  o.methods = {"roundtrip", "full"};
  o.seed = 5;
  o.edit_params = {{"steps", 12}};
  const auto names = toy::list_toy_cases(o.cases_dir);
  for (const auto& n : names) {
    put(o, n, "roundtrip", {{"unedited_chamfer", 0.01}, {"seconds", 1.0}});
    put(o, n, "full", {{"unedited_chamfer", 0.02}, {"selection_precision", 0.5}});
  }
  EXPECT_EQ(eval::run_bench(o), 0);  // writes run.json; nothing left to run
  const auto back = eval::read_run_folder(o.work_dir);
  EXPECT_EQ(back.to_json(), o.to_json());
  EXPECT_EQ(eval::methods_with_results(back), o.methods);

  const std::string json = tmp_dir("merge_out") + "/summary.json";
  auto r =
      vecset::testing::run_vecset("--quiet bench merge --work " + o.work_dir + " --json " + json);
  ASSERT_EQ(r.code, 0) << r.out;
  auto merged = fs::read_json(json, "merged");
  auto direct = eval::collect_bench(o);
  EXPECT_EQ(merged["methods"], direct["methods"]);
  EXPECT_EQ(merged["options"], direct["options"]);
  // A missing pair: the summary is written, the pair is named, and the exit code says so.
  stdfs::remove(fs::join(fs::join(o.work_dir, names[0]), "full.json"));
  r = vecset::testing::run_vecset("--quiet bench merge --work " + o.work_dir + " --json " + json);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("1 (case, method) pairs have no result"), std::string::npos) << r.out;
  EXPECT_EQ(fs::read_json(json, "merged")["missing"][0], names[0] + "/full");
  EXPECT_EQ(
      vecset::testing::run_vecset("bench merge --work " + tmp_dir("empty") + " --json " + json)
          .code,
      3);

  const std::string work = tmp_dir("slurm_work");
  r = vecset::testing::run_vecset("--quiet bench slurm --cases " + cases_dir() +
                                  " --methods roundtrip --work " + work +
                                  " --array 3 --cpus-per-task 4 --partition gpu --steps 12");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto array = fs::read_text(fs::join(work, "slurm/array.sbatch"), "array script");
  for (const char* want :
       {"#SBATCH --array=0-2", "#SBATCH --cpus-per-task=4", "#SBATCH --partition=gpu",
        "#SBATCH --requeue", "--threads \"$SLURM_CPUS_PER_TASK\"",
        "--shard \"$SLURM_ARRAY_TASK_ID/3\"", "--steps 12", " bench run "})
    EXPECT_NE(array.find(want), std::string::npos) << want << " not in\n" << array;
  const auto merge = fs::read_text(fs::join(work, "slurm/merge.sbatch"), "merge script");
  EXPECT_NE(merge.find(" bench merge --work " + work), std::string::npos) << merge;
  EXPECT_NE(r.out.find("--dependency=afterany"), std::string::npos) << r.out;

  // Edit3D-Bench: the tasks run bench edit3d on their shard, the merge job summarises.
  const std::string out = tmp_dir("slurm_edit3d");
  r = vecset::testing::run_vecset("--quiet bench slurm --data " + cases_dir() + " --out " + out +
                                  " --array 2 -- --method mine --resolution 64");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto task = fs::read_text(fs::join(out, "slurm/array.sbatch"), "array script");
  for (const char* want : {" bench edit3d --data ", "--method mine --resolution 64",
                           "--shard \"$SLURM_ARRAY_TASK_ID/2\""})
    EXPECT_NE(task.find(want), std::string::npos) << want << " not in\n" << task;
  EXPECT_NE(fs::read_text(fs::join(out, "slurm/merge.sbatch"), "merge").find("--summary-only"),
            std::string::npos);
  // Toy cases and Edit3D-Bench at once is a usage error.
  EXPECT_EQ(vecset::testing::run_vecset("bench slurm --cases " + cases_dir() + " --data " +
                                        cases_dir() + " --out " + out + " --work " + out)
                .code,
            2);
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
