// The public library as a host program sees it: this file includes only <vecset/...> headers and
// links only libvecset.so (so every name it uses must be exported). An edit on the bundled
// vecset-tiny from buffers, with progress and cancel; the same edit from files; bad buffers named
// by their field.
#include <gtest/gtest.h>

#include <vecset/vecset.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace {
namespace stdfs = std::filesystem;
using namespace vecset;

// An axis-aligned box as a MeshBuffer (12 outward triangles).
void add_box(MeshBuffer& m, float x0, float y0, float z0, float x1, float y1, float z1) {
  const int32_t base = static_cast<int32_t>(m.vertex_count());
  for (int i = 0; i < 8; ++i)
    m.positions.insert(m.positions.end(), {i & 1 ? x1 : x0, i & 2 ? y1 : y0, i & 4 ? z1 : z0});
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (auto& t : f) m.triangles.insert(m.triangles.end(), {base + t[0], base + t[1], base + t[2]});
}

// A pedestal with a small block on top (source) and with a tall, wide block instead (target),
// inside Edit3D-Bench's [-0.5, 0.5]^3.
MeshBuffer pedestal(bool edited) {
  MeshBuffer m;
  add_box(m, -0.3f, -0.45f, -0.3f, 0.3f, 0.05f, 0.3f);
  if (edited)
    add_box(m, -0.22f, 0.05f, -0.22f, 0.22f, 0.42f, 0.22f);
  else
    add_box(m, -0.1f, 0.05f, -0.1f, 0.1f, 0.15f, 0.1f);
  return m;
}

std::string model_dir() {
  return std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
}

// The views an edit on vecset-tiny reads: its own camera (model_camera), as a host renders them.
RenderSettings front_view(RenderPass pass, float elevation = 15.f, int size = 128) {
  RenderSettings s;
  s.camera.azimuth_deg = 0.f;
  s.camera.elevation_deg = elevation;
  s.model = model_camera(model_dir());
  s.size = size;
  s.pass = pass;
  return s;
}

// Where two renders' masks differ, grown by `grow` pixels.
ImageBuffer difference_mask(const ImageBuffer& a, const ImageBuffer& b, int grow) {
  ImageBuffer mask{a.width, a.height, 1, std::vector<uint8_t>(a.pixels.size(), 0)};
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      bool on = false;
      for (int dy = -grow; dy <= grow && !on; ++dy)
        for (int dx = -grow; dx <= grow && !on; ++dx) {
          const int u = std::clamp(x + dx, 0, a.width - 1), v = std::clamp(y + dy, 0, a.height - 1);
          on = a.pixels[v * a.width + u] != b.pixels[v * a.width + u];
        }
      mask.pixels[y * a.width + x] = on ? 255 : 0;
    }
  return mask;
}

// Marks a .glb as a toy-world object the way the glTF format allows any writer to: an object in
// asset.extras (here vecset_toy_world), the JSON chunk rewritten and the lengths updated.
void mark_as_toy_world(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  auto u32 = [&](size_t at) {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(uint8_t(b[at + i])) << (8 * i);
    return v;
  };
  const uint32_t n = u32(12);
  auto doc = nlohmann::json::parse(b.substr(20, n));
  doc["asset"]["extras"] = {{"vecset_toy_world", {{"family", "pedestal"}, {"role", "source"}}}};
  std::string js = doc.dump();
  while (js.size() % 4) js += ' ';
  const std::string rest = b.substr(20 + n);
  std::string out = b.substr(0, 20) + js + rest;
  auto put = [&](size_t at, uint32_t v) {
    for (int i = 0; i < 4; ++i) out[at + i] = char((v >> (8 * i)) & 0xff);
  };
  put(8, static_cast<uint32_t>(out.size()));
  put(12, static_cast<uint32_t>(js.size()));
  std::ofstream(path, std::ios::binary) << out;
}

