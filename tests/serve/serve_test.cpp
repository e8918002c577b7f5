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
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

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
EditPictures hat_removal(const MeshBuffer& mesh, int size) {
  RenderSettings rs;
  rs.camera = ViewCamera{};
  rs.size = size;
  rs.pass = "mask";
  const ImageBuffer sil = render_view(mesh, rs);
  int top = size, bottom = -1;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      if (sil.pixels[static_cast<size_t>(y * size + x) * sil.channels] > 127) {
        top = std::min(top, y);
        bottom = std::max(bottom, y);
      }
  EXPECT_LT(top, bottom) << "the demo object is not in view";
  const int cut = top + (bottom - top) / 5;
  rs.pass = "view";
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
  // The file comes back as it was.
  EXPECT_EQ(c.get("/api/v1/assets/" + ja["id"].get<std::string>())->body, glb);

  auto r = c.upload("hello, this is not a mesh\n", "note.txt");
  EXPECT_EQ(r->status, 415);
  EXPECT_EQ(error_of(r)["code"], 2);
  r = c.upload(glb.substr(0, 300), "cut.glb");  // a GLB cut short
  EXPECT_EQ(r->status, 422);
  EXPECT_EQ(error_of(r)["code"], 4);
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
  rs.pass = "view";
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
  Engine engine({kModel});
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
  auto cb = json::parse(c.del("/api/v1/jobs/" + b)->body);
  EXPECT_EQ(cb["state"], "cancelled");
  EXPECT_EQ(c.del("/api/v1/jobs/" + b)->status, 409);
  // The running one stops at its next step.
  for (int i = 0; i < 600 && c.job(a)["step"].get<int>() < 2; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(c.job(a)["state"], "running");
  EXPECT_TRUE(json::parse(c.del("/api/v1/jobs/" + a)->body)["cancel_requested"].get<bool>());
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

}  // namespace
