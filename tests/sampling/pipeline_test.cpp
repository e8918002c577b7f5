// The TripoSG pipeline on a small model folder written here: random DiT and DINOv2 weights, and a
// VAE whose decoder head is set by hand so that its field is analytic and independent of the
// latent:
//   with the cross block's attention and feed-forward outputs zeroed, width 2 and one Fourier
//   frequency, h = proj_query([x y z sin(xyz) cos(xyz)]) = (a, -a) with a = s (g(p) - c0),
//   g(p) = cos x + cos y + cos z; LayerNorm over (a, -a) gives a / sqrt(a^2 + eps), and
//   proj_out = (-k, 0) negated by the decoder makes the field k u / sqrt(u^2 + 1) with
//   u = g(p) - c0 for s = sqrt(eps). Its zero set is {g = c0}: with c0 = 2 + cos(0.6) a closed,
//   nearly round surface crossing the axes at radius 0.6 (positive inside). k = 10 makes the
//   extraction's near-surface band (|field| < 0.95) a thin shell, as for a real decoder.
// So every decoded mesh is known in closed form, and the whole path (encode, decode, frames,
// commands) can be checked against it.
#include "sampling/pipeline.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_run.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "expect_error.h"
#include "geometry/fps.h"
#include "geometry/frame.h"
#include "geometry/primitives.h"
#include "io/mesh_io.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"