class E2EApi : public ::testing::Test {
 protected:
  void SetUp() override {
    source = pedestal(false);
    target = pedestal(true);
    req.mesh = source;
    req.source_view = render_view(source, front_view(RenderPass::kColor));
    req.edited_view = render_view(target, front_view(RenderPass::kColor));
    // The mask: where the two views' silhouettes differ, grown by 3 pixels.
    req.mask = difference_mask(render_view(source, front_view(RenderPass::kMask)),
                               render_view(target, front_view(RenderPass::kMask)), 3);
    req.camera = front_view(RenderPass::kColor).camera;
    req.settings.frame = Frame::kBench;
    req.settings.seed = 7;
    req.settings.encode.surface_points = 20480;
    req.settings.extract.resolution = 64;
    req.settings.mask_threshold = 0.25f;
    dir = stdfs::temp_directory_path() / "vecset_api_test";
    stdfs::remove_all(dir);
    stdfs::create_directories(dir);
  }
  std::string path(const std::string& name) const { return (dir / name).string(); }
  // The request's inputs as files, for the file job.
  EditFiles files() {
    save_mesh(path("source.glb"), req.mesh);
    save_png(path("source_view.png"), req.source_view);
    save_png(path("edited_view.png"), req.edited_view);
    save_png(path("mask.png"), req.mask);
    EditFiles f;
    f.mesh = path("source.glb");
    f.source_view = path("source_view.png");
    f.edited_view = path("edited_view.png");
    f.mask = path("mask.png");
    f.output = path("out/edited.glb");
    f.report = path("out/report.json");
    f.camera = req.camera;
    f.settings = req.settings;
    return f;
  }

  MeshBuffer source, target;
  EditRequest req;
  stdfs::path dir;
};

TEST_F(E2EApi, AnEditFromBuffersReportsProgressAndEqualsTheSameEditFromFiles) {
  Engine engine({model_dir()});
  engine.load();
  EXPECT_GT(engine.transformer_blocks(), 0);
  std::vector<Progress> seen;
  JobControl ctl;
  ctl.on_progress = [&](const Progress& p) { seen.push_back(p); };
  const EditResult r = engine.edit(req, ctl);

  ASSERT_FALSE(r.mesh.empty());
  EXPECT_GT(r.source_tokens, 0);
  EXPECT_GT(r.editable_tokens, 0);
  EXPECT_LT(r.editable_tokens, r.source_tokens);  // a local edit, not a regeneration
  EXPECT_FALSE(r.parts.empty());
  EXPECT_NE(r.report_json.find("\"tokens\""), std::string::npos);
  // The RePaint loop reports every step, in order, up to its last.
  std::vector<int> steps;
  for (const auto& p : seen)
    if (p.stage == "edit") steps.push_back(p.step);
  ASSERT_FALSE(steps.empty());
  for (size_t i = 1; i < steps.size(); ++i) EXPECT_EQ(steps[i], steps[i - 1] + 1);
  const auto last =
      std::find_if(seen.rbegin(), seen.rend(), [](const Progress& p) { return p.stage == "edit"; });
  EXPECT_EQ(last->step, last->steps);
  // Every stage is one that <vecset/vecset.h> lists for Progress.
  const std::vector<std::string> documented = {
      "load",    "encode_image", "sample_surface", "select_queries", "encode", "sample",
      "seeding", "gating",       "edit",           "decode",         "texture"};
  for (const auto& p : seen)
    EXPECT_NE(std::find(documented.begin(), documented.end(), p.stage), documented.end())
        << p.stage;

  // The same inputs through files: the same mesh, bit for bit (8-bit images convert exactly).
  const EditFiles f = files();
  const EditResult from_files = engine.edit(f);
  EXPECT_EQ(from_files.mesh.positions, r.mesh.positions);
  EXPECT_EQ(from_files.mesh.triangles, r.mesh.triangles);
  ASSERT_TRUE(stdfs::exists(f.output));
  ASSERT_TRUE(stdfs::exists(f.report));
  const MeshBuffer written = load_mesh(f.output);
  EXPECT_EQ(written.triangle_count(), r.mesh.triangle_count());
  // The toy model's notice: in the report of a mesh from elsewhere (this one), not in that of a
  // toy-world object; and the edit of one is one too.
  const ModelDomain domain = model_domain(model_dir());
  ASSERT_TRUE(domain.is_toy());
  auto warnings = [](const std::string& report) {
    return nlohmann::json::parse(report).at("warnings").get<std::vector<std::string>>();
  };
  auto has = [](const std::vector<std::string>& v, const std::string& s) {
    return std::find(v.begin(), v.end(), s) != v.end();
  };
  EXPECT_TRUE(has(warnings(from_files.report_json), domain.notice));
  EXPECT_TRUE(has(warnings(r.report_json), domain.notice));  // a mesh in memory: no mark to read
  EXPECT_FALSE(is_toy_world_mesh(f.mesh));
  EXPECT_FALSE(is_toy_world_mesh(f.output));
  EXPECT_EQ(domain.notice_for(f.mesh), domain.notice);
  mark_as_toy_world(f.mesh);
  ASSERT_TRUE(is_toy_world_mesh(f.mesh));
  EXPECT_EQ(load_mesh(f.mesh).positions, req.mesh.positions);  // the mark changes nothing else
  EXPECT_TRUE(domain.notice_for(f.mesh).empty());
  const EditResult marked = engine.edit(f);
  EXPECT_EQ(marked.mesh.positions, r.mesh.positions);
  EXPECT_FALSE(has(warnings(marked.report_json), domain.notice));
  EXPECT_TRUE(is_toy_world_mesh(f.output));
  // A general model gives no notice for any mesh.
  EXPECT_TRUE(ModelDomain{}.notice_for(path("nothing.glb")).empty());
}

