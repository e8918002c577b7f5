// vecset serve over HTTP on 127.0.0.1 (docs/api.md), in process: the whole edit flow on the bundled
// vecset-tiny against the library's own result, every endpoint's errors, cancel, restart, the
// token, paths that try to leave the data folder, and concurrent clients while an edit runs.
#include <gtest/gtest.h>
#include <httplib.h>

#include <vecset/vecset.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>

#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/wait.h>

#include "../gltf_quad.h"
#include "serve/assets.h"
#include "serve/http_error.h"
#include "serve/server.h"
#include "serve/sha256.h"

namespace {
namespace stdfs = std::filesystem;
using namespace vecset;
using json = nlohmann::json;

const std::string kModel = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
const std::string kDemo = std::string(VECSET_SOURCE_DIR) + "/web/demos/snowman.glb";

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string png_bytes(const ImageBuffer& img) {
  const auto v = encode_png(img);
  return std::string(v.begin(), v.end());
}

serve::ServeOptions options_for(const std::string& data, int64_t max_upload = 8ll << 20) {
  serve::ServeOptions o;
  o.model_dir = kModel;
  o.port = 0;
  o.data_dir = data;
  o.web_dir = std::string(VECSET_SOURCE_DIR) + "/web";
  o.max_upload_bytes = max_upload;
  o.max_queue = 4;
  return o;
}

// The snowman's front view as the edit renders it, a mask over its top fifth (the hat) and that
// view with the masked part painted white (the hat removed).
struct EditPictures {
  ImageBuffer view, mask, edited;
};
EditPictures hat_removal(const MeshBuffer& mesh, int size, int share_percent = 20) {
  RenderSettings rs;
  rs.camera = ViewCamera{};
  rs.size = size;
  rs.pass = RenderPass::kMask;
  const ImageBuffer sil = render_view(mesh, rs);
  int top = size, bottom = -1;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      if (sil.pixels[static_cast<size_t>(y * size + x) * sil.channels] > 127) {
        top = std::min(top, y);
        bottom = std::max(bottom, y);
      }
  EXPECT_LT(top, bottom) << "the demo object is not in view";
  const int cut = top + (bottom - top) * share_percent / 100;
  rs.pass = RenderPass::kView;
  EditPictures p;
  p.view = render_view(mesh, rs);
  p.edited = p.view;
  p.mask = ImageBuffer{size, size, 1, std::vector<uint8_t>(static_cast<size_t>(size) * size, 0)};
  for (int y = std::max(0, top - 4); y <= cut; ++y)
    for (int x = 0; x < size; ++x) {
      p.mask.pixels[static_cast<size_t>(y * size + x)] = 255;
      for (int c = 0; c < p.edited.channels; ++c)
        p.edited.pixels[static_cast<size_t>(y * size + x) * p.edited.channels + c] = 255;
    }
  return p;
}

class Client {
 public:
  explicit Client(int port) : http_("127.0.0.1", port) { http_.set_read_timeout(600, 0); }
  httplib::Result get(const std::string& path) { return http_.Get(path.c_str(), headers_); }
  httplib::Result post(const std::string& path, const json& body) {
    return http_.Post(path.c_str(), headers_, body.dump(), "application/json");
  }
  httplib::Result post_raw(const std::string& path, const std::string& body, const char* type) {
    return http_.Post(path.c_str(), headers_, body, type);
  }
  httplib::Result del(const std::string& path) { return http_.Delete(path.c_str(), headers_); }
  // POST /api/v1/jobs/{id}/cancel.
  httplib::Result cancel(const std::string& id) {
    return http_.Post(("/api/v1/jobs/" + id + "/cancel").c_str(), headers_, "", "application/json");
  }
  httplib::Result upload(const std::string& bytes, const std::string& name) {
    httplib::MultipartFormDataItems items = {{"file", bytes, name, "application/octet-stream"}};
    return http_.Post("/api/v1/assets", headers_, items);
  }
  // The id of an uploaded file (fails the test when the upload is refused).
  std::string asset(const std::string& bytes, const std::string& name) {
    auto r = upload(bytes, name);
    EXPECT_TRUE(r && (r->status == 200 || r->status == 201)) << (r ? r->body : "no answer");
    return r ? json::parse(r->body).value("id", "") : "";
  }
  json job(const std::string& id) { return json::parse(get("/api/v1/jobs/" + id)->body); }
  // Polls until the job has ended.
  json wait_ended(const std::string& id, double seconds = 900) {
    const auto t0 = std::chrono::steady_clock::now();
    for (;;) {
      json j = job(id);
      const std::string s = j["state"];
      if (s == "done" || s == "failed" || s == "cancelled") return j;
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > seconds)
        return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  httplib::Headers headers_;
  httplib::Client http_;
};

// The error body of an answer: {"error": {"code", "message"}}.
json error_of(const httplib::Result& r) {
  EXPECT_TRUE(r) << "no answer";
  if (!r) return json();
  const auto j = json::parse(r->body, nullptr, false);
  EXPECT_TRUE(j.is_object() && j.contains("error")) << r->status << " " << r->body;
  return j.is_object() && j.contains("error") ? j["error"] : json();
}

class E2EServe : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    data_ = (stdfs::temp_directory_path() / "serve_suite").string();
    stdfs::remove_all(data_);
    server_ = new serve::Server(options_for(data_));
    server_->start();
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  static serve::Server* server_;
  static std::string data_;
};
serve::Server* E2EServe::server_ = nullptr;
std::string E2EServe::data_;

TEST(UnitServe, Sha256MatchesTheStandardsTestVectors) {
  // FIPS 180-4 examples, and lengths on either side of the one- and two-block padding edges.
  EXPECT_EQ(serve::sha256_hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(serve::sha256_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(serve::sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(serve::sha256_hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  EXPECT_EQ(serve::sha256_hex(std::string(64, 'a')),
            "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb");
}

TEST_F(E2EServe, HealthSchemaAndDemosDescribeTheServer) {
  Client c(server_->port());
  auto h = json::parse(c.get("/api/v1/health")->body);
  EXPECT_EQ(h["status"], "ok");
  EXPECT_EQ(h["model"], kModel);
  EXPECT_EQ(h["device"], "cpu");
  EXPECT_EQ(h["queue"]["capacity"], 4);
  auto s = json::parse(c.get("/api/v1/schema")->body);
  ASSERT_TRUE(s["kinds"].contains("edit"));
  EXPECT_EQ(s["kinds"]["edit"]["inputs"]["mask"]["required"], true);
  EXPECT_EQ(s["kinds"]["edit"]["params"]["preset"]["choices"], json({"official", "paper"}));
  // The edit parameters are the library's table, with each preset's default at the model's size.
  const auto table = edit_parameters(7);
  ASSERT_EQ(s["edit_parameters"].size(), table.size());
  for (size_t i = 0; i < table.size(); ++i) {
    EXPECT_EQ(s["edit_parameters"][i]["name"], table[i].name);
    EXPECT_EQ(s["edit_parameters"][i]["defaults"]["paper"].get<double>(),
              table[i].defaults.at("paper"));
  }
  auto d = json::parse(c.get("/api/v1/demos")->body);
  ASSERT_GE(d["demos"].size(), 1u);
  EXPECT_EQ(d["demos"][0]["mesh"], serve::sha256_hex(read_file(kDemo)));
  // The editor's page and three.js are served from the same origin (when installed).
  auto page = c.get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_FALSE(page->has_header("Access-Control-Allow-Origin"));
}

TEST_F(E2EServe, UploadsAreContentAddressedAndReadBeforeTheyAreKept) {
  Client c(server_->port());
  const std::string glb = read_file(kDemo);
  auto a = c.upload(glb, "snowman.glb");
  ASSERT_TRUE(a);
  auto b = c.upload(glb, "other-name.glb");
  ASSERT_TRUE(b);
  const auto ja = json::parse(a->body), jb = json::parse(b->body);
  EXPECT_EQ(ja["id"], jb["id"]);
  EXPECT_EQ(ja["id"], serve::sha256_hex(glb));
  EXPECT_EQ(ja["kind"], "mesh");
  EXPECT_EQ(b->status, 200);  // known content
  EXPECT_GT(ja["triangles"].get<int>(), 100);
  // The demo is a toy-world object (its glTF mark), the same mesh saved by a host program is not:
  // the editor keeps a toy model's notice for the second.
  EXPECT_TRUE(ja["toy_world"].get<bool>());
  const std::string resaved = (stdfs::temp_directory_path() / "serve_suite_resaved.glb").string();
  save_mesh(resaved, load_mesh(kDemo));
  auto plain = c.upload(read_file(resaved), "resaved.glb");
  ASSERT_TRUE(plain);
  EXPECT_FALSE(json::parse(plain->body)["toy_world"].get<bool>());
  // The file comes back as it was.
  EXPECT_EQ(c.get("/api/v1/assets/" + ja["id"].get<std::string>())->body, glb);

  auto r = c.upload("hello, this is not a mesh\n", "note.txt");
  EXPECT_EQ(r->status, 415);
  EXPECT_EQ(error_of(r)["code"], 2);
  r = c.upload(glb.substr(0, 300), "cut.glb");  // a GLB cut short
  EXPECT_EQ(r->status, 422);
  EXPECT_EQ(error_of(r)["code"], 4);
  // The refusal names the client's file, not the server's folders.
  const std::string refusal = error_of(r)["message"];
  EXPECT_EQ(refusal.find(data_), std::string::npos) << refusal;
  EXPECT_EQ(refusal.find("incoming-"), std::string::npos) << refusal;
  EXPECT_NE(refusal.find("'cut.glb'"), std::string::npos) << refusal;
  std::string png = png_bytes(ImageBuffer{4, 4, 3, std::vector<uint8_t>(48, 9)});
  r = c.upload(png.substr(0, 40), "cut.png");
  EXPECT_EQ(r->status, 422);
  r = c.upload("", "empty.png");
  EXPECT_EQ(r->status, 400);
  // A refused file leaves nothing behind.
  for (const auto& e : stdfs::directory_iterator(data_ + "/assets"))
    EXPECT_EQ(e.path().filename().string().find("incoming-"), std::string::npos) << e.path();
  r = c.post_raw("/api/v1/assets", glb, "application/octet-stream");
  EXPECT_EQ(r->status, 415);
  // Over the limit: refused from its Content-Length before the body is read.
  r = c.upload(std::string(9 << 20, 'x'), "big.glb");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_EQ(error_of(r)["code"], 2);
}

TEST_F(E2EServe, RenderIsTheSourceViewTheEditWouldRender) {
  Client c(server_->port());
  const std::string id = c.asset(read_file(kDemo), "snowman.glb");
  auto r =
      c.post("/api/v1/render", {{"mesh", id}, {"azimuth", 30}, {"elevation", 10}, {"size", 96}});
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
  RenderSettings rs;
  rs.camera = ViewCamera{};
  rs.camera.azimuth_deg = 30;
  rs.camera.elevation_deg = 10;
  rs.size = 96;
  rs.pass = RenderPass::kView;
  rs.model = model_camera(kModel);  // the server renders with its model's camera
  EXPECT_EQ(r->body, png_bytes(render_view(load_mesh(kDemo), rs)));

  EXPECT_EQ(c.post("/api/v1/render", {{"mesh", id}, {"pass", "x-ray"}})->status, 400);
  EXPECT_EQ(c.post("/api/v1/render", {{"mesh", id}, {"size", 100000}})->status, 400);
  EXPECT_EQ(c.post("/api/v1/render", {{"mesh", id}, {"elevation", "high"}})->status, 400);
  EXPECT_EQ(c.post("/api/v1/render", {{"mesh", id}, {"zoom", 2}})->status, 400);
  EXPECT_EQ(c.post("/api/v1/render", {{"mesh", std::string(64, 'f')}})->status, 404);
  const std::string img =
      c.asset(png_bytes(ImageBuffer{8, 8, 3, std::vector<uint8_t>(192, 200)}), "a.png");
  auto e = error_of(c.post("/api/v1/render", {{"mesh", img}}));
  EXPECT_NE(e["message"].get<std::string>().find("expected a mesh"), std::string::npos) << e;
  EXPECT_EQ(c.post_raw("/api/v1/render", "{\"mesh\": ", "application/json")->status, 400);
}

TEST_F(E2EServe, BadJobsAreRefusedBeforeAnythingIsQueued) {
  Client c(server_->port());
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const auto pics = hat_removal(load_mesh(kDemo), 128);
  const std::string view = c.asset(png_bytes(pics.edited), "edited.png");
  const std::string mask = c.asset(png_bytes(pics.mask), "mask.png");
  const std::string wide = c.asset(
      png_bytes(ImageBuffer{256, 128, 1, std::vector<uint8_t>(256 * 128, 255)}), "wide.png");
  const size_t before = json::parse(c.get("/api/v1/jobs")->body)["jobs"].size();
  const json inputs = {{"mesh", mesh}, {"edited_view", view}, {"mask", mask}};
  auto with_views = [&](const json& views) {
    json in = inputs;
    in["more_views"] = views;
    return in;
  };
  struct Bad {
    json body;
    int status;
    std::string names;  // what the message must name
  };
  const std::vector<Bad> bad = {
      {{{"kind", "sculpt"}, {"inputs", inputs}}, 400, "kind"},
      {{{"inputs", inputs}}, 400, "kind"},
      {{{"kind", "edit"}}, 400, "inputs"},
      {{{"kind", "edit"}, {"inputs", {{"mesh", mesh}, {"mask", mask}}}}, 400, "inputs.edited_view"},
      {{{"kind", "edit"}, {"inputs", {{"mesh", view}, {"edited_view", view}, {"mask", mask}}}},
       400,
       "inputs.mesh"},
      {{{"kind", "edit"},
        {"inputs", {{"mesh", mesh}, {"edited_view", view}, {"mask", std::string(64, '0')}}}},
       404,
       "inputs.mask"},
      {{{"kind", "edit"}, {"inputs", {{"mesh", mesh}, {"edited_view", view}, {"mask", "../../x"}}}},
       400,
       "inputs.mask"},
      {{{"kind", "edit"}, {"inputs", {{"mesh", mesh}, {"edited_view", view}, {"mask", wide}}}},
       422,
       "inputs.mask"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"azimuth", "north"}}}},
       400,
       "params.azimuth"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"elevation", 120}}}},
       400,
       "params.elevation"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"preset", "fast"}}}},
       400,
       "params.preset"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"seed", 1.5}}}}, 400, "params.seed"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"colour", true}}}},
       400,
       "params.colour"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"edit", {{"steps", 0}}}}}},
       400,
       "params.edit.steps"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"edit", {{"duplicate", 1.5}}}}}},
       400,
       "params.edit.duplicate"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"edit", {{"warp", 1}}}}}},
       400,
       "params.edit.warp"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"edit", {{"no-gating", 1}}}}}},
       400,
       "params.edit.no-gating"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"schedule", "quick"}}}},
       400,
       "params.schedule"},
      {{{"kind", "edit"}, {"inputs", with_views(view)}}, 400, "inputs.more_views"},
      {{{"kind", "edit"},
        {"inputs", with_views(json::array({{{"edited_view", view}, {"mask", mask}}}))},
        {"params", {{"scene", true}}}},
       400,
       "params.scene"},
      {{{"kind", "edit"}, {"inputs", inputs}, {"params", {{"scene_min_share", 0}}}},
       400,
       "params.scene_min_share"},
      {{{"kind", "edit"}, {"inputs", with_views(json::array({{{"edited_view", view}}}))}},
       400,
       "inputs.more_views[0].mask"},
      {{{"kind", "edit"},
        {"inputs", with_views(json::array({{{"edited_view", view}, {"mask", wide}}}))}},
       422,
       "inputs.more_views[0].mask"},
      {{{"kind", "edit"},
        {"inputs",
         with_views(json::array({{{"edited_view", view}, {"mask", mask}, {"elevation", 120}}}))}},
       400,
       "inputs.more_views[0].elevation"},
      {{{"kind", "edit"},
        {"inputs", with_views(json::array({{{"edited_view", view}, {"mask", mask}},
                                           {{"edited_view", mesh}, {"mask", mask}}}))}},
       400,
       "inputs.more_views[1].edited_view"},
      {{{"kind", "edit"},
        {"inputs",
         with_views(json::array({{{"edited_view", view}, {"mask", mask}, {"zoom", 2}}}))}},
       400,
       "inputs.more_views[0]"},
      {{{"kind", "generate"}, {"inputs", {{"image", mesh}}}}, 400, "inputs.image"},
      {{{"kind", "generate"}, {"inputs", {{"image", view}}}, {"params", {{"steps", 5000}}}},
       400,
       "params.steps"},
      {json::array({1, 2}), 400, "body"},
  };
  for (const auto& b : bad) {
    auto r = c.post("/api/v1/jobs", b.body);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, b.status) << b.body.dump() << " -> " << r->body;
    auto e = error_of(r);
    EXPECT_NE(e.value("message", "").find(b.names), std::string::npos)
        << e << " should name " << b.names;
  }
  EXPECT_EQ(c.post_raw("/api/v1/jobs", "{not json", "application/json")->status, 400);
  EXPECT_EQ(json::parse(c.get("/api/v1/jobs")->body)["jobs"].size(), before);
  EXPECT_EQ(c.get("/api/v1/jobs/12")->status, 400);
  EXPECT_EQ(c.get("/api/v1/jobs/999999999999")->status, 404);
  EXPECT_EQ(error_of(c.get("/api/v1/nothing-here"))["code"], 3);
}