namespace {

namespace stdfs = std::filesystem;
using namespace vecset;
using geometry::Mesh;
using geometry::Vec3;
using sampling::Pipeline;

constexpr int64_t kTokens = 32;
const double kC0 = 2.0 + std::cos(0.6);  // level of the analytic surface
constexpr double kAxisRadius = 0.6;      // where it crosses the axes
constexpr float kFieldScale = 10.f;

double field_value(double u) {
  return kFieldScale * u / std::sqrt(u * u + 1);
}

double level(const Vec3& p) {
  return std::cos(double(p.x())) + std::cos(double(p.y())) + std::cos(double(p.z()));
}

// A folder per test process, removed when the process ends.
struct TempRoot {
  std::string path;
  TempRoot() {
    path = (stdfs::temp_directory_path() / ("vecset_pipeline_test_" + std::to_string(::getpid())))
               .string();
    stdfs::create_directories(path);
  }
  ~TempRoot() {
    std::error_code ec;
    stdfs::remove_all(path, ec);
  }
};

const std::string& temp_root() {
  static TempRoot root;
  return root.path;
}

model::TripoSGVAEConfig tiny_vae() {
  model::TripoSGVAEConfig c;
  c.latent_channels = 4;
  c.num_attention_heads = 1;
  c.width_encoder = 8;
  c.width_decoder = 2;
  c.num_layers_encoder = 1;
  c.num_layers_decoder = 1;
  c.embed_frequency = 1;
  return c;
}

// The analytic decoder head described at the top of the file.
void set_analytic_head(model::TripoSGVAE& vae) {
  torch::NoGradGuard no_grad;
  const std::string cross = "decoder.blocks." + std::to_string(vae->config().num_layers_decoder);
  auto params = vae->named_parameters();
  auto set = [&](const std::string& key, const torch::Tensor& value) {
    auto* p = params.find(key);
    ASSERT_NE(p, nullptr) << key;
    ASSERT_EQ(p->sizes(), value.sizes()) << key;
    p->copy_(value);
  };
  for (const char* k :
       {".attn2.to_out.0.weight", ".attn2.to_out.0.bias", ".ff.net.2.weight", ".ff.net.2.bias"}) {
    auto* p = params.find(cross + k);
    ASSERT_NE(p, nullptr) << cross + k;
    p->zero_();
  }
  const float s = std::sqrt(1e-5f);  // LayerNorm eps of norm_out
  auto row = torch::tensor({0.f, 0.f, 0.f, 0.f, 0.f, 0.f, s, s, s});
  set("decoder.proj_query.weight", torch::stack({row, -row}));
  set("decoder.proj_query.bias", torch::tensor({-s * float(kC0), s * float(kC0)}));
  set("decoder.norm_out.weight", torch::ones({2}));
  set("decoder.norm_out.bias", torch::zeros({2}));
  set("decoder.proj_out.weight", torch::tensor({{-kFieldScale, 0.f}}));
  set("decoder.proj_out.bias", torch::zeros({1}));
}

// Writes the small model folder once per process.
const std::string& model_folder() {
  static const std::string root = [] {
    const std::string r = temp_root() + "/model";
    stdfs::remove_all(r);
    for (const char* d :
         {"vae", "transformer", "image_encoder_dinov2", "feature_extractor_dinov2", "scheduler"})
      stdfs::create_directories(r + "/" + d);
    torch::manual_seed(1234);

    auto vc = tiny_vae();
    model::TripoSGVAE vae(vc);
    set_analytic_head(vae);
    auto vj = vc.to_json();
    vj["num_tokens"] = kTokens;
    fs::write_json_atomic(r + "/vae/config.json", vj);
    io::save_safetensors(r + "/vae/diffusion_pytorch_model.safetensors", io::state_dict(*vae));

    model::TripoSGDiTConfig dc;
    dc.num_attention_heads = 2;
    dc.width = 16;
    dc.in_channels = vc.latent_channels;
    dc.num_layers = 3;
    dc.cross_attention_dim = 8;
    model::TripoSGDiT dit(dc);
    fs::write_json_atomic(r + "/transformer/config.json", dc.to_json());
    io::save_safetensors(r + "/transformer/diffusion_pytorch_model.safetensors",
                         io::state_dict(*dit));

    nlohmann::json dino = {
        {"hidden_size", 8},        {"num_hidden_layers", 1}, {"num_attention_heads", 2},
        {"patch_size", 14},        {"image_size", 28},       {"mlp_ratio", 2},
        {"layer_norm_eps", 1e-6},  {"qkv_bias", true},       {"layerscale_value", 1.0},
        {"use_swiglu_ffn", false}, {"hidden_act", "gelu"}};
    model::Dinov2Model enc(model::Dinov2Config::from_json(dino));
    fs::write_json_atomic(r + "/image_encoder_dinov2/config.json", dino);
    io::save_safetensors(r + "/image_encoder_dinov2/model.safetensors", io::state_dict(*enc));

    nlohmann::json proc = {{"image_processor_type", "BitImageProcessor"},
                           {"do_resize", true},
                           {"size", {{"shortest_edge", 32}}},
                           {"resample", 3},
                           {"do_center_crop", true},
                           {"crop_size", {{"height", 28}, {"width", 28}}},
                           {"do_rescale", true},
                           {"rescale_factor", 1.0 / 255.0},
                           {"do_normalize", true},
                           {"image_mean", {0.485, 0.456, 0.406}},
                           {"image_std", {0.229, 0.224, 0.225}},
                           {"do_convert_rgb", true}};
    fs::write_json_atomic(r + "/feature_extractor_dinov2/preprocessor_config.json", proc);
    fs::write_json_atomic(
        r + "/scheduler/scheduler_config.json",
        {{"num_train_timesteps", 1000}, {"shift", 1.0}, {"use_dynamic_shifting", false}});
    return r;
  }();
  return root;
}

Image test_image(int w, int h, int channels, uint32_t seed) {
  Image im(w, h, channels);
  uint32_t x = seed * 2654435761u + 1;
  for (auto& v : im.data) {
    x = x * 1664525u + 1013904223u;
    v = float((x >> 8) & 0xff) / 255.f;
  }
  return im;
}

geometry::ExtractOptions small_extract() {
  geometry::ExtractOptions o;
  o.resolutions = {16, 32, 64};
  return o;
}

double max_level_error(const Mesh& m) {
  double e = 0;
  for (const auto& v : m.vertices) e = std::max(e, std::abs(level(v) - kC0));
  return e;
}

using vecset::testing::code_of;

// ---------------------------------------------------------------------------------------------

TEST(UnitPipelineFrame, BenchMeshesAreScaledByTwoAndBackExactly) {
  Mesh m = geometry::make_icosphere(2, 0.45f, Vec3(0.02f, -0.01f, 0.03f));
  auto f = sampling::choose_frame(m);
  EXPECT_EQ(f.mode, sampling::FrameMode::kBench);
  EXPECT_EQ(f.to_model.scale, 2.f);
  Mesh model = geometry::transformed(m, f.to_model);
  for (size_t i = 0; i < m.vertices.size(); ++i)
    EXPECT_EQ(model.vertices[i], (2.f * m.vertices[i]).eval());
  Mesh back = geometry::transformed(model, f.to_user());
  for (size_t i = 0; i < m.vertices.size(); ++i) EXPECT_EQ(back.vertices[i], m.vertices[i]);
  EXPECT_EQ(back.faces, m.faces);
}

TEST(UnitPipelineFrame, ArbitraryMeshesAreNormalisedAndMappedBack) {
  Mesh m = geometry::make_box(Vec3(10, 0, -1), Vec3(20, 3, 1));
  auto f = sampling::choose_frame(m);
  EXPECT_EQ(f.mode, sampling::FrameMode::kNormalize);
  Mesh model = geometry::transformed(m, f.to_model);
  auto b = geometry::bounds(model);
  EXPECT_NEAR(b.max.x(), 0.95f, 1e-6);
  EXPECT_NEAR(b.min.x(), -0.95f, 1e-6);
  EXPECT_NEAR(b.max.y(), 0.95f * 3 / 10, 1e-6);
  EXPECT_NEAR(b.center().z(), 0.f, 1e-6);
  Mesh back = geometry::transformed(model, f.to_user());
  for (size_t i = 0; i < m.vertices.size(); ++i)
    EXPECT_LT((back.vertices[i] - m.vertices[i]).norm(), 1e-5f * 20);
  // Small meshes inside the bench box are normalised too (x2 would leave them tiny).
  EXPECT_EQ(sampling::choose_frame(geometry::make_icosphere(1, 0.1f)).mode,
            sampling::FrameMode::kNormalize);
  // Forced modes.
  EXPECT_EQ(sampling::choose_frame(m, sampling::FrameMode::kBench).to_model.scale, 2.f);
  auto id = sampling::choose_frame(m, sampling::FrameMode::kModel);
  EXPECT_EQ(id.to_model.scale, 1.f);
  EXPECT_TRUE(id.to_model.translation.isZero());
  EXPECT_EQ(sampling::parse_frame_mode("normalise"), sampling::FrameMode::kNormalize);
  EXPECT_EQ(code_of([] { sampling::parse_frame_mode("sideways"); }), ErrorCode::kUsage);
  EXPECT_EQ(code_of([] { sampling::choose_frame(Mesh{}); }), ErrorCode::kInvalidInput);
}

TEST(UnitPipelineOptions, LadderDeviceAndDtype) {
  EXPECT_EQ(sampling::resolution_ladder(504), (std::vector<int>{63, 126, 252, 504}));
  EXPECT_EQ(sampling::resolution_ladder(256), (std::vector<int>{64, 128, 256}));
  EXPECT_EQ(sampling::resolution_ladder(100), (std::vector<int>{50, 100}));
  EXPECT_EQ(sampling::resolution_ladder(64), (std::vector<int>{64}));
  EXPECT_EQ(code_of([] { sampling::resolution_ladder(1); }), ErrorCode::kUsage);
  EXPECT_EQ(sampling::parse_dtype("fp16"), torch::kFloat16);
  EXPECT_EQ(sampling::parse_dtype("BF16"), torch::kBFloat16);
  EXPECT_EQ(sampling::parse_dtype("float32"), torch::kFloat32);
  EXPECT_EQ(code_of([] { sampling::parse_dtype("int8"); }), ErrorCode::kUsage);
  EXPECT_TRUE(sampling::parse_device("cpu").is_cpu());
  EXPECT_EQ(code_of([] { sampling::parse_device("abacus"); }), ErrorCode::kUsage);
  if (!torch::cuda::is_available()) {
    EXPECT_EQ(code_of([] { sampling::parse_device("cuda"); }), ErrorCode::kUnsupported);
  }
  EXPECT_EQ(code_of([] { sampling::check_device_dtype(torch::kCPU, torch::kFloat16); }),
            ErrorCode::kUnsupported);
  EXPECT_EQ(code_of([] { Pipeline p(temp_root() + "/no_such_model"); }), ErrorCode::kNotFound);
}

// ---------------------------------------------------------------------------------------------

class UnitPipeline : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { pipe_ = new Pipeline(model_folder()); }
  static void TearDownTestSuite() {
    delete pipe_;
    pipe_ = nullptr;
  }
  static Pipeline* pipe_;
};
Pipeline* UnitPipeline::pipe_ = nullptr;