TEST_F(E2EApi, AScheduleSetsTheStepsOfEveryPassAndAGivenStepCountWins) {
  Engine engine({model_dir()});
  req.settings.schedule = Schedule::kFaster;
  req.settings.params["steps"] = 12;  // wins over the schedule's 15
  int edit_steps = 0;
  JobControl ctl;
  ctl.on_progress = [&](const Progress& p) {
    if (p.stage == "edit") edit_steps = p.steps;
  };
  const EditResult r = engine.edit(req, ctl);
  const auto report = nlohmann::json::parse(r.report_json);
  const auto& params = report.at("params");
  EXPECT_EQ(params.at("num_steps").get<int>(), 12);
  EXPECT_EQ(params.at("seeding_pass").at("num_steps").get<int>(), 10);
  EXPECT_EQ(params.at("gating_pass").at("num_steps").get<int>(), 10);
  // The edit loop runs its share (strength 0.9) of the 12 steps, not of the preset's 50.
  EXPECT_GT(edit_steps, 0);
  EXPECT_LE(edit_steps, 12);
}

// A second view (level, 96 pixels where the first is 128) of the same edit.
EditView level_view(const MeshBuffer& source, const MeshBuffer& target) {
  EditView v;
  v.camera.elevation_deg = 0.f;
  v.edited_view = render_view(target, front_view(RenderPass::kColor, 0.f, 96));
  v.mask = difference_mask(render_view(source, front_view(RenderPass::kMask, 0.f, 96)),
                           render_view(target, front_view(RenderPass::kMask, 0.f, 96)), 2);
  return v;
}