TEST_F(E2EServe, NoRequestReachesOutsideTheDataFolder) {
  Client c(server_->port());
  // A job with files, to aim at its neighbours.
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const std::string id = json::parse(
      c.post("/api/v1/jobs", {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}})->body)["id"];
  const json done = c.wait_ended(id);
  ASSERT_EQ(done["state"], "done") << done;
  EXPECT_EQ(c.get("/api/v1/jobs/" + id + "/files/result.glb")->body.substr(0, 4), "glTF");
  for (const std::string& path : std::vector<std::string>{
           "/api/v1/jobs/" + id + "/files/job.json",
           "/api/v1/jobs/" + id + "/files/..%2Fstate.json",
           "/api/v1/jobs/" + id + "/files/.%2E%2F.%2E%2Fassets",
           "/api/v1/jobs/..%2F..%2Fetc/files/passwd", "/api/v1/assets/..%2F..%2F..%2Fetc%2Fpasswd",
           "/api/v1/assets/" + mesh + ".json", "/static/..%2F..%2F..%2Fetc%2Fpasswd",
           "/static/.gitignore", "/static/%2Fetc%2Fpasswd",
           "/vendor/three/build/..%2F..%2F..%2F..%2F..%2Fetc%2Fpasswd",
           "/vendor/three/package.json", "/static/../CMakeLists.txt", "/../../etc/passwd"}) {
    auto r = c.get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_GE(r->status, 400) << path << " -> " << r->status;
    EXPECT_LT(r->status, 500) << path;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << path;
  }
}

TEST_F(E2EServe, TheWholeEditUnderConcurrentClientsEqualsTheLibrarysEdit) {
  Client c(server_->port());
  const MeshBuffer mesh = load_mesh(kDemo);
  const auto pics = hat_removal(mesh, 256);
  const std::string mesh_id = c.asset(read_file(kDemo), "snowman.glb");
  const std::string view_id = c.asset(png_bytes(pics.edited), "edited.png");
  const std::string mask_id = c.asset(png_bytes(pics.mask), "mask.png");
  auto r = c.post("/api/v1/jobs",
                  {{"kind", "edit"},
                   {"inputs", {{"mesh", mesh_id}, {"edited_view", view_id}, {"mask", mask_id}}},
                   {"params", {{"seed", 7}, {"diagnostics", false}}}});
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string id = json::parse(r->body)["id"];

  // Events: progress with stage and step, then done.
  std::atomic<int> progress_events{0};
  std::string last_event;
  std::thread follower([&] {
    httplib::Client ev("127.0.0.1", server_->port());
    ev.set_read_timeout(900, 0);
    std::string buffer;
    ev.Get(("/api/v1/jobs/" + id + "/events").c_str(), [&](const char* data, size_t n) {
      buffer.append(data, n);
      size_t at;
      while ((at = buffer.find("\n\n")) != std::string::npos) {
        const std::string block = buffer.substr(0, at);
        buffer.erase(0, at + 2);
        if (block.rfind("event: progress", 0) == 0) {
          auto j = json::parse(block.substr(block.find("data: ") + 6));
          if (j["state"] == "running" && !j["stage"].get<std::string>().empty()) ++progress_events;
        }
        if (block.rfind("event: ", 0) == 0) last_event = block.substr(7, block.find('\n') - 7);
      }
      return true;
    });
  });

  // 8 clients x 50 requests (status, list, small render) while the edit runs.
  std::atomic<int> bad{0};
  std::vector<double> status_ms;
  std::mutex m;
  std::vector<std::thread> clients;
  for (int k = 0; k < 8; ++k)
    clients.emplace_back([&, k] {
      Client cc(server_->port());
      for (int i = 0; i < 50; ++i) {
        const int what = (i + k) % 3;
        const auto t0 = std::chrono::steady_clock::now();
        httplib::Result res = what == 0 ? cc.get("/api/v1/jobs/" + id)
                              : what == 1
                                  ? cc.get("/api/v1/jobs")
                                  : cc.post("/api/v1/render", {{"mesh", mesh_id}, {"size", 32}});
        const double ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count();
        const bool ok = res && res->status == 200 &&
                        (what == 2 ? res->body.substr(1, 3) == "PNG"
                                   : !json::parse(res->body, nullptr, false).is_discarded());
        if (!ok) ++bad;
        if (what == 0) {
          std::lock_guard<std::mutex> lock(m);
          status_ms.push_back(ms);
        }
      }
    });
  for (auto& t : clients) t.join();
  EXPECT_EQ(bad.load(), 0);
  std::sort(status_ms.begin(), status_ms.end());
  const bool still_running = c.job(id)["state"] == "running";
  std::printf(
      "GET /jobs/{id} under 8 clients x 50 requests%s: median %.2f ms, p99 %.2f ms (%zu "
      "requests)\n",
      still_running ? " (the edit still running)" : "", status_ms[status_ms.size() / 2],
      status_ms[status_ms.size() * 99 / 100], status_ms.size());

  const json done = c.wait_ended(id);
  follower.join();
  ASSERT_EQ(done["state"], "done") << done;
  EXPECT_GT(progress_events.load(), 5);
  EXPECT_EQ(last_event, "done");
  EXPECT_EQ(done["files"][0], "result.glb");
  EXPECT_EQ(done["command"].get<std::string>().rfind("vecset edit --model ", 0), 0u);
  const std::string result = c.get("/api/v1/jobs/" + id + "/files/result.glb")->body;
  auto report = json::parse(c.get("/api/v1/jobs/" + id + "/files/report.json")->body);
  EXPECT_TRUE(report.is_object());

  // The same edit through the library: the same bytes.
  const std::string dir = (stdfs::temp_directory_path() / "serve_lib_edit").string();
  stdfs::create_directories(dir);
  save_png(dir + "/edited.png", pics.edited);
  save_png(dir + "/mask.png", pics.mask);
  EditFiles f;
  f.mesh = kDemo;
  f.edited_view = dir + "/edited.png";
  f.mask = dir + "/mask.png";
  f.output = dir + "/result.glb";
  f.settings.seed = 7;
  Engine engine(EngineOptions{kModel, Device{}, Dtype::kAuto});  // the server's default
  engine.edit(f);
  EXPECT_EQ(read_file(f.output), result) << "the server's edit differs from the library's";
}