TEST_F(UnitPipeline, LoadsTheFolderAndReportsShapes) {
  EXPECT_EQ(pipe_->default_tokens(), kTokens);
  EXPECT_EQ(pipe_->scheduler_config().num_train_timesteps, 1000);
  auto cond = pipe_->encode_image(test_image(40, 30, 4, 1));
  EXPECT_EQ(cond.sizes(), (std::vector<int64_t>{1, 1 + 2 * 2, 8}));
  EXPECT_EQ(cond.scalar_type(), torch::kFloat32);
  EXPECT_TRUE(torch::isfinite(cond).all().item<bool>());

  sampling::EncodeOptions eo;
  eo.surface_points = 4000;
  auto enc = pipe_->encode_mesh(geometry::make_icosphere(3, 0.8f), eo);
  EXPECT_EQ(enc.latents.sizes(), (std::vector<int64_t>{1, kTokens, 4}));
  EXPECT_EQ(enc.query_points.sizes(), (std::vector<int64_t>{1, kTokens, 3}));
  EXPECT_EQ(enc.query_index.sizes(), (std::vector<int64_t>{1, kTokens}));
  EXPECT_EQ(enc.surface.sizes(), (std::vector<int64_t>{1, 4000, 6}));
  EXPECT_TRUE(torch::equal(enc.latents, enc.mean));  // posterior mean by default
  eo.tokens = 8;
  EXPECT_EQ(pipe_->encode_mesh(geometry::make_icosphere(2, 0.8f), eo).latents.size(1), 8);
}