TEST_F(E2EApi, TwoViewsAreTwoEditsOneAfterTheOtherEachInItsOwnFrameAndSize) {
  Engine engine({model_dir()});
  EditRequest two = req;
  two.more_views.push_back(level_view(source, target));
  const EditResult both = engine.edit(two);

  // The same by hand: the first view's edit, then the second view's on its result (its source
  // view rendered from that result, the next seed).
  const EditResult first = engine.edit(req);
  EditRequest second = req;
  second.mesh = first.mesh;
  second.camera = two.more_views[0].camera;
  second.source_view = {};
  second.edited_view = two.more_views[0].edited_view;
  second.mask = two.more_views[0].mask;
  second.settings.seed = req.settings.seed + 1;
  const EditResult by_hand = engine.edit(second);
  EXPECT_EQ(both.mesh.positions, by_hand.mesh.positions);
  EXPECT_EQ(both.mesh.triangles, by_hand.mesh.triangles);
  EXPECT_NE(both.mesh.positions, first.mesh.positions);  // the second view did something

  // The report: the last view's, and every view's own in order.
  const auto report = nlohmann::json::parse(both.report_json);
  ASSERT_TRUE(report.contains("views"));
  ASSERT_EQ(report["views"].size(), 2u);
  EXPECT_EQ(report["views"][0]["view"]["elevation_deg"].get<double>(), 15.0);
  EXPECT_EQ(report["views"][0]["view"]["width"].get<int>(), 128);
  EXPECT_EQ(report["views"][1]["view"]["elevation_deg"].get<double>(), 0.0);
  EXPECT_EQ(report["views"][1]["view"]["width"].get<int>(), 96);
  EXPECT_TRUE(report["views"][1]["view"]["source_rendered"].get<bool>());
  EXPECT_EQ(report["views"][1]["edit"]["tokens"],
            nlohmann::json::parse(by_hand.report_json)["edit"]["tokens"]);
  EXPECT_EQ(report["views"][0]["edit"]["tokens"],
            nlohmann::json::parse(first.report_json)["edit"]["tokens"]);
}

TEST_F(E2EApi, ALaterViewWhoseMaskCoversNothingIsRefusedByNameBeforeAnyEditRuns) {
  Engine engine({model_dir()});
  EditRequest two = req;
  two.more_views.push_back(level_view(source, target));
  std::fill(two.more_views[0].mask.pixels.begin(), two.more_views[0].mask.pixels.end(), 0);
  std::vector<std::string> stages;
  JobControl ctl;
  ctl.on_progress = [&](const Progress& p) { stages.push_back(p.stage); };
  try {
    engine.edit(two, ctl);
    FAIL() << "an empty mask of the second view was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
    const std::string m = e.what();
    EXPECT_NE(m.find("view 2 of 2"), std::string::npos) << m;
    EXPECT_NE(m.find("more_views[0]"), std::string::npos) << m;
    EXPECT_NE(m.find("mask is empty"), std::string::npos) << m;
  }
  EXPECT_TRUE(std::find(stages.begin(), stages.end(), "edit") == stages.end());
}

TEST_F(E2EApi, ACancelledEditThrowsTheCancelCodeAndWritesNothing) {
  Engine engine({model_dir()});
  const EditFiles f = files();
  std::atomic<bool> cancel{false};
  int after_cancel = 0;
  JobControl ctl;
  ctl.cancel = &cancel;
  ctl.on_progress = [&](const Progress& p) {
    if (cancel) ++after_cancel;
    if (p.stage == "edit" && p.step >= 2) cancel = true;
  };
  try {
    engine.edit(f, ctl);
    FAIL() << "the cancelled edit returned";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCancelled) << e.what();
    EXPECT_EQ(e.exit_code(), 8);
  }
  EXPECT_TRUE(cancel.load());
  EXPECT_EQ(after_cancel, 0);  // stopped at the step that saw the flag
  EXPECT_FALSE(stdfs::exists(f.output));
  EXPECT_FALSE(stdfs::exists(f.report));
  if (stdfs::exists(dir / "out")) {
    EXPECT_TRUE(stdfs::is_empty(dir / "out"));
  }
  // A flag set before the job starts stops it before any work.
  cancel = true;
  after_cancel = 0;
  int calls = 0;
  ctl.on_progress = [&](const Progress&) { ++calls; };
  try {
    engine.edit(req, ctl);
    FAIL() << "the cancelled edit returned";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCancelled);
  }
  EXPECT_EQ(calls, 0);
}