TEST_F(E2EServe, DiagnosticsBecomeFilesOfTheJob) {
  Client c(server_->port());
  const auto pics = hat_removal(load_mesh(kDemo), 128);
  const std::string id = json::parse(
      c.post("/api/v1/jobs", {{"kind", "edit"},
                              {"inputs",
                               {{"mesh", c.asset(read_file(kDemo), "snowman.glb")},
                                {"edited_view", c.asset(png_bytes(pics.edited), "edited.png")},
                                {"mask", c.asset(png_bytes(pics.mask), "mask.png")}}},
                              {"params", {{"diagnostics", true}, {"edit", {{"steps", 20}}}}}})
          ->body)["id"];
  const auto j = c.wait_ended(id);
  ASSERT_EQ(j["state"], "done") << j;
  for (const char* name : {"side_by_side.png", "tokens.png"}) {
    EXPECT_NE(std::find(j["files"].begin(), j["files"].end(), name), j["files"].end())
        << j["files"];
    auto r = c.get("/api/v1/jobs/" + id + "/files/" + name);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->get_header_value("Content-Type"), "image/png") << name;
  }
  EXPECT_NE(j["command"].get<std::string>().find(" --steps 20"), std::string::npos) << j["command"];
}

TEST_F(E2EServe, ASecondViewAndAScheduleRunInTheJobAndItsCommand) {
  Client c(server_->port());
  const auto mesh = load_mesh(kDemo);
  const auto first = hat_removal(mesh, 128), second = hat_removal(mesh, 96, 40);
  const std::string id =
      json::parse(c.post("/api/v1/jobs",
                         {{"kind", "edit"},
                          {"inputs",
                           {{"mesh", c.asset(read_file(kDemo), "snowman.glb")},
                            {"edited_view", c.asset(png_bytes(first.edited), "edited.png")},
                            {"mask", c.asset(png_bytes(first.mask), "mask.png")},
                            {"more_views",
                             {{{"azimuth", 0},
                               {"elevation", 0},
                               {"edited_view", c.asset(png_bytes(second.edited), "edited2.png")},
                               {"mask", c.asset(png_bytes(second.mask), "mask2.png")}}}}}},
                          {"params", {{"schedule", "faster"}}}})
                      ->body)["id"];
  const auto j = c.wait_ended(id);
  ASSERT_EQ(j["state"], "done") << j;
  const std::string command = j["command"];
  EXPECT_NE(command.find(" --schedule faster"), std::string::npos) << command;
  EXPECT_NE(command.find(" --view "), std::string::npos) << command;
  EXPECT_NE(command.find("0,0,"), std::string::npos) << command;
  const auto report = json::parse(c.get("/api/v1/jobs/" + id + "/files/report.json")->body);
  ASSERT_EQ(report.at("views").size(), 2u) << report;
  EXPECT_EQ(report["views"][1]["view"]["width"], 96);
  EXPECT_EQ(report["params"]["num_steps"], 15);  // the faster schedule
}

// A scene job: the snowman and a box side by side as two nodes, the box's top painted away in a
// view of the whole scene; only the box is edited.
TEST_F(E2EServe, ASceneJobEditsTheObjectUnderTheMaskOnly) {
  Client c(server_->port());
  MeshBuffer box;
  for (int i = 0; i < 8; ++i)
    box.positions.insert(box.positions.end(),
                         {i & 1 ? 0.3f : -0.3f, i & 2 ? 0.4f : -0.4f, i & 4 ? 0.3f : -0.3f});
  box.triangles = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
                   2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
  std::vector<SceneObject> objects(2);
  objects[0].name = "snowman";
  objects[0].mesh = load_mesh(kDemo);
  objects[0].matrix[12] = -0.6;
  objects[1].name = "box";
  objects[1].mesh = box;
  objects[1].matrix[12] = 0.6;
  const std::string scene_path = data_ + "/../scene_upload.glb";
  save_scene(scene_path, objects);
  RenderSettings rs;
  rs.camera.projection = Projection::kOrthographic;
  rs.camera.elevation_deg = 0;
  rs.camera.distance = 3;
  rs.camera.ortho_half = 1.2f;
  rs.size = 96;
  rs.pass = RenderPass::kView;
  const ImageBuffer view = render_view(load_mesh(scene_path), rs);
  ImageBuffer edited = view, mask{96, 96, 1, std::vector<uint8_t>(96 * 96, 0)};
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x) {
      const float wx = (x + 0.5f - 48.f) / 40.f, wy = (48.f - y - 0.5f) / 40.f;
      if (std::fabs(wx - 0.6f) < 0.35f && wy > 0.15f && wy < 0.45f) {
        mask.pixels[size_t(y) * 96 + x] = 255;
        for (int ch = 0; ch < edited.channels; ++ch)
          edited.pixels[(size_t(y) * 96 + x) * edited.channels + ch] = 255;
      }
    }
  const std::string id = json::parse(
      c.post("/api/v1/jobs", {{"kind", "edit"},
                              {"inputs",
                               {{"mesh", c.asset(read_file(scene_path), "scene.glb")},
                                {"edited_view", c.asset(png_bytes(edited), "edited.png")},
                                {"mask", c.asset(png_bytes(mask), "mask.png")}}},
                              {"params",
                               {{"scene", true},
                                {"projection", "orthographic"},
                                {"distance", 3},
                                {"ortho_half", 1.2},
                                {"schedule", "faster"}}}})
          ->body)["id"];
  const auto j = c.wait_ended(id);
  ASSERT_EQ(j["state"], "done") << j;
  const std::string command = j["command"];
  EXPECT_NE(command.find(" --scene --scene-min-share 0.05"), std::string::npos) << command;
  const auto report = json::parse(c.get("/api/v1/jobs/" + id + "/files/report.json")->body);
  EXPECT_EQ(report.at("edited"), json::array({"box"})) << report;
  EXPECT_EQ(report["objects"][0]["picked"], false);
  EXPECT_EQ(c.get("/api/v1/jobs/" + id + "/files/result.glb")->body.substr(0, 4), "glTF");
}

TEST_F(E2EServe, QueuedAndRunningJobsCanBeCancelled) {
  Client c(server_->port());
  const std::string img = c.asset(png_bytes(hat_removal(load_mesh(kDemo), 64).view), "view.png");
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const std::string a = json::parse(
      c.post("/api/v1/jobs",
             {{"kind", "generate"}, {"inputs", {{"image", img}}}, {"params", {{"steps", 200}}}})
          ->body)["id"];
  const std::string b = json::parse(
      c.post("/api/v1/jobs", {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}})->body)["id"];
  auto jb = c.job(b);
  EXPECT_EQ(jb["state"], "queued");
  EXPECT_TRUE(jb["queue_position"].is_number());
  auto cb = json::parse(c.cancel(b)->body);
  EXPECT_EQ(cb["state"], "cancelled");
  EXPECT_EQ(c.cancel(b)->status, 409);
  // The running one stops at its next step.
  for (int i = 0; i < 600 && c.job(a)["step"].get<int>() < 2; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(c.job(a)["state"], "running");
  EXPECT_TRUE(json::parse(c.cancel(a)->body)["cancel_requested"].get<bool>());
  const auto ja = c.wait_ended(a, 120);
  EXPECT_EQ(ja["state"], "cancelled") << ja;
  EXPECT_EQ(ja["error"]["code"], 8);
  EXPECT_TRUE(ja["files"].empty()) << ja["files"];
  EXPECT_FALSE(stdfs::exists(data_ + "/jobs/" + a + "/result.glb"));
}

TEST_F(E2EServe, AFailedJobLeavesTheServerServing) {
  Client c(server_->port());
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const auto pics = hat_removal(load_mesh(kDemo), 128);
  const std::string view = c.asset(png_bytes(pics.edited), "edited.png");
  // A mask that touches no part of the object: the job fails with the library's message.
  ImageBuffer corner{128, 128, 1, std::vector<uint8_t>(128 * 128, 0)};
  for (int i = 0; i < 6; ++i) corner.pixels[static_cast<size_t>(i)] = 255;
  const std::string mask = c.asset(png_bytes(corner), "corner.png");
  const std::string id = json::parse(
      c.post("/api/v1/jobs", {{"kind", "edit"},
                              {"inputs", {{"mesh", mesh}, {"edited_view", view}, {"mask", mask}}}})
          ->body)["id"];
  const auto j = c.wait_ended(id);
  EXPECT_EQ(j["state"], "failed");
  EXPECT_EQ(j["error"]["code"], 6) << j["error"];
  EXPECT_TRUE(j["files"].empty());
  EXPECT_EQ(json::parse(c.get("/api/v1/health")->body)["status"], "ok");
}