TEST_F(UnitPipeline, EncodeImageCompositesRgbaOverWhite) {
  // Left half transparent (any colour), right half opaque: equals the RGB image with white on
  // the left.
  Image rgba = test_image(40, 30, 4, 2);
  Image rgb(40, 30, 3);
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) {
      const bool opaque = x >= 20;
      rgba.at(x, y, 3) = opaque ? 1.f : 0.f;
      for (int c = 0; c < 3; ++c) rgb.at(x, y, c) = opaque ? rgba.at(x, y, c) : 1.f;
    }
  auto a = pipe_->encode_image(rgba);
  auto b = pipe_->encode_image(rgb);
  EXPECT_TRUE(torch::equal(a, b));
  EXPECT_FALSE(torch::equal(a, pipe_->encode_image(test_image(40, 30, 3, 2))));
  EXPECT_EQ(code_of([&] { pipe_->encode_image(Image{}); }), ErrorCode::kInvalidInput);
}

TEST_F(UnitPipeline, EncodeMeshQueriesLieOnTheSphereInFpsOrder) {
  const float r = 0.8f;
  sampling::EncodeOptions eo;
  eo.surface_points = 6000;
  eo.seed = 3;
  auto enc = pipe_->encode_mesh(geometry::make_icosphere(3, r), eo);
  auto q = enc.query_points[0].contiguous();
  auto idx = enc.query_index[0];
  // The query points are surface samples: on the flat faces of the icosphere, so between the
  // inscribed radius of its faces (r cos 4.6 deg for subdivision 3) and r.
  auto norms = q.norm(2, 1);
  EXPECT_GT(norms.min().item<float>(), r * 0.99f);
  EXPECT_LT(norms.max().item<float>(), r * 1.0001f);
  EXPECT_TRUE(torch::equal(q, enc.surface[0].index_select(0, idx).narrow(1, 0, 3)));
  // The normals are unit face normals, nearly radial.
  auto n = enc.surface[0].index_select(0, idx).narrow(1, 3, 3);
  EXPECT_NEAR(n.norm(2, 1).min().item<float>(), 1.f, 1e-5);
  EXPECT_GT((n * q).sum(1).div(norms).min().item<float>(), 0.99f);
  // FPS order: the distance of each new point to the ones before it never increases.
  auto acc = q.accessor<float, 2>();
  double prev = 1e30;
  for (int64_t k = 1; k < kTokens; ++k) {
    double d = 1e30;
    for (int64_t j = 0; j < k; ++j) {
      double s = 0;
      for (int c = 0; c < 3; ++c) s += std::pow(double(acc[k][c]) - acc[j][c], 2);
      d = std::min(d, std::sqrt(s));
    }
    EXPECT_LE(d, prev + 1e-5) << "token " << k;
    prev = d;
  }
  // 32 points spread over a sphere of radius 0.8: the last one is still far from the others.
  EXPECT_GT(prev, 0.2);
}