template <typename F>
std::string error_of(F&& f, ErrorCode code) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), code) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no error";
  return "";
}

TEST(UnitApi, BadBuffersAndSettingsAreNamedByTheirField) {
  MeshBuffer bad = pedestal(false);
  bad.triangles[4] = 999;
  EXPECT_NE(error_of([&] { save_mesh("unused.glb", bad); }, ErrorCode::kInvalidInput)
                .find("mesh.triangles[4] = 999"),
            std::string::npos);
  MeshBuffer odd = pedestal(false);
  odd.positions.pop_back();
  EXPECT_NE(
      error_of([&] { render_view(odd, front_view(RenderPass::kColor)); }, ErrorCode::kInvalidInput)
          .find("mesh.positions"),
      std::string::npos);
  ImageBuffer two{4, 4, 2, std::vector<uint8_t>(32, 0)};
  EXPECT_NE(error_of([&] { save_png("unused.png", two); }, ErrorCode::kInvalidInput)
                .find("channels must be 1, 3 or 4"),
            std::string::npos);
  ImageBuffer short_image{4, 4, 3, std::vector<uint8_t>(10, 0)};
  EXPECT_NE(error_of([&] { save_png("unused.png", short_image); }, ErrorCode::kShape)
                .find("needs 48 bytes"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse_render_pass("shiny", "--pass"); }, ErrorCode::kUsage)
                .find("--pass: 'shiny' is not one of color, normal, depth, mask, face or view"),
            std::string::npos);
  EXPECT_NE(error_of([&] { Engine({"/nonexistent/model"}).load(); }, ErrorCode::kNotFound)
                .find("/nonexistent/model"),
            std::string::npos);
  EXPECT_EQ(std::string(error_code_name(ErrorCode::kCancelled)), "cancelled");
}

// auto is bf16 exactly where the kernel reports native bf16 instructions (/proc/cpuinfo, read
// here independently of the CPUID check behind resolve_dtype), fp32 elsewhere and on CUDA.
TEST(UnitApi, AutoDtypeIsBf16OnlyOnACpuWithNativeBf16) {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  bool native = false, read = false;
  while (std::getline(in, line))
    if (line.rfind("flags", 0) == 0) {
      read = true;
      native = native || line.find(" avx512_bf16") != std::string::npos ||
               line.find(" amx_bf16") != std::string::npos;
    }
  if (!read) GTEST_SKIP() << "no /proc/cpuinfo flags to compare with";
  EXPECT_EQ(resolve_dtype(Dtype::kAuto, Device{}), native ? Dtype::kBf16 : Dtype::kFp32);
  EXPECT_EQ(resolve_dtype(Dtype::kAuto, parse_device("cuda")), Dtype::kFp32);
  for (Dtype v : {Dtype::kFp32, Dtype::kFp16, Dtype::kBf16})
    EXPECT_EQ(resolve_dtype(v, Device{}), v);
}