TEST(E2EServeRestart, TheJobListSurvivesARestart) {
  const std::string data = (stdfs::temp_directory_path() / "serve_restart").string();
  stdfs::remove_all(data);
  std::string mesh;
  {
    serve::Server s(options_for(data));
    s.start();
    Client c(s.port());
    mesh = c.asset(read_file(kDemo), "snowman.glb");
    const std::string id = json::parse(
        c.post("/api/v1/jobs", {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}})->body)["id"];
    ASSERT_EQ(c.wait_ended(id)["state"], "done");
  }
  // As a server that died would leave them: one job marked running, one still queued, one whose
  // records are unreadable.
  const json rt = {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}, {"params", {{"seed", 42}}}};
  auto write_job = [&](const std::string& id, const std::string& state,
                       const std::string& job_text) {
    stdfs::create_directories(data + "/jobs/" + id);
    std::ofstream(data + "/jobs/" + id + "/job.json") << job_text;
    std::ofstream(data + "/jobs/" + id + "/state.json")
        << json({{"state", state}, {"created", "2026-01-01T00:00:00Z"}}).dump();
  };
  write_job("000000000002", "running", rt.dump());
  write_job("000000000003", "queued", rt.dump());
  write_job("000000000004", "queued", "{truncated");
  serve::Server s(options_for(data));
  s.start();
  Client c(s.port());
  const auto listed = c.get("/api/v1/jobs");
  ASSERT_TRUE(listed);
  auto list = json::parse(listed->body)["jobs"];
  ASSERT_EQ(listed->status, 200) << listed->body;
  ASSERT_EQ(list.size(), 4u);
  EXPECT_EQ(list[0]["id"], "000000000004");  // newest first
  EXPECT_EQ(c.job("000000000001")["state"], "done");
  EXPECT_EQ(c.job("000000000001")["files"][0], "result.glb");
  const auto died = c.job("000000000002");
  EXPECT_EQ(died["state"], "failed");
  EXPECT_NE(died["error"]["message"].get<std::string>().find("stopped while the job ran"),
            std::string::npos);
  EXPECT_EQ(c.wait_ended("000000000003")["state"], "done");
  EXPECT_EQ(c.job("000000000004")["state"], "failed");
  // New jobs continue the numbering.
  const auto next = json::parse(c.post("/api/v1/jobs", rt)->body);
  EXPECT_EQ(next["id"], "000000000005");
}

TEST(E2EServeToken, EveryRequestNeedsTheTokenWhenOneIsSet) {
  const std::string data = (stdfs::temp_directory_path() / "serve_token").string();
  auto o = options_for(data);
  o.token = "s3cret-token";
  serve::Server s(o);
  s.start();
  Client c(s.port());
  for (const char* path : {"/api/v1/health", "/api/v1/jobs", "/", "/static/index.html"}) {
    auto r = c.get(path);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 401) << path;
  }
  EXPECT_EQ(error_of(c.get("/api/v1/health"))["code"], 2);
  EXPECT_EQ(c.get("/api/v1/health?token=wrong")->status, 401);
  EXPECT_EQ(c.get("/api/v1/health?token=s3cret-token")->status, 200);
  auto page = c.get("/?token=s3cret-token");
  EXPECT_NE(page->get_header_value("Set-Cookie").find("vecset_token=s3cret-token"),
            std::string::npos);
  c.headers_ = {{"Authorization", "Bearer s3cret-token"}};
  EXPECT_EQ(c.get("/api/v1/health")->status, 200);
  c.headers_ = {{"Cookie", "theme=dark; vecset_token=s3cret-token"}};
  EXPECT_EQ(c.get("/api/v1/jobs")->status, 200);
}

// ---------------------------------------------------------------------------------------------
// Safe to leave running: uploads never read the files they name, foreign pages and hosts are
// refused, a network bind needs a token, and the worker survives a state it cannot write.

const uint8_t kMarker[3] = {255, 0, 255};  // a colour no render of the test's meshes has

// A picture of the marker colour, outside the data folder, that hostile uploads name.
struct Outside {
  std::string folder, marker, fifo;
};
const Outside& outside() {
  static const Outside o = [] {
    Outside x;
    x.folder = (stdfs::temp_directory_path() / "serve_outside").string();
    stdfs::remove_all(x.folder);
    stdfs::create_directories(x.folder);
    ImageBuffer m{8, 8, 3, std::vector<uint8_t>(8 * 8 * 3)};
    for (size_t i = 0; i < m.pixels.size(); ++i) m.pixels[i] = kMarker[i % 3];
    x.marker = x.folder + "/marker.png";
    save_png(x.marker, m);
    x.fifo = x.folder + "/fifo";
    ::mkfifo(x.fifo.c_str(), 0600);
    // A material that would texture a mesh with the marker, were it read.
    std::ofstream(x.folder + "/evil.mtl") << "newmtl m\nKd 1 1 1\nmap_Kd " << x.marker << "\n";
    std::ofstream(x.folder + "/zero.mtl") << "newmtl m\nKd 1 1 1\nmap_Kd /dev/zero\n";
    return x;
  }();
  return o;
}

// "../" up to the root from `folder`, then `path` without its leading '/'.
std::string climbing(const std::string& folder, const std::string& path) {
  std::string up;
  for (auto p = stdfs::absolute(folder); p.has_relative_path(); p = p.parent_path()) up += "../";
  return up + path.substr(1);
}

// A quad facing the front camera, textured through material 'm' of `mtllib`.
std::string quad_obj(const std::string& mtllib) {
  return "mtllib " + mtllib +
         "\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
         "usemtl m\nf 1/1 2/2 3/3 4/4\n";
}

// The same quad as a GLB: its texture is `png` in the binary chunk when `image_uri` is empty,
// else the image at that URI; its geometry is in the binary chunk, or in `buffer_uri`.
std::string quad_glb(const std::string& png, const std::string& image_uri,
                     const std::string& buffer_uri = "") {
  std::string bin = vecset::testing::quad_geometry();
  const size_t geometry = bin.size();  // 92
  while (bin.size() % 4) bin += '\0';
  json image = {{"uri", image_uri}};
  if (image_uri.empty()) {
    image = {{"bufferView", 3}, {"mimeType", "image/png"}};
    bin += png;
    while (bin.size() % 4) bin += '\0';
  }
  json buffer = {{"byteLength", bin.size()}};
  if (!buffer_uri.empty()) buffer["uri"] = buffer_uri;
  json views = vecset::testing::quad_views();
  if (image_uri.empty())
    views.push_back(
        {{"buffer", 0}, {"byteOffset", (geometry + 3) / 4 * 4}, {"byteLength", png.size()}});
  const json doc = vecset::testing::quad_document(buffer, views, image);
  std::string text = doc.dump();
  while (text.size() % 4) text += ' ';
  auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  const bool with_bin = buffer_uri.empty();
  const size_t total = 12 + 8 + text.size() + (with_bin ? 8 + bin.size() : 0);
  std::string out = "glTF" + u32(2) + u32(static_cast<uint32_t>(total));
  out += u32(static_cast<uint32_t>(text.size())) + "JSON" + text;
  if (with_bin) out += u32(static_cast<uint32_t>(bin.size())) + std::string("BIN\0", 4) + bin;
  return out;
}

// Whether a rendered PNG has a pixel of the marker's hue (its shading may darken it).
bool shows_marker(const std::string& png_bytes_) {
  const std::string path =
      (stdfs::temp_directory_path() / ("serve_render_" + std::to_string(::getpid()) + ".png"))
          .string();
  std::ofstream(path, std::ios::binary) << png_bytes_;
  const ImageBuffer img = load_image(path);
  stdfs::remove(path);
  for (size_t i = 0; i + 2 < img.pixels.size(); i += static_cast<size_t>(img.channels)) {
    const int r = img.pixels[i], g = img.pixels[i + 1], b = img.pixels[i + 2];
    if (r > 60 && b > 60 && g * 3 < std::min(r, b)) return true;
  }
  return false;
}

long rss_kb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
  return 0;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

TEST_F(E2EServe, UploadsNeverReadTheFilesTheyNameAndNoRenderShowsThem) {
  const Outside& o = outside();
  Client c(server_->port());
  c.http_.set_read_timeout(10, 0);  // an upload that blocked would fail here, not hang the test
  const std::string png = read_file(o.marker);
  // The detector works: the marker embedded in the GLB shows in its render.
  const std::string own = c.asset(quad_glb(png, ""), "embedded.glb");
  auto r = c.post("/api/v1/render", {{"mesh", own}, {"size", 64}});
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  ASSERT_TRUE(shows_marker(r->body)) << "the embedded marker does not show: the check is blind";

  const std::string assets = data_ + "/assets";
  struct Case {
    std::string name, bytes, reference;
  };
  std::vector<Case> cases;
  for (const std::string& lib :
       {climbing(assets, o.folder + "/evil.mtl"), o.folder + "/evil.mtl",
        std::string("../../../../../../../../") + o.folder.substr(1) + "/evil.mtl",
        o.folder + "/zero.mtl", std::string("/dev/zero"), std::string("/dev/stdin"), o.fifo,
        std::string("/etc/passwd")})
    cases.push_back({"mtllib " + lib, quad_obj(lib), lib});
  for (const std::string& uri :
       {o.marker, climbing(assets, o.marker), std::string("/dev/zero"), std::string("/dev/stdin"),
        o.fifo, std::string("/etc/passwd"), std::string("%2e%2e/%2e%2e/") + o.marker.substr(1)})
    cases.push_back({"image uri " + uri, quad_glb("", uri), uri});
  // Twice: the second time the files are known (200) and the server's memory has settled (the
  // first requests of its HTTP threads grow their allocator arenas).
  long rss_first = rss_kb(), rss_second = 0;
  double slowest_upload = 0, slowest_render = 0;
  for (int pass = 0; pass < 2; ++pass) {
    if (pass == 1) rss_second = rss_kb();
    for (const auto& k : cases) {
      const auto t0 = std::chrono::steady_clock::now();
      auto up = c.upload(k.bytes, k.name.substr(0, 5) == "mtlli" ? "quad.obj" : "quad.glb");
      const double took = seconds_since(t0);
      slowest_upload = std::max(slowest_upload, took);
      ASSERT_TRUE(up) << k.name << ": no answer";
      EXPECT_LT(took, 1.0) << k.name;
      ASSERT_TRUE(up->status == 201 || up->status == 200) << k.name << ": " << up->body;
      const json info = json::parse(up->body);
      EXPECT_EQ(info["kind"], "mesh");
      EXPECT_FALSE(info["textured"].get<bool>()) << k.name;
      const auto& ignored = info["external_references_ignored"];
      const std::string named = k.name.rfind("image", 0) == 0 && k.reference.rfind("%2e", 0) == 0
                                    ? "../../" + o.marker.substr(1)  // the URI as decoded
                                    : k.reference;
      EXPECT_NE(std::find(ignored.begin(), ignored.end(), named), ignored.end())
          << k.name << ": " << info;
      EXPECT_EQ(json::parse(c.get("/api/v1/assets/" + info["id"].get<std::string>() + "/info")
                                ->body)["external_references_ignored"],
                ignored);
      for (const json& view : {json{{"azimuth", 0}}, json{{"azimuth", 180}}}) {
        json body = view;
        body["mesh"] = info["id"];
        body["size"] = 64;
        const auto t1 = std::chrono::steady_clock::now();
        auto rendered = c.post("/api/v1/render", body);
        ASSERT_TRUE(rendered) << k.name;
        slowest_render = std::max(slowest_render, seconds_since(t1));
        EXPECT_LT(seconds_since(t1), 1.0) << k.name;
        ASSERT_EQ(rendered->status, 200) << k.name << ": " << rendered->body;
        EXPECT_FALSE(shows_marker(rendered->body)) << k.name << " shows the picture outside";
      }
    }
  }
  // Nothing was read: /dev/zero read even for a second would be gigabytes. (The process holds
  // the suite's other servers and jobs too, so its size moves by tens of MiB on its own.)
  const long rss_end = rss_kb();
  std::printf(
      "%zu hostile uploads, twice: slowest answer %.3f s, slowest render %.3f s; test process "
      "VmRSS %.1f MiB before, %.1f after the first pass, %.1f after the second\n",
      cases.size(), slowest_upload, slowest_render, rss_first / 1024.0, rss_second / 1024.0,
      rss_end / 1024.0);
  EXPECT_LT(rss_end - rss_second, 256l << 10) << "kB over the second pass";
  // Geometry in a file of its own: refused (it cannot be read without it), at once.
  for (const std::string& uri : {std::string("/dev/zero"), o.fifo, std::string("quad.bin")}) {
    const auto t0 = std::chrono::steady_clock::now();
    auto up = c.upload(quad_glb(png, "", uri), "external.glb");
    ASSERT_TRUE(up) << uri;
    EXPECT_LT(seconds_since(t0), 1.0) << uri;
    EXPECT_EQ(up->status, 422) << uri << ": " << up->body;
    EXPECT_NE(error_of(up)["message"].get<std::string>().find(uri), std::string::npos) << up->body;
  }
  for (const auto& e : stdfs::directory_iterator(assets))
    EXPECT_EQ(e.path().filename().string().find("incoming-"), std::string::npos) << e.path();
  EXPECT_EQ(c.get("/api/v1/health")->status, 200);
}