TEST_F(UnitPipeline, EncodeMeshIsDeterministicPerSeed) {
  auto mesh = geometry::make_icosphere(2, 0.7f);
  sampling::EncodeOptions eo;
  eo.surface_points = 3000;
  eo.seed = 5;
  auto a = pipe_->encode_mesh(mesh, eo);
  auto b = pipe_->encode_mesh(mesh, eo);
  EXPECT_TRUE(torch::equal(a.latents, b.latents));
  EXPECT_TRUE(torch::equal(a.query_index, b.query_index));
  eo.latent = sampling::LatentChoice::kSample;
  auto s1 = pipe_->encode_mesh(mesh, eo);
  auto s2 = pipe_->encode_mesh(mesh, eo);
  EXPECT_TRUE(torch::equal(s1.latents, s2.latents));
  EXPECT_TRUE(torch::equal(s1.mean, a.mean));
  EXPECT_FALSE(torch::equal(s1.latents, s1.mean));
  // The sample is mean + std * eps with a standard-normal eps.
  auto eps = (s1.latents - s1.mean) / torch::exp(0.5 * s1.logvar);
  EXPECT_LT(eps.abs().max().item<float>(), 6.f);
  eo.seed = 6;
  EXPECT_FALSE(torch::equal(pipe_->encode_mesh(mesh, eo).query_index, a.query_index));
  EXPECT_EQ(code_of([&] { pipe_->encode_mesh(Mesh{}, eo); }), ErrorCode::kInvalidInput);
  eo.surface_points = 0;
  EXPECT_EQ(code_of([&] { pipe_->encode_mesh(mesh, eo); }), ErrorCode::kUsage);
}

TEST_F(UnitPipeline, DecodeExtractsTheAnalyticSurfaceAndReportsQueries) {
  auto latents = torch::randn({1, kTokens, 4});
  auto d = pipe_->decode_to_mesh(latents, small_extract());
  ASSERT_FALSE(d.mesh.empty());
  EXPECT_GT(d.mesh.faces.size(), 1000u);
  // Linear interpolation along edges of 2.01/64: the level error stays far below this.
  const double err = max_level_error(d.mesh);
  std::printf("analytic decode: max |g - c0| %.3g, %lld queries, %zu faces\n", err,
              static_cast<long long>(d.queries), d.mesh.faces.size());
  EXPECT_LT(err, 2e-3);
  auto b = geometry::bounds(d.mesh);
  EXPECT_NEAR(b.max.maxCoeff(), kAxisRadius, 5e-3);
  EXPECT_NEAR(b.min.minCoeff(), -kAxisRadius, 5e-3);
  EXPECT_GT(geometry::signed_volume(d.mesh), 0.0);  // positive inside, faces outward
  ASSERT_EQ(d.levels.size(), 3u);
  int64_t sum = 0;
  for (const auto& l : d.levels) sum += l.queries;
  EXPECT_EQ(d.queries, sum);
  EXPECT_EQ(d.levels[0].queries, 17 * 17 * 17);  // the coarse level is dense
  EXPECT_LT(d.queries, 17 * 17 * 17 + 33 * 33 * 33 + 65 * 65 * 65);
  EXPECT_GE(d.seconds, d.prepare_seconds);
  // The band holds every surface cell: the same mesh as one dense 64^3 pass.
  geometry::ExtractOptions dense;
  dense.resolutions = {64};
  auto dd = pipe_->decode_to_mesh(latents, dense);
  EXPECT_EQ(dd.queries, 65 * 65 * 65);
  EXPECT_EQ(dd.mesh.vertices.size(), d.mesh.vertices.size());
  EXPECT_EQ(dd.mesh.faces.size(), d.mesh.faces.size());
  EXPECT_EQ(d.to_json()["queries"].get<int64_t>(), d.queries);
  // make_field is the same field: positive inside, zero on the surface.
  auto stats = std::make_shared<sampling::FieldStats>();
  auto field = pipe_->make_field(latents, stats);
  const float pts[6] = {0, 0, 0, 0.9f, 0, 0};
  float val[2];
  field(pts, 2, val);
  const double u0 = 3 - kC0, u1 = std::cos(0.9) + 2 - kC0;
  EXPECT_NEAR(val[0], field_value(u0), 1e-3);
  EXPECT_NEAR(val[1], field_value(u1), 1e-3);
  EXPECT_EQ(stats->queries, 2);
  EXPECT_EQ(code_of([&] {
              pipe_->decode_to_mesh(torch::zeros({1, kTokens, 5}));
            }),
            ErrorCode::kShape);
}

