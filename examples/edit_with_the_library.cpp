// A whole VecSet-Edit through the public library: load a model once, edit a mesh from one edited
// view and a mask, with progress on the terminal and Ctrl-C as the cancel button.
//
//   edit_with_the_library MODEL MESH EDITED_VIEW MASK AZIMUTH ELEVATION OUT.glb
#include <vecset/vecset.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>

static std::atomic<bool> g_cancel{false};

int main(int argc, char** argv) {
  if (argc != 8) {
    std::fprintf(stderr, "usage: %s MODEL MESH EDITED_VIEW MASK AZIMUTH ELEVATION OUT.glb\n",
                 argv[0]);
    return 2;
  }
  std::signal(SIGINT, [](int) { g_cancel = true; });
  try {
    vecset::keep_freed_memory_for_reuse();
    vecset::Engine engine({argv[1]});  // device "cpu" and fp32 unless told otherwise

    vecset::EditRequest req;
    req.mesh = vecset::load_mesh(argv[2]);
    req.edited_view = vecset::load_image(argv[3]);
    req.mask = vecset::load_image(argv[4]);
    req.camera.azimuth_deg = std::strtof(argv[5], nullptr);
    req.camera.elevation_deg = std::strtof(argv[6], nullptr);
    req.settings.seed = 42;  // the same seed gives the same mesh

    vecset::JobControl ctl;
    ctl.cancel = &g_cancel;
    ctl.on_progress = [](const vecset::Progress& p) {
      std::fprintf(stderr, "\r%-10s %3d/%-3d", p.stage.c_str(), p.step, p.steps);
    };
    const vecset::EditResult out = engine.edit(req, ctl);
    vecset::save_mesh_parts(argv[7], out.parts);  // kept source + new part, each its own texture
    std::fprintf(stderr, "\n%lld of %lld tokens re-generated in %.1f s -> %s\n",
                 static_cast<long long>(out.editable_tokens),
                 static_cast<long long>(out.source_tokens), out.seconds, argv[7]);
    return 0;
  } catch (const vecset::Error& e) {
    std::fprintf(stderr, "\n%s: %s\n", vecset::error_code_name(e.code()), e.what());
    return e.exit_code();
  }
}