TEST_F(E2EServe, ForeignOriginsAndHostsAreRefusedAndThePagesOwnIsNot) {
  Client c(server_->port());
  const std::string port = std::to_string(server_->port());
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const std::string png = png_bytes(ImageBuffer{4, 4, 3, std::vector<uint8_t>(48, 9)});
  const json job = {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}};
  const json render = {{"mesh", mesh}, {"size", 32}};
  // Each request, sent with the headers `h`: its status.
  auto statuses = [&](const httplib::Headers& h, std::string* message) {
    c.headers_ = h;
    std::vector<int> out;
    std::vector<httplib::Result> rs;
    rs.push_back(c.upload(png, "p.png"));
    rs.push_back(c.post("/api/v1/render", render));
    rs.push_back(c.get("/api/v1/jobs"));
    rs.push_back(c.get("/api/v1/assets/" + mesh));
    rs.push_back(c.get("/api/v1/health"));
    rs.push_back(c.get("/"));
    rs.push_back(c.post("/api/v1/jobs", job));  // last: it queues a job when accepted
    for (auto& r : rs) {
      out.push_back(r ? r->status : -1);
      if (r && r->status == 403 && message) *message = error_of(r)["message"];
    }
    if (rs.back() && rs.back()->status == 202) {  // cancelled again (with the same headers)
      const std::string id = json::parse(rs.back()->body)["id"];
      EXPECT_EQ(c.cancel(id)->status, 200);
    }
    c.headers_ = {};
    return out;
  };
  const std::vector<int> refused(7, 403);
  for (const std::string& origin :
       {std::string("http://evil.example"), "http://evil.example:" + port, std::string("null"),
        std::string("http://127.0.0.1:1"), "https://127.0.0.1:" + port,
        "http://127.0.0.1.evil.example:" + port}) {
    std::string message;
    EXPECT_EQ(statuses({{"Origin", origin}}, &message), refused) << origin;
    EXPECT_EQ(message.rfind("Origin: '", 0), 0u) << message;
  }
  for (const std::string& host :
       {std::string("evil.example"), "evil.example:" + port, std::string("127.0.0.1:x"),
        std::string("10.1.2.3:") + port, std::string("[::1"), std::string("")}) {
    std::string message;
    EXPECT_EQ(statuses({{"Host", host}}, &message), refused) << "Host: " << host;
    EXPECT_EQ(message.rfind("Host: '", 0), 0u) << message;
  }
  // The page's own origin, and the loopback names with or without the port.
  const std::vector<int> accepted = {201, 200, 200, 200, 200, 200, 202};
  for (const httplib::Headers& h : std::vector<httplib::Headers>{
           {{"Origin", "http://127.0.0.1:" + port}},
           {{"Origin", "http://localhost:" + port}},
           {{"Host", "localhost:" + port}},
           {{"Host", "127.0.0.1"}},
           {{"Host", "[::1]:" + port}, {"Origin", "http://[::1]:" + port}}}) {
    auto got = statuses(h, nullptr);
    got[0] = got[0] == 200 ? 201 : got[0];  // the picture is known after the first upload
    EXPECT_EQ(got, accepted) << h.begin()->first << ": " << h.begin()->second;
  }
}

TEST_F(E2EServe, AJsonBodyThatDoesNotSayItIsJsonIsRefused) {
  Client c(server_->port());
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const std::string body = json{{"mesh", mesh}}.dump();
  for (const char* path : {"/api/v1/render", "/api/v1/jobs"})
    for (const char* type : {"text/plain", "application/x-www-form-urlencoded", "", "text/json"}) {
      auto r = c.post_raw(path, body, type);
      ASSERT_TRUE(r);
      EXPECT_EQ(r->status, 415) << path << " " << type;
      EXPECT_EQ(error_of(r)["message"].get<std::string>().rfind("Content-Type: expected "
                                                                "application/json",
                                                                0),
                0u)
          << r->body;
    }
  EXPECT_EQ(c.post_raw("/api/v1/render", json{{"mesh", mesh}, {"size", 16}}.dump(),
                       "application/json; charset=utf-8")
                ->status,
            200);
  EXPECT_TRUE(json::parse(c.get("/api/v1/jobs")->body)["jobs"].is_array());
}

TEST(E2EServeAllowHost, ANameGivenByAllowHostIsAcceptedInHostAndOrigin) {
  auto o = options_for((stdfs::temp_directory_path() / "serve_allow_host").string());
  o.allow_hosts = {"Vecset.Lan"};
  serve::Server s(o);
  s.start();
  Client c(s.port());
  const std::string port = std::to_string(s.port());
  c.headers_ = {{"Host", "vecset.lan:" + port}, {"Origin", "http://vecset.lan:" + port}};
  EXPECT_EQ(c.get("/api/v1/health")->status, 200);
  c.headers_ = {{"Host", "other.lan:" + port}};
  EXPECT_EQ(c.get("/api/v1/health")->status, 403);
  o.allow_hosts = {"vecset.lan:8080"};
  EXPECT_THROW(serve::Server bad(o), Error);  // a port does not belong there
}

// The vecset program beside this test program (build/vecset), or empty.
std::string vecset_program() {
  std::error_code ec;
  const auto self = stdfs::read_symlink("/proc/self/exe", ec);
  const auto p = self.parent_path().parent_path() / "vecset";
  return !ec && stdfs::exists(p) ? p.string() : "";
}

TEST(E2EServeBind, ANetworkAddressWithoutATokenRefusesToStart) {
  auto o = options_for((stdfs::temp_directory_path() / "serve_bind").string());
  o.host = "0.0.0.0";
  try {
    serve::Server s(o);
    ADD_FAILURE() << "a server on 0.0.0.0 without a token was made";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kUsage);
    const std::string m = e.what();
    EXPECT_NE(m.find("--token"), std::string::npos) << m;
    EXPECT_NE(m.find("--no-token"), std::string::npos) << m;
  }
  o.token = "t";
  EXPECT_NO_THROW(serve::Server s(o));  // made, not started: nothing listens beyond 127.0.0.1
  o.token.clear();
  o.no_token = true;
  EXPECT_NO_THROW(serve::Server s(o));
  // The program: a non-zero exit with the message, before anything is loaded or bound.
  const std::string program = vecset_program();
  if (program.empty()) GTEST_SKIP() << "no vecset program beside the test program";
  const std::string log = (stdfs::temp_directory_path() / "serve_bind.log").string();
  const std::string cmd = "env -u VECSET_TOKEN " + program + " serve --model " + kModel +
                          " --host 0.0.0.0 --port 0 --data " +
                          (stdfs::temp_directory_path() / "serve_bind").string() + " > " + log +
                          " 2>&1";
  const auto t0 = std::chrono::steady_clock::now();
  const int status = std::system(("timeout 60 " + cmd).c_str());
  EXPECT_LT(seconds_since(t0), 60.0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2);
  const std::string out = read_file(log);
  EXPECT_NE(out.find("--host 0.0.0.0 serves other machines"), std::string::npos) << out;
  EXPECT_EQ(out.find("vecset serve: http://"), std::string::npos) << out;
}

// A port that a server listens on is refused to a second one (no SO_REUSEPORT: the kernel would
// share the connections between the two), and is taken again at once when the first has stopped.
TEST(E2EServeBind, ASecondServerOnTheSamePortIsRefusedAndThePortIsFreeAfterAStop) {
  auto first = std::make_unique<serve::Server>(
      options_for((stdfs::temp_directory_path() / "serve_port_a").string()));
  first->start();
  const int port = first->port();
  ASSERT_GT(port, 0);
  {
    Client c(port);  // a connection, so that the port has one in TIME_WAIT after the stop
    EXPECT_TRUE(c.get("/api/v1/health"));
  }
  auto o = options_for((stdfs::temp_directory_path() / "serve_port_b").string());
  o.port = port;
  try {
    serve::Server second(o);
    second.start();
    ADD_FAILURE() << "a second server started on port " << port;
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kUsage);
    EXPECT_NE(std::string(e.what()).find("in use"), std::string::npos) << e.what();
  }
  first.reset();
  serve::Server third(o);
  EXPECT_NO_THROW(third.start());
  EXPECT_EQ(third.port(), port);
  Client c(port);
  EXPECT_TRUE(c.get("/api/v1/health"));
}

// A generate job of `steps` steps on a picture of the demo.
json long_job(Client& c, int steps) {
  const std::string img = c.asset(png_bytes(hat_removal(load_mesh(kDemo), 64).view), "view.png");
  return {{"kind", "generate"}, {"inputs", {{"image", img}}}, {"params", {{"steps", steps}}}};
}

std::string submit(Client& c, const json& job) {
  auto r = c.post("/api/v1/jobs", job);
  EXPECT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
  return r ? json::parse(r->body).value("id", "") : "";
}