TEST_F(UnitPipeline, GenerateIsDeterministicPerSeed) {
  const Image image = test_image(36, 36, 3, 7);
  sampling::GenerateOptions go;
  go.steps = 3;
  go.guidance = 3.0;
  go.seed = 11;
  go.extract.resolutions = {16, 32};
  int calls = 0;
  go.on_step = [&calls](sampling::StepState&) { ++calls; };
  std::vector<long> sample_steps;
  pipe_->set_progress([&sample_steps](const sampling::ProgressEvent& e) {
    if (e.stage == "sample") sample_steps.push_back(e.step);
  });
  auto a = pipe_->generate(image, go);
  pipe_->set_progress({});
  EXPECT_EQ(calls, 3);
  EXPECT_EQ(sample_steps, (std::vector<long>{0, 1, 2, 3}));
  EXPECT_EQ(a.latents.sizes(), (std::vector<int64_t>{1, kTokens, 4}));
  EXPECT_TRUE(torch::isfinite(a.latents).all().item<bool>());
  auto b = pipe_->generate(image, go);
  EXPECT_TRUE(torch::equal(a.latents, b.latents));
  ASSERT_FALSE(a.decoded.mesh.empty());
  EXPECT_EQ(a.decoded.mesh.vertices, b.decoded.mesh.vertices);
  EXPECT_EQ(a.decoded.mesh.faces, b.decoded.mesh.faces);
  EXPECT_LT(max_level_error(a.decoded.mesh), 1e-2);
  go.seed = 12;
  go.decode = false;
  auto c = pipe_->generate(image, go);
  EXPECT_FALSE(torch::equal(a.latents, c.latents));
  EXPECT_TRUE(c.decoded.mesh.empty());
  // Without guidance the conditional branch alone runs.
  go.guidance = 1.0;
  EXPECT_FALSE(torch::equal(pipe_->generate(image, go).latents, c.latents));
}

// ---------------------------------------------------------------------------------------------
// The commands.

using vecset::testing::CliRun;

CliRun run_cli(const std::string& args) {
  return vecset::testing::run_vecset(args);
}

class E2EPipelineCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!stdfs::exists(VECSET_BINARY)) GTEST_SKIP() << "no program at " << VECSET_BINARY;
    dir_ = temp_root() + "/cli";
    stdfs::create_directories(dir_);
  }
  std::string dir_;
};