TEST(UnitApi, EveryClosedSetHasOneSpellingThatParsesBack) {
  for (Preset v : {Preset::kOfficial, Preset::kPaper}) EXPECT_EQ(parse_preset(to_string(v)), v);
  for (Frame v : {Frame::kAuto, Frame::kBench, Frame::kNormalize, Frame::kModel})
    EXPECT_EQ(parse_frame(to_string(v)), v);
  for (Dtype v : {Dtype::kFp32, Dtype::kFp16, Dtype::kBf16, Dtype::kAuto})
    EXPECT_EQ(parse_dtype(to_string(v)), v);
  for (RenderPass v : {RenderPass::kColor, RenderPass::kNormal, RenderPass::kDepth,
                       RenderPass::kMask, RenderPass::kFace, RenderPass::kView})
    EXPECT_EQ(parse_render_pass(to_string(v)), v);
  for (ChangeDetection v : {ChangeDetection::kDistance, ChangeDetection::kRender})
    EXPECT_EQ(parse_change_detection(to_string(v)), v);
  for (Projection v : {Projection::kModel, Projection::kPerspective, Projection::kOrthographic})
    EXPECT_EQ(parse_projection(to_string(v)), v);
  for (Schedule v : {Schedule::kPreset, Schedule::kFast, Schedule::kFaster})
    EXPECT_EQ(parse_schedule(to_string(v)), v);
  EXPECT_EQ(to_string(parse_device("cpu")), "cpu");
  EXPECT_EQ(to_string(parse_device("cuda")), "cuda:0");
  const Device d = parse_device("cuda:3");
  EXPECT_EQ(d.kind, Device::kCuda);
  EXPECT_EQ(d.index, 3);
  // The defaults are spelled as the parse functions take them (describe_model once took "f32").
  EXPECT_STREQ(to_string(EngineOptions{}.dtype), "auto");
  EXPECT_EQ(to_string(EngineOptions{}.device), "cpu");
  EXPECT_STREQ(to_string(EditSettings{}.preset), "official");
  // A wrong name is refused with the field's name and the choices.
  EXPECT_NE(error_of([] { parse_dtype("f32", "--dtype"); }, ErrorCode::kUsage)
                .find("--dtype: 'f32' is not one of fp32, fp16, bf16 or auto"),
            std::string::npos);
  EXPECT_NE(error_of([] { parse_frame("Bench", "params.frame"); }, ErrorCode::kUsage)
                .find("params.frame: 'Bench'"),
            std::string::npos);
  for (const char* bad : {"gpu", "cuda:", "cuda:x", "cuda:-1", "cuda:1a", "CPU"})
    EXPECT_NE(error_of([&] { parse_device(bad, "--device"); }, ErrorCode::kUsage).find("--device"),
              std::string::npos)
        << bad;
}

TEST(UnitApi, ASchedulesStepsAreTheBenchmarkTablesRowsAndPresetLeavesThePresets) {
  EXPECT_TRUE(schedule_params(Schedule::kPreset).empty());
  const std::map<std::string, double> fast = {
      {"seeding-steps", 20}, {"gating-steps", 20}, {"steps", 25}};
  EXPECT_EQ(schedule_params(Schedule::kFast), fast);
  const std::map<std::string, double> faster = {
      {"seeding-steps", 10}, {"gating-steps", 10}, {"steps", 15}};
  EXPECT_EQ(schedule_params(Schedule::kFaster), faster);
  // Every name a schedule sets is an edit parameter.
  const auto table = edit_parameters();
  for (const auto& [name, value] : faster)
    EXPECT_TRUE(std::any_of(table.begin(), table.end(), [&](const EditParameter& p) {
      return p.name == name;
    })) << name;
  EXPECT_NE(error_of([] { parse_schedule("quick", "--schedule"); }, ErrorCode::kUsage)
                .find("--schedule: 'quick' is not one of preset, fast or faster"),
            std::string::npos);
}

TEST(UnitApi, TheLibrarysVersionIsTheHeadersAndShellWordsAreQuoted) {
  EXPECT_EQ(version(), VECSET_VERSION_STRING);
  EXPECT_EQ(VECSET_VERSION,
            VECSET_VERSION_MAJOR * 10000 + VECSET_VERSION_MINOR * 100 + VECSET_VERSION_PATCH);
  EXPECT_NE(version_string().find(VECSET_VERSION_STRING), std::string::npos);
  EXPECT_EQ(shell_quote("models/vecset-tiny"), "models/vecset-tiny");
  EXPECT_EQ(shell_quote("a b"), "'a b'");
  EXPECT_EQ(shell_quote(""), "''");
  EXPECT_EQ(shell_quote("it's"), "'it'\\''s'");
  EXPECT_EQ(shell_quote("$(rm -rf x)"), "'$(rm -rf x)'");
}