void wait_running(Client& c, const std::string& id) {
  for (int i = 0; i < 600 && c.job(id)["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
}

TEST(E2EServeStop, AStreamOfAJobThatHasNotEndedSaysStoppedNotDone) {
  serve::Server s(options_for((stdfs::temp_directory_path() / "serve_stop").string()));
  s.start();
  Client c(s.port());
  const json job = long_job(c, 500);
  const std::string running = submit(c, job), queued = submit(c, job);
  wait_running(c, running);
  ASSERT_EQ(c.job(running)["state"], "running");
  std::string streams[2];
  std::vector<std::thread> readers;
  for (int k = 0; k < 2; ++k)
    readers.emplace_back([&, k] {
      httplib::Client h("127.0.0.1", s.port());
      h.set_read_timeout(30, 0);
      h.Get(("/api/v1/jobs/" + (k == 0 ? running : queued) + "/events").c_str(),
            [&](const char* data, size_t n) {
              streams[k].append(data, n);
              return streams[k].size() < (1u << 20);
            });
    });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const auto t0 = std::chrono::steady_clock::now();
  s.stop();
  for (auto& t : readers) t.join();
  EXPECT_LT(seconds_since(t0), 30.0);
  // The queued job cannot have ended; the running one is cancelled by the stop, and either ends
  // first (done, cancelled) or not (stopped); never done while it still runs.
  EXPECT_NE(streams[1].find("event: stopped"), std::string::npos) << streams[1];
  EXPECT_EQ(streams[1].find("event: done"), std::string::npos) << streams[1];
  for (const std::string& text : streams) {
    const size_t done = text.find("event: done\ndata: ");
    if (done == std::string::npos) continue;
    const std::string line = text.substr(done + 18, text.find('\n', done + 18) - done - 18);
    EXPECT_NE(json::parse(line)["state"], "running") << line;
  }
}

TEST(E2EServeDiskFaults, AStateThatCannotBeWrittenFailsItsJobAndTheServerGoesOn) {
  const std::string data = (stdfs::temp_directory_path() / "serve_state_fault").string();
  stdfs::remove_all(data);
  serve::Server s(options_for(data));
  s.start();
  Client c(s.port());
  const json job = long_job(c, 500);
  const std::string a = submit(c, job), b = submit(c, job);
  wait_running(c, a);
  // b's state.json becomes a folder that is not empty: writing it (rename over it) fails, as on
  // a full disk, when the worker takes b.
  const std::string state = data + "/jobs/" + b + "/state.json";
  stdfs::remove(state);
  stdfs::create_directories(state + "/x");
  c.cancel(a);
  const json jb = c.wait_ended(b, 120);
  EXPECT_EQ(jb["state"], "failed") << jb;
  const std::string why = jb["error"]["message"];
  EXPECT_NE(why.find("cannot record the job's state"), std::string::npos) << why;
  EXPECT_NE(why.find("state.json: Is a directory"), std::string::npos) << why;  // the reason
  // The server goes on: it answers, and the next job runs to its end.
  EXPECT_EQ(c.get("/api/v1/health")->status, 200);
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const std::string next = submit(c, {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}});
  EXPECT_EQ(c.wait_ended(next, 300)["state"], "done");
}

TEST(UnitServe, MeshSlotsAreACountingSemaphoreThatGivesUpAfterItsTimeout) {
  serve::Slots slots(2);
  EXPECT_TRUE(slots.acquire(std::chrono::milliseconds(0)));
  EXPECT_TRUE(slots.acquire(std::chrono::milliseconds(0)));
  EXPECT_EQ(slots.available(), 0);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(slots.acquire(std::chrono::milliseconds(50)));
  EXPECT_GE(seconds_since(t0), 0.045);
  // A release wakes one waiter (bounded: the waiter gives up after 30 s).
  std::thread releaser([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    slots.release();
  });
  EXPECT_TRUE(slots.acquire(std::chrono::seconds(30)));
  releaser.join();
  slots.release();
  slots.release();
  EXPECT_EQ(slots.available(), 2);
}

TEST(UnitServe, AMeshHoldsItsSlotUntilTheRequestLetsGoOfIt) {
  const std::string folder = (stdfs::temp_directory_path() / "serve_mesh_slots").string();
  stdfs::remove_all(folder);
  serve::AssetStore store(folder, 1, std::chrono::milliseconds(100));
  const std::string id = store.add(read_file(kDemo), "snowman.glb").first["id"];
  auto held = store.mesh(id, "mesh");
  ASSERT_TRUE(held && !held->empty());
  // The one slot is held (the mesh is cached: a hit needs a slot too).
  try {
    store.mesh(id, "mesh");
    ADD_FAILURE() << "a second mesh was given while the only slot was held";
  } catch (const serve::HttpError& e) {
    EXPECT_EQ(e.status(), 503);
    EXPECT_NE(std::string(e.what()).find("mesh: the server is busy"), std::string::npos)
        << e.what();
  }
  held.reset();
  EXPECT_TRUE(store.mesh(id, "mesh"));
}

TEST(E2EServeRemove, AnEndedJobIsRemovedWithItsFolderAndAQueuedOrRunningOneIsNot) {
  const std::string data = (stdfs::temp_directory_path() / "serve_remove").string();
  stdfs::remove_all(data);
  serve::Server s(options_for(data));
  s.start();
  Client c(s.port());
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const std::string done = submit(c, {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}});
  ASSERT_EQ(c.wait_ended(done, 300)["state"], "done");
  ASSERT_TRUE(stdfs::exists(data + "/jobs/" + done + "/result.glb"));
  const json job = long_job(c, 500);
  const std::string running = submit(c, job), queued = submit(c, job);
  wait_running(c, running);
  ASSERT_EQ(c.job(running)["state"], "running");
  for (const std::string& id : {running, queued}) {
    auto r = c.del("/api/v1/jobs/" + id);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 409) << r->body;
    EXPECT_NE(error_of(r)["message"].get<std::string>().find("job " + id + " is "),
              std::string::npos)
        << r->body;
    EXPECT_TRUE(stdfs::exists(data + "/jobs/" + id + "/job.json"));
    EXPECT_EQ(c.get("/api/v1/jobs/" + id)->status, 200);
  }
  auto r = c.del("/api/v1/jobs/" + done);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(json::parse(r->body)["id"], done);
  EXPECT_FALSE(stdfs::exists(data + "/jobs/" + done));
  EXPECT_EQ(c.get("/api/v1/jobs/" + done)->status, 404);
  EXPECT_EQ(c.get("/api/v1/jobs/" + done + "/files/result.glb")->status, 404);
  EXPECT_EQ(c.del("/api/v1/jobs/" + done)->status, 404);
  EXPECT_EQ(c.del("/api/v1/jobs/999999999999")->status, 404);
  EXPECT_EQ(c.del("/api/v1/jobs/abc")->status, 400);
  // A full queue (4 waiting) is a 503 that says when to ask again.
  std::vector<std::string> more;
  for (int i = 0; i < 4; ++i) {
    auto q = c.post("/api/v1/jobs", job);
    ASSERT_TRUE(q);
    if (q->status == 202) {
      more.push_back(json::parse(q->body)["id"]);
      continue;
    }
    EXPECT_EQ(q->status, 503) << q->body;
    EXPECT_EQ(q->get_header_value("Retry-After"), "5");
    break;
  }
  EXPECT_EQ(more.size(), 3u);
  for (const auto& id : more) EXPECT_EQ(c.cancel(id)->status, 200);
  for (const auto& id : more) EXPECT_EQ(c.del("/api/v1/jobs/" + id)->status, 200);
  // Cancelled, they can go too; then jobs/ is empty.
  EXPECT_EQ(c.cancel(queued)->status, 200);
  EXPECT_EQ(c.cancel(running)->status, 200);
  ASSERT_EQ(c.wait_ended(running, 120)["state"], "cancelled");
  for (const std::string& id : {running, queued})
    EXPECT_EQ(c.del("/api/v1/jobs/" + id)->status, 200);
  EXPECT_TRUE(stdfs::is_empty(data + "/jobs"));
  EXPECT_TRUE(json::parse(c.get("/api/v1/jobs")->body)["jobs"].empty());
}

// A finished job as a server leaves it: its records and a result of `bytes` bytes.
void write_done_job(const std::string& data, const std::string& id, size_t bytes) {
  const std::string folder = data + "/jobs/" + id;
  stdfs::create_directories(folder);
  std::ofstream(folder + "/job.json") << json({{"kind", "roundtrip"}, {"inputs", json::object()}});
  std::ofstream(folder + "/state.json")
      << json({{"state", "done"}, {"created", "2026-01-01T00:00:00Z"}}).dump();
  std::ofstream(folder + "/result.glb", std::ios::binary) << std::string(bytes, 'x');
}

TEST(E2EServePages, PagesOfTwoVisitEveryJobOnceNewestFirst) {
  const std::string data = (stdfs::temp_directory_path() / "serve_pages").string();
  stdfs::remove_all(data);
  for (int i = 1; i <= 7; ++i) write_done_job(data, "00000000000" + std::to_string(i), 10);
  serve::Server s(options_for(data));
  s.start();
  Client c(s.port());
  auto page = [&](const std::string& query) {
    auto r = c.get("/api/v1/jobs" + query);
    EXPECT_TRUE(r && r->status == 200) << (r ? r->body : "no answer");
    return r ? json::parse(r->body) : json();
  };
  std::vector<std::string> seen;
  std::string after;
  int pages = 0;
  for (; pages < 10; ++pages) {  // 4 pages of 2
    const json p = page("?limit=2" + (after.empty() ? "" : "&after=" + after));
    EXPECT_LE(p["jobs"].size(), 2u);
    for (const auto& j : p["jobs"]) seen.push_back(j["id"]);
    if (p["next"].is_null()) break;
    after = p["next"];
    EXPECT_EQ(after, seen.back());
  }
  EXPECT_EQ(pages, 3);
  EXPECT_EQ(seen, std::vector<std::string>({"000000000007", "000000000006", "000000000005",
                                            "000000000004", "000000000003", "000000000002",
                                            "000000000001"}));
  // The default page holds them all; a removed `after` still marks the place.
  const json all = page("");
  EXPECT_EQ(all["jobs"].size(), 7u);
  EXPECT_TRUE(all["next"].is_null());
  EXPECT_EQ(c.del("/api/v1/jobs/000000000005")->status, 200);
  const json rest = page("?limit=2&after=000000000005");
  ASSERT_EQ(rest["jobs"].size(), 2u);
  EXPECT_EQ(rest["jobs"][0]["id"], "000000000004");
  EXPECT_EQ(rest["next"], "000000000003");
  EXPECT_TRUE(page("?after=000000000001")["jobs"].empty());
  // Bad parameters are named.
  for (const std::string& q :
       {std::string("?limit=0"), std::string("?limit=501"), std::string("?limit=x"),
        std::string("?limit=-1"), std::string("?limit=")}) {
    auto r = c.get("/api/v1/jobs" + q);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << q;
    EXPECT_EQ(error_of(r)["message"].get<std::string>().rfind("limit: ", 0), 0u) << r->body;
  }
  for (const std::string& q :
       {std::string("?after=abc"), std::string("?after=1234567890123"), std::string("?after=")}) {
    auto r = c.get("/api/v1/jobs" + q);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << q;
    EXPECT_EQ(error_of(r)["message"].get<std::string>().rfind("after: ", 0), 0u) << r->body;
  }
  EXPECT_EQ(page("?limit=500")["jobs"].size(), 6u);
}

