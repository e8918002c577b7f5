// Uses the installed vecset library from outside its build: the headers from the install prefix,
// libvecset.so, nothing else. Renders a box through a model's own camera, round-trips it through
// the model's VAE and catches a refused setting as vecset::Error.
//   vecset_consumer MODEL_DIR OUT_DIR
#include <vecset/vecset.h>

#include <cstdio>
#include <string>

namespace {

vecset::MeshBuffer box(float h) {
  vecset::MeshBuffer m;
  for (int i = 0; i < 8; ++i)
    m.positions.insert(m.positions.end(), {i & 1 ? h : -h, i & 2 ? h : -h, i & 4 ? h : -h});
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (auto& t : f) m.triangles.insert(m.triangles.end(), {t[0], t[1], t[2]});
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: vecset_consumer MODEL_DIR OUT_DIR\n");
    return 2;
  }
  const std::string model = argv[1], out = argv[2];
  if (vecset::version() != VECSET_VERSION_STRING) {
    std::fprintf(stderr, "header %s, library %s\n", VECSET_VERSION_STRING,
                 vecset::version().c_str());
    return 1;
  }
  try {
    vecset::set_threads(1);
    vecset::RenderSettings rs;
    rs.model = vecset::model_camera(model);
    rs.size = rs.model.image_size;
    rs.pass = vecset::parse_render_pass("mask");
    const vecset::ImageBuffer mask = vecset::render_view(box(0.4f), rs);
    vecset::save_png(out + "/box_mask.png", mask);
    size_t covered = 0;
    for (uint8_t v : mask.pixels) covered += v > 127;

    vecset::Engine engine({model});
    vecset::RoundtripRequest req;
    req.mesh = box(0.4f);
    req.settings.extract.resolution = 32;  // a coarse surface is enough here
    const vecset::RoundtripResult r = engine.roundtrip(req);
    vecset::save_mesh(out + "/box_roundtrip.glb", r.mesh);
    std::printf("vecset %s: mask %zu of %zu pixels, round trip %zu vertices, %d blocks\n",
                vecset::version().c_str(), covered, mask.pixels.size(), r.mesh.vertex_count(),
                engine.transformer_blocks());
  } catch (const vecset::Error& e) {
    std::fprintf(stderr, "%s: %s\n", vecset::error_code_name(e.code()), e.what());
    return e.exit_code();
  }
  // An error thrown inside the library is caught here by its type.
  try {
    vecset::parse_frame("sideways", "frame");
    std::fprintf(stderr, "parse_frame accepted 'sideways'\n");
    return 1;
  } catch (const vecset::Error& e) {
    if (e.code() != vecset::ErrorCode::kUsage) return 1;
    std::printf("refused: %s\n", e.what());
  }
  return 0;
}