// The questions about a model read its configs: a folder without any weights answers them, and
// only load() (or a job) finds the weights missing.
TEST(UnitApi, QuestionsAboutTheModelLoadNoWeights) {
  const stdfs::path dir = stdfs::temp_directory_path() / "vecset_api_configs_only";
  stdfs::remove_all(dir);
  for (const auto& e : stdfs::recursive_directory_iterator(model_dir())) {
    const auto rel = stdfs::relative(e.path(), model_dir());
    if (e.is_directory()) stdfs::create_directories(dir / rel);
    if (e.is_regular_file() && e.path().extension() == ".json")
      stdfs::copy_file(e.path(), dir / rel);
  }
  const Engine engine({dir.string()});
  EXPECT_GT(engine.transformer_blocks(), 0);
  const std::string j = engine.describe_json();
  EXPECT_NE(j.find("\"transformer_blocks\""), std::string::npos);
  // The dtype the default (auto) resolves to on this machine.
  EXPECT_NE(j.find(std::string("\"") + to_string(resolve_dtype(Dtype::kAuto, Device{})) + "\""),
            std::string::npos)
      << j;
  Engine loading({dir.string()});
  EXPECT_NE(error_of([&] { loading.load(); }, ErrorCode::kNotFound).find("safetensors"),
            std::string::npos);
  stdfs::remove_all(dir);
}

TEST(UnitApi, EditParametersListTheTableOfThePresets) {
  const auto params = edit_parameters();
  ASSERT_FALSE(params.empty());
  bool strength = false, gating = false;
  for (const auto& p : params) {
    EXPECT_FALSE(p.name.empty());
    EXPECT_FALSE(p.help.empty()) << p.name;
    strength |= p.name == "strength" && !p.is_switch;
    gating |= p.name == "no-gating" && p.is_switch;
  }
  EXPECT_TRUE(strength);
  EXPECT_TRUE(gating);
}

TEST(UnitApi, EditParametersStateTheirRangeAndEachPresetsValue) {
  // docs/edit-presets.md: T_repaint 0.7 (paper) and 0.9 (official), strength in (0, 1]; the
  // official code observes blocks 0..19 of TripoSG's 21.
  auto find = [](const std::vector<EditParameter>& ps, const std::string& name) {
    for (const auto& p : ps)
      if (p.name == name) return p;
    ADD_FAILURE() << "no parameter " << name;
    return EditParameter{};
  };
  const auto params = edit_parameters();
  const auto strength = find(params, "strength");
  EXPECT_DOUBLE_EQ(strength.defaults.at("paper"), 0.7);
  EXPECT_DOUBLE_EQ(strength.defaults.at("official"), 0.9);
  EXPECT_GT(strength.min, 0.0);
  EXPECT_DOUBLE_EQ(strength.max, 1.0);
  EXPECT_DOUBLE_EQ(find(params, "no-gating").defaults.at("official"), 0.0);
  EXPECT_TRUE(find(params, "steps").is_integer);
  EXPECT_EQ(find(params, "duplicate").defaults.at("official"), 3.0);
  EXPECT_THROW(edit_parameters(-1), Error);
}

TEST(E2EApi2, AnUnknownEditParameterIsAUsageErrorBeforeAnyInputIsRead) {
  Engine engine({model_dir()});
  EditFiles f;
  f.mesh = "/nonexistent/mesh.glb";
  f.edited_view = f.mask = "/nonexistent/view.png";
  f.output = (stdfs::temp_directory_path() / "never.glb").string();
  f.settings.params["duplicat"] = 1;
  EXPECT_NE(error_of([&] { engine.edit(f); }, ErrorCode::kUsage).find("duplicat"),
            std::string::npos);
}