// A PNG of noise (it does not compress): about w * h * 3 bytes.
std::string noise_png(int w, int h, uint32_t seed) {
  ImageBuffer img{w, h, 3, std::vector<uint8_t>(static_cast<size_t>(w) * h * 3)};
  for (auto& p : img.pixels) {
    seed = seed * 1664525u + 1013904223u;
    p = static_cast<uint8_t>(seed >> 24);
  }
  return png_bytes(img);
}

int64_t data_bytes(const std::string& data) {
  int64_t n = 0;
  for (const auto& e : stdfs::recursive_directory_iterator(data))
    if (e.is_regular_file()) n += static_cast<int64_t>(e.file_size());
  return n;
}

TEST(E2EServeQuota, TheOldestEndedJobGoesFirstAndNoQueuedOrRunningJobsInputs) {
  const std::string data = (stdfs::temp_directory_path() / "serve_quota").string();
  stdfs::remove_all(data);
  std::string img_run, img_queued;
  {
    serve::Server s(options_for(data));  // the demo and the two jobs' inputs stored
    s.start();
    Client c(s.port());
    img_run = c.asset(noise_png(64, 64, 1), "run.png");
    img_queued = c.asset(noise_png(64, 64, 2), "queued.png");
  }
  write_done_job(data, "000000000001", 80000);
  write_done_job(data, "000000000002", 40000);
  const int64_t base = data_bytes(data);
  serve::ServeOptions o = options_for(data);
  o.max_data_bytes = base + 140000;
  serve::Server s(o);
  s.start();
  Client c(s.port());
  auto generate = [](const std::string& img) {
    return json{{"kind", "generate"}, {"inputs", {{"image", img}}}, {"params", {{"steps", 500}}}};
  };
  const std::string running = submit(c, generate(img_run)),
                    queued = submit(c, generate(img_queued));
  wait_running(c, running);
  ASSERT_EQ(c.job(running)["state"], "running");
  auto exists = [&](const std::string& asset) {
    return c.get("/api/v1/assets/" + asset + "/info")->status == 200;
  };
  // Each about 100 KB: the 1st fits; the 2nd removes the oldest job (80 KB) and that is enough;
  // the 3rd removes the other job, then the oldest asset no job names (the 1st upload).
  std::vector<std::string> up;
  up.push_back(c.asset(noise_png(184, 184, 11), "1.png"));
  EXPECT_EQ(c.get("/api/v1/jobs/000000000001")->status, 200);
  up.push_back(c.asset(noise_png(184, 184, 12), "2.png"));
  EXPECT_EQ(c.get("/api/v1/jobs/000000000001")->status, 404);
  EXPECT_FALSE(stdfs::exists(data + "/jobs/000000000001"));
  EXPECT_EQ(c.get("/api/v1/jobs/000000000002")->status, 200);
  EXPECT_TRUE(exists(up[0]));
  up.push_back(c.asset(noise_png(184, 184, 13), "3.png"));
  EXPECT_EQ(c.get("/api/v1/jobs/000000000002")->status, 404);
  EXPECT_FALSE(exists(up[0]));
  EXPECT_TRUE(exists(up[1]));
  EXPECT_TRUE(exists(up[2]));
  EXPECT_LE(data_bytes(data), o.max_data_bytes);
  // The queued and running jobs, their inputs and the demo stay.
  EXPECT_TRUE(exists(img_run));
  EXPECT_TRUE(exists(img_queued));
  EXPECT_TRUE(exists(serve::sha256_hex(read_file(kDemo))));
  EXPECT_EQ(c.job(running)["state"], "running");
  EXPECT_EQ(c.job(queued)["state"], "queued");
  EXPECT_TRUE(stdfs::exists(data + "/jobs/" + queued + "/job.json"));
  // A file larger than the whole quota is refused, naming it; nothing is removed for it.
  auto r = c.upload(noise_png(700, 700, 14), "big.png");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 507) << r->body;
  EXPECT_NE(error_of(r)["message"].get<std::string>().find("--max-data-gb"), std::string::npos)
      << r->body;
  EXPECT_TRUE(exists(up[1]));
  // Once the jobs end, they are ended jobs like any other.
  c.cancel(queued);
  c.cancel(running);
  EXPECT_EQ(c.wait_ended(running, 120)["state"], "cancelled");
}

// --- Jobs read stored meshes as their uploads were read ------------------------------------------

// A material library that is an OBJ too (its v and f lines make it one to the upload's checks; a
// material reader skips them): material 'm', textured by `texture`.
std::string obj_and_material_library(const std::string& texture) {
  return "newmtl m\nKd 1 1 1\nmap_Kd " + texture + "\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
}

// Whether a mesh carries the marker colour, in its texture or its vertex colours.
bool carries_marker(const MeshBuffer& m) {
  const auto& t = m.texture.pixels;
  const size_t ch = static_cast<size_t>(std::max(1, m.texture.channels));
  for (size_t i = 0; ch >= 3 && i + 2 < t.size(); i += ch)
    if (t[i] > 200 && t[i + 1] < 60 && t[i + 2] > 200) return true;
  for (size_t i = 0; i + 2 < m.colors.size(); i += 3)
    if (m.colors[i] > 0.5f && m.colors[i + 1] < 0.25f && m.colors[i + 2] > 0.5f) return true;
  return false;
}

// The three assets of a mesh that names another asset: the marker picture B, an OBJ M that is
// also a material library textured by B, and a quad A whose mtllib is M. Read where it is
// stored, with the files it names (as the library's file jobs read their inputs), A would be
// textured by B; as its upload was read, it is not.
struct NamingAssets {
  std::string picture, library, quad;
};
NamingAssets naming_assets(
    const std::function<std::string(const std::string&, const std::string&)>& add) {
  ImageBuffer marker{8, 8, 3, std::vector<uint8_t>(8 * 8 * 3)};
  for (size_t i = 0; i < marker.pixels.size(); ++i) marker.pixels[i] = kMarker[i % 3];
  NamingAssets a;
  a.picture = add(png_bytes(marker), "marker.png");
  a.library = add(obj_and_material_library(a.picture + ".png"), "library.obj");
  a.quad = add(quad_obj(a.library + ".obj"), "quad.obj");
  return a;
}

TEST(UnitServe, AJobGetsAStoredMeshAloneSoThatTheFilesItNamesAreNotRead) {
  const std::string folder = (stdfs::temp_directory_path() / "serve_job_inputs").string();
  stdfs::remove_all(folder);
  serve::AssetStore store(folder);
  std::map<std::string, json> infos;
  const NamingAssets a = naming_assets([&](const std::string& bytes, const std::string& name) {
    const json info = store.add(bytes, name).first;
    infos[info["id"]] = info;
    return info["id"].get<std::string>();
  });
  const json& quad = infos[a.quad];
  ASSERT_EQ(quad["kind"], "mesh") << quad;
  EXPECT_FALSE(quad["textured"].get<bool>());
  EXPECT_FALSE(quad["toy_world"].get<bool>());
  EXPECT_EQ(quad["external_references_ignored"], json::array({a.library + ".obj"}));
  // The check is not blind: read where it is stored, with what it names, A shows B.
  ASSERT_TRUE(carries_marker(load_mesh(store.path(a.quad), "quad")))
      << "the stored quad does not show the marker through the library it names";
  std::string alone_folder;
  {
    const auto in = store.job_input(a.quad, "inputs.mesh");
    ASSERT_FALSE(in.folder.empty());
    alone_folder = in.folder;
    EXPECT_NE(in.path, store.path(a.quad));
    EXPECT_EQ(read_file(in.path), read_file(store.path(a.quad)));
    std::vector<std::string> names;
    for (const auto& e : stdfs::directory_iterator(in.folder))
      names.push_back(e.path().filename().string());
    EXPECT_EQ(names, std::vector<std::string>({a.quad + ".obj"}));
    const MeshBuffer m = load_mesh(in.path, "quad");  // as the library's jobs read
    EXPECT_EQ(m.triangle_count(), 2u);
    EXPECT_FALSE(carries_marker(m));
    EXPECT_TRUE(m.texture.pixels.empty());
  }
  EXPECT_FALSE(stdfs::exists(alone_folder)) << "the job's copy outlives it";
  // What names nothing, and pictures, are read where they are stored.
  const std::string snowman = store.add(read_file(kDemo), "snowman.glb").first["id"];
  for (const std::string& id : {snowman, a.picture}) {
    const auto in = store.job_input(id, "inputs.x");
    EXPECT_TRUE(in.folder.empty()) << id;
    EXPECT_EQ(in.path, store.path(id));
  }
  // A record from before the list was kept counts as naming files.
  const std::string record = folder + "/" + a.library + ".json";
  json old = json::parse(read_file(record));
  old.erase("external_references_ignored");
  std::ofstream(record) << old.dump();
  EXPECT_FALSE(store.job_input(a.library, "inputs.mesh").folder.empty());
  // What a stopped server's jobs held is removed when the store opens again.
  const auto held =
      std::make_unique<serve::AssetStore::JobInput>(store.job_input(a.quad, "inputs.mesh"));
  ASSERT_TRUE(stdfs::exists(held->path));
  serve::AssetStore reopened(folder);
  EXPECT_FALSE(stdfs::exists(folder + "/.job-inputs"));
}

TEST(E2EServeJobInputs, ABakeOfAMeshThatNamesAnotherAssetDoesNotReadIt) {
  const std::string data = (stdfs::temp_directory_path() / "serve_job_input_refs").string();
  stdfs::remove_all(data);
  serve::Server s(options_for(data));
  s.start();
  Client c(s.port());
  const NamingAssets a = naming_assets(
      [&](const std::string& bytes, const std::string& name) { return c.asset(bytes, name); });
  auto r = c.post("/api/v1/render", {{"mesh", a.quad}, {"size", 64}});
  ASSERT_TRUE(r && r->status == 200) << (r ? r->body : "no answer");
  const std::string view = c.asset(r->body, "view.png");
  // The bake colours the edited mesh with the source's colours where it is unchanged (here
  // everywhere): the source's texture, were it read, would be the marker.
  BakeFiles direct;
  direct.source = direct.edited = data + "/assets/" + a.quad + ".obj";
  direct.edited_view = data + "/assets/" + view + ".png";
  direct.output = data + "/direct.glb";
  direct.settings.model = ModelCamera{};
  ASSERT_TRUE(carries_marker(bake(direct).mesh))
      << "a bake of the stored file with what it names does not show the marker: blind check";
  const std::string id =
      submit(c, {{"kind", "bake"},
                 {"inputs", {{"source", a.quad}, {"edited", a.quad}, {"edited_view", view}}}});
  const json done = c.wait_ended(id, 300);
  ASSERT_EQ(done["state"], "done") << done;
  auto result = c.get("/api/v1/jobs/" + id + "/files/result.glb");
  ASSERT_TRUE(result && result->status == 200);
  const std::string path = data + "/result_copy.glb";
  std::ofstream(path, std::ios::binary) << result->body;
  const MeshBuffer baked = load_mesh(path, "result");
  EXPECT_FALSE(baked.empty());
  EXPECT_FALSE(carries_marker(baked)) << "the job read the asset its source names";
  // Nothing of the job's own copies is left.
  EXPECT_TRUE(!stdfs::exists(data + "/assets/.job-inputs") ||
              stdfs::is_empty(data + "/assets/.job-inputs"));
}

