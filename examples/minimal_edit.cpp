// The README's library example, built with every build so that it keeps compiling. Run it in a
// folder with source.glb, edited_view.png and mask.png, from the repository root's models/.
#include <vecset/vecset.h>

#include <atomic>
#include <cstdio>

int main() {
  std::atomic<bool> cancel{false};  // set it from another thread to stop the job
  try {
    vecset::Engine engine({"models/vecset-tiny"});
    vecset::EditRequest req;
    req.mesh = vecset::load_mesh("source.glb");
    req.edited_view = vecset::load_image("edited_view.png");
    req.mask = vecset::load_image("mask.png");  // white = edit
    req.camera.azimuth_deg = 0;                 // the view's camera, degrees
    req.camera.elevation_deg = 15;
    vecset::JobControl ctl;
    ctl.cancel = &cancel;
    ctl.on_progress = [](const vecset::Progress& p) {
      std::fprintf(stderr, "%s %d/%d\n", p.stage.c_str(), p.step, p.steps);
    };
    const vecset::EditResult out = engine.edit(req, ctl);
    vecset::save_mesh_parts("edited.glb", out.parts);  // the kept source and the new part
    std::printf("%lld of %lld tokens re-generated\n", (long long)out.editable_tokens,
                (long long)out.source_tokens);
  } catch (const vecset::Error& e) {  // kCancelled when `cancel` was set
    std::fprintf(stderr, "%s: %s\n", vecset::error_code_name(e.code()), e.what());
    return e.exit_code();
  }
}