TEST_F(E2EPipelineCli, RoundtripWritesTheDecodedMeshInTheInputFrame) {
  const std::string in = dir_ + "/bench_sphere.glb", out = dir_ + "/bench_out.glb";
  const std::string report = dir_ + "/bench_report.json";
  io::write_glb(in, geometry::make_icosphere(3, 0.4f));
  stdfs::remove(out);
  // fp32: the figures below are the frame mapping's, to fp32's precision (bf16 moves the
  // decoded surface by about 1%).
  auto r = run_cli("roundtrip --model " + model_folder() + " --mesh " + in + " -o " + out +
                   " --dtype fp32 --surface-points 3000 --resolution 64 --report " + report);
  ASSERT_EQ(r.code, 0) << r.out;
  Mesh m = io::read_mesh(out);
  // Bench frame: decoded in the model frame (axis radius 0.6), divided by 2 on the way out.
  auto b = geometry::bounds(m);
  EXPECT_NEAR(b.max.maxCoeff(), kAxisRadius / 2, 5e-3);
  EXPECT_NEAR(b.min.minCoeff(), -kAxisRadius / 2, 5e-3);
  auto j = fs::read_json(report, "report");
  EXPECT_EQ(j["frame"]["mode"], "bench");
  EXPECT_EQ(j["tokens"].get<int64_t>(), kTokens);
  EXPECT_GT(j["decode"]["queries"].get<int64_t>(), 0);
  // The input sphere (radius 0.4) against the output surface (radius about 0.3).
  EXPECT_NEAR(j["chamfer_input_frame"].get<double>(), 0.1, 0.02);

  // An arbitrary mesh is normalised (centre to the origin, largest extent to 1.9) and the result
  // mapped back: centre 4, axis radius 0.6 * 4 / 1.9.
  const std::string box = dir_ + "/box.glb", box_out = dir_ + "/box_out.glb";
  io::write_glb(box, geometry::make_box(Vec3(2, 2, 2), Vec3(6, 6, 6)));
  r = run_cli("roundtrip --model " + model_folder() + " --mesh " + box + " -o " + box_out +
              " --dtype fp32 --surface-points 3000 --resolution 64 --seed 9");
  ASSERT_EQ(r.code, 0) << r.out;
  auto bb = geometry::bounds(io::read_mesh(box_out));
  EXPECT_LT((bb.center() - Vec3(4, 4, 4)).norm(), 1e-2f);
  EXPECT_NEAR(bb.extent().maxCoeff(), 2 * kAxisRadius * 4 / 1.9, 2e-2);
}

TEST_F(E2EPipelineCli, GenerateWritesAReadableGlb) {
  const std::string img = dir_ + "/cond.png", out = dir_ + "/gen.glb";
  const std::string lat = dir_ + "/gen_latents.safetensors";
  write_png(img, test_image(48, 40, 4, 3));
  stdfs::remove(out);
  auto r = run_cli("generate --model " + model_folder() + " --image " + img + " -o " + out +
                   " --steps 2 --guidance 5 --seed 3 --resolution 32 --latents " + lat);
  ASSERT_EQ(r.code, 0) << r.out;
  Mesh m = io::read_mesh(out);
  EXPECT_LT(max_level_error(m), 1e-2);
  io::SafeTensors st(lat);
  EXPECT_EQ(st.info("latents").shape, (std::vector<int64_t>{1, kTokens, 4}));
}

TEST_F(E2EPipelineCli, BadInputsFailWithClearMessages) {
  using vecset::testing::expect_cli_failure;
  const std::string model = " --model " + model_folder();
  const std::string x = dir_ + "/x.glb", y = dir_ + "/y.glb", z = dir_ + "/z.glb";
  for (const auto& p : {x, y, z}) stdfs::remove(p);
  expect_cli_failure(run_cli("roundtrip" + model + " -o " + x), int(ErrorCode::kUsage),
                     "--mesh is required", {x});

  const std::string missing = dir_ + "/no_such_mesh.glb";
  expect_cli_failure(run_cli("roundtrip" + model + " --mesh " + missing + " -o " + x),
                     int(ErrorCode::kNotFound), missing, {x});

  const std::string in = dir_ + "/keep.glb";
  io::write_glb(in, geometry::make_icosphere(1, 0.4f));
  const auto size_before = stdfs::file_size(in);
  auto r = run_cli("roundtrip" + model + " --mesh " + in + " -o " + in);
  EXPECT_EQ(r.code, int(ErrorCode::kUsage)) << r.out;
  EXPECT_NE(r.out.find("refusing to overwrite"), std::string::npos) << r.out;
  EXPECT_EQ(stdfs::file_size(in), size_before);

  const std::string not_image = dir_ + "/not_an_image.png";
  {
    std::ofstream f(not_image);
    f << "this is text, not a PNG";
  }
  expect_cli_failure(
      run_cli("generate" + model + " --image " + not_image + " -o " + y + " --steps 1"),
      int(ErrorCode::kCorrupt), "--image", {y});

  const std::string empty = dir_ + "/empty.obj";
  {
    std::ofstream f(empty);
    f << "v 0 0 0\nv 1 0 0\n";
  }
  expect_cli_failure(run_cli("roundtrip" + model + " --mesh " + empty + " -o " + z),
                     int(ErrorCode::kInvalidInput), "--mesh", {z});
}

}  // namespace