// --- The quota at start-up ----------------------------------------------------------------------

// The log messages written while `f` runs.
std::vector<std::string> logged_during(const std::function<void()>& f) {
  static std::mutex m;
  static std::vector<std::string>* sink = nullptr;
  std::vector<std::string> out;
  {
    std::lock_guard<std::mutex> lock(m);
    sink = &out;
  }
  set_log_sink([](LogLevel, const std::string& message) {
    std::lock_guard<std::mutex> lock(m);
    if (sink) sink->push_back(message);
  });
  set_log_level(LogLevel::kInfo);
  f();
  set_log_level(LogLevel::kWarn);  // the tests' level (test_main.cpp)
  set_log_sink({});
  std::lock_guard<std::mutex> lock(m);
  sink = nullptr;
  return out;
}

bool any_contains(const std::vector<std::string>& lines, const std::string& part) {
  return std::any_of(lines.begin(), lines.end(),
                     [&](const std::string& l) { return l.find(part) != std::string::npos; });
}

TEST(E2EServeQuota, ADataFolderOverItsQuotaAtStartIsTrimmedByTheSameRules) {
  const std::string data = (stdfs::temp_directory_path() / "serve_quota_start").string();
  stdfs::remove_all(data);
  std::string queued_input, older, newer;
  {
    serve::Server s(options_for(data));  // the demos, then three pictures
    s.start();
    Client c(s.port());
    queued_input = c.asset(noise_png(64, 64, 21), "queued.png");
    older = c.asset(noise_png(64, 64, 22), "older.png");
    newer = c.asset(noise_png(64, 64, 23), "newer.png");
  }
  write_done_job(data, "000000000001", 80000);
  write_done_job(data, "000000000002", 40000);
  // A queued job (as a server stopped before it ran leaves it), naming the first picture.
  const std::string queued = data + "/jobs/000000000003";
  stdfs::create_directories(queued);
  std::ofstream(queued + "/job.json")
      << json({{"kind", "generate"},
               {"inputs", {{"image", queued_input}}},
               {"params", {{"steps", 500}, {"guidance", 7.0}, {"seed", 1}}}});
  std::ofstream(queued + "/state.json")
      << json({{"state", "queued"}, {"created", "2026-01-01T00:00:00Z"}}).dump();
  auto asset_bytes = [&](const std::string& id) {
    int64_t n = 0;
    for (const auto& e : stdfs::directory_iterator(data + "/assets"))
      if (e.path().stem() == id && e.is_regular_file()) n += static_cast<int64_t>(e.file_size());
    return n;
  };
  const int64_t total = data_bytes(data);
  const int64_t two_jobs =
      data_bytes(data + "/jobs/000000000001") + data_bytes(data + "/jobs/000000000002");
  // Over by the two ended jobs and the older unnamed picture, less 4 KB: those three go. (The
  // queue rewrites each job's state when it reads it, which adds a few hundred bytes to the one
  // that stays; a picture is about 12 KB.)
  serve::ServeOptions o = options_for(data);
  o.max_data_bytes = total - two_jobs - asset_bytes(older) + 4096;
  std::unique_ptr<serve::Server> s;
  const auto log = logged_during([&] { s = std::make_unique<serve::Server>(o); });
  // Before anything is served: the rules of a running server.
  EXPECT_FALSE(stdfs::exists(data + "/jobs/000000000001"));
  EXPECT_FALSE(stdfs::exists(data + "/jobs/000000000002"));
  EXPECT_FALSE(stdfs::exists(data + "/assets/" + older + ".json"));
  EXPECT_FALSE(stdfs::exists(data + "/assets/" + older + ".png"));
  EXPECT_TRUE(stdfs::exists(data + "/assets/" + newer + ".png"));
  EXPECT_TRUE(stdfs::exists(data + "/assets/" + queued_input + ".png"));  // a queued job's input
  EXPECT_TRUE(stdfs::exists(queued + "/job.json"));
  EXPECT_TRUE(stdfs::exists(data + "/assets/" + serve::sha256_hex(read_file(kDemo)) + ".glb"));
  EXPECT_LE(data_bytes(data), o.max_data_bytes);
  EXPECT_TRUE(any_contains(log, "bytes at start, over --max-data-gb")) << log.size();
  EXPECT_TRUE(any_contains(log, "removed job 000000000001"));
  EXPECT_TRUE(any_contains(log, "removed job 000000000002"));
  EXPECT_TRUE(any_contains(log, "removed asset " + older));
  EXPECT_FALSE(any_contains(log, "in what no rule removes"));
  s.reset();  // never started: the queued job is still queued
  // A quota that what remains cannot meet: what may go goes, the rest is reported, and the
  // server starts and serves all the same.
  o.max_data_bytes = 1000;
  const auto log2 = logged_during([&] { s = std::make_unique<serve::Server>(o); });
  EXPECT_TRUE(any_contains(log2, "in what no rule removes")) << log2.size();
  EXPECT_TRUE(any_contains(log2, "removed asset " + newer));
  EXPECT_FALSE(stdfs::exists(data + "/assets/" + newer + ".png"));
  EXPECT_TRUE(stdfs::exists(data + "/assets/" + queued_input + ".png"));
  EXPECT_TRUE(stdfs::exists(queued + "/job.json"));
  s->start();
  Client c(s->port());
  EXPECT_EQ(c.get("/api/v1/health")->status, 200);
  const json j = c.job("000000000003");
  EXPECT_TRUE(j["state"] == "queued" || j["state"] == "running") << j;
  EXPECT_EQ(c.cancel("000000000003")->status, 200);
  // Once ended, it is an ended job over the quota: it may go at once.
  for (int i = 0; i < 1200; ++i) {
    auto r = c.get("/api/v1/jobs/000000000003");
    if (!r || r->status != 200 || json::parse(r->body)["state"] != "running") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

// --- A full disk
// ----------------------------------------------------------------------------------

// A tmpfs of `bytes` mounted at `dir` (needs root, or CAP_SYS_ADMIN); unmounted when it goes.
struct SmallDisk {
  std::string dir, why_not;
  SmallDisk(const std::string& d, size_t bytes) : dir(d) {
    ::umount2(dir.c_str(), MNT_DETACH);
    stdfs::remove_all(dir);
    stdfs::create_directories(dir);
    const std::string opts = "size=" + std::to_string(bytes) + ",mode=0700";
    if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, opts.c_str()) != 0) {
      why_not = std::string("cannot mount a tmpfs at ") + dir + ": " + std::strerror(errno) +
                " (needs root or CAP_SYS_ADMIN)";
      dir.clear();
    }
  }
  ~SmallDisk() {
    if (!dir.empty()) ::umount2(dir.c_str(), MNT_DETACH);
  }
  // Fills the disk with `file` until `left` bytes are free (or none can be written).
  void fill(const std::string& file, size_t left) const {
    std::error_code ec;
    stdfs::remove(file, ec);
    struct statvfs v {};
    ::statvfs(dir.c_str(), &v);
    const size_t free = static_cast<size_t>(v.f_bavail) * v.f_frsize;
    std::ofstream(file, std::ios::binary) << std::string(free > left ? free - left : 0, 'f');
  }
};

// Files of `folder` whose names show an unfinished write.
std::vector<std::string> unfinished(const std::string& folder) {
  std::vector<std::string> out;
  for (const auto& e : stdfs::recursive_directory_iterator(folder)) {
    const std::string n = e.path().filename().string();
    if (n.find(".tmp") != std::string::npos || n.rfind("incoming-", 0) == 0) out.push_back(n);
  }
  return out;
}

TEST(E2EServeDiskFull, AJobsOutputsAndAnUploadOnAFullDiskFailWithTheReasonAndTheServerGoesOn) {
  const SmallDisk disk((stdfs::temp_directory_path() / "serve_disk_full").string(), 8u << 20);
  if (disk.dir.empty()) GTEST_SKIP() << disk.why_not;
  const std::string data = disk.dir + "/data", filler = disk.dir + "/filler";
  serve::ServeOptions o = options_for(data);
  o.web_dir.clear();  // no demos: the disk holds this test's files only
  serve::Server s(o);
  s.start();
  Client c(s.port());
  const std::string mesh = c.asset(read_file(kDemo), "snowman.glb");
  const json roundtrip = {{"kind", "roundtrip"}, {"inputs", {{"mesh", mesh}}}};
  // A job's outputs on a disk with 48 KB left: its records fit, its result does not.
  disk.fill(filler, 48u << 10);
  const std::string failed = submit(c, roundtrip);
  const json jf = c.wait_ended(failed, 300);
  EXPECT_EQ(jf["state"], "failed") << jf;
  const std::string why = jf["error"].is_object() ? jf["error"].value("message", "") : "";
  EXPECT_NE(why.find("No space left on device"), std::string::npos) << why;
  EXPECT_NE(why.find("cannot write"), std::string::npos) << why;
  EXPECT_NE(why.find(failed + "/"), std::string::npos) << why;  // names the file
  EXPECT_TRUE(jf["files"].empty()) << jf["files"];
  EXPECT_TRUE(unfinished(data + "/jobs").empty());
  EXPECT_FALSE(stdfs::exists(data + "/jobs/" + failed + "/result.glb"));
  EXPECT_EQ(c.get("/api/v1/health")->status, 200);
  // An upload on a disk with 16 KB left, of a picture of about 48 KB: 507 with the reason,
  // nothing stored, nothing left of it.
  disk.fill(filler, 16u << 10);
  const std::string picture = noise_png(128, 128, 5);
  auto up = c.upload(picture, "noise.png");
  ASSERT_TRUE(up);
  EXPECT_EQ(up->status, 507) << up->body;
  const std::string message = error_of(up).value("message", "");
  EXPECT_NE(message.find("cannot store the file 'noise.png'"), std::string::npos) << message;
  EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
  const std::string id = serve::sha256_hex(picture);
  EXPECT_EQ(c.get("/api/v1/assets/" + id + "/info")->status, 404);
  EXPECT_FALSE(stdfs::exists(data + "/assets/" + id + ".png"));
  EXPECT_TRUE(unfinished(data).empty());
  EXPECT_EQ(c.get("/api/v1/health")->status, 200);
  EXPECT_EQ(c.get("/api/v1/jobs/" + failed)->status, 200);
  // With room again, the same upload and the same job go through.
  stdfs::remove(filler);
  up = c.upload(picture, "noise.png");
  ASSERT_TRUE(up);
  EXPECT_EQ(up->status, 201) << up->body;
  const std::string next = submit(c, roundtrip);
  const json jn = c.wait_ended(next, 300);
  EXPECT_EQ(jn["state"], "done") << jn;
  EXPECT_TRUE(stdfs::exists(data + "/jobs/" + next + "/result.glb"));
}

}  // namespace