TEST(UnitApi, AMeshBufferSurvivesAGlbRoundTrip) {
  const auto dir = stdfs::temp_directory_path();
  MeshBuffer m = pedestal(true);
  for (size_t i = 0; i < m.vertex_count(); ++i) m.colors.insert(m.colors.end(), {0.25f, 0.5f, 1.f});
  save_mesh((dir / "m.glb").string(), m);
  const MeshBuffer back = load_mesh((dir / "m.glb").string());
  EXPECT_EQ(back.triangle_count(), m.triangle_count());
  ASSERT_EQ(back.positions.size(), m.positions.size());
  ASSERT_EQ(back.colors.size(), m.colors.size());
  // The same set of corner points (a reader may reorder or weld vertices).
  auto sorted = [](const std::vector<float>& p) {
    std::vector<std::vector<float>> v;
    for (size_t i = 0; i + 2 < p.size(); i += 3) v.push_back({p[i], p[i + 1], p[i + 2]});
    std::sort(v.begin(), v.end());
    return v;
  };
  EXPECT_EQ(sorted(back.positions), sorted(m.positions));
}

TEST(UnitApi, TheModelCameraIsReadFromTheFolderAndNamedInJson) {
  const ModelCamera tiny = model_camera(model_dir());
  EXPECT_TRUE(tiny.orthographic);
  EXPECT_FLOAT_EQ(tiny.ortho_half, 1.f);
  EXPECT_EQ(tiny.image_size, 64);
  EXPECT_NE(model_camera_json(tiny).find("\"orthographic\""), std::string::npos);
  // A folder that states none (TripoSG as downloaded): Edit3D-Bench's camera, model frame.
  const auto dir = stdfs::temp_directory_path() / "vecset_api_camera";
  stdfs::create_directories(dir);
  const ModelCamera bench = model_camera(dir.string());
  EXPECT_FALSE(bench.orthographic);
  EXPECT_FLOAT_EQ(bench.distance, 3.6f);
  EXPECT_FLOAT_EQ(bench.fov_deg, 49.13f);
  EXPECT_EQ(model_domain(dir.string()).domain, "general");
  EXPECT_TRUE(model_domain(dir.string()).notice.empty());
  EXPECT_TRUE(model_domain(model_dir()).is_toy());
  EXPECT_FALSE(model_domain(model_dir()).notice.empty());
  // A bad entry is named by its field.
  save_text((dir / "vecset_defaults.json").string(), R"({"camera": {"projection": "fisheye"}})");
  try {
    model_camera(dir.string());
    ADD_FAILURE() << "a fisheye camera was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCorrupt);
    EXPECT_NE(std::string(e.what()).find("projection"), std::string::npos) << e.what();
  }
  save_text((dir / "vecset_defaults.json").string(), R"({"camera": {"fov_deg": 190}})");
  EXPECT_THROW(model_camera(dir.string()), Error);
  stdfs::remove_all(dir);
  EXPECT_STREQ(to_string(parse_projection("orthographic")), "orthographic");
  EXPECT_THROW(parse_projection("ortho"), Error);
}

TEST(UnitApi, APlacedCameraIsWhereTheRenderLooksFrom) {
  // A mesh far from the origin: the model's camera looks at its centre, an explicit one at the
  // origin.
  MeshBuffer m;
  add_box(m, 9.f, 0.f, -1.f, 11.f, 2.f, 1.f);
  RenderSettings s = front_view(RenderPass::kMask);
  s.camera.elevation_deg = 0.f;
  const PlacedCamera placed = place_camera(m, s);
  EXPECT_NEAR(placed.target[0], 10.f, 1e-4f);
  EXPECT_NEAR(placed.target[1], 1.f, 1e-4f);
  EXPECT_TRUE(placed.orthographic);
  const ImageBuffer img = render_view(m, s);
  int64_t on = 0;
  for (auto v : img.pixels) on += v > 127;
  // The 2 x 2 face fills 95% of the view's height and width: 0.95^2 of the pixels.
  EXPECT_NEAR(double(on) / img.pixels.size(), 0.9025, 0.03);
  s.camera.projection = Projection::kPerspective;
  s.camera.distance = 1.8f;
  const PlacedCamera explicit_cam = place_camera(m, s);
  EXPECT_NEAR(explicit_cam.target[0], 0.f, 1e-6f);
  EXPECT_NEAR(explicit_cam.eye[2], 1.8f, 1e-5f);
}

}  // namespace
