// Conversions between the public plain types (<vecset/vecset.h>) and the library's own.
#pragma once

#include <c10/util/Exception.h>

#include <vecset/vecset.h>

#include "core/image.h"
#include "core/log.h"
#include "edit/mesh_edit.h"
#include "geometry/mesh.h"
#include "render/camera.h"
#include "sampling/pipeline.h"

namespace vecset::api {

// 8-bit <-> [0, 1] floats: an image read from a file converts to exactly the values the library's
// own reader gives (v / 255), so a job from buffers matches the same job from files bit for bit.
Image to_image(const ImageBuffer& buffer, const std::string& what);
ImageBuffer to_buffer(const Image& image);

// Checks sizes (3 floats per vertex, indices in range, optional arrays of the right length) and
// throws kInvalidInput naming `what` and the array.
geometry::Mesh to_mesh(const MeshBuffer& buffer, const std::string& what);
MeshBuffer to_buffer(const geometry::Mesh& mesh);

render::ModelCamera to_model_camera(const ModelCamera& camera);
ModelCamera to_public(const render::ModelCamera& camera);
nlohmann::json camera_json(const render::ModelCamera& camera);

// Throws kUsage naming the option for a camera outside camera_limits().
void check_view_camera(const ViewCamera& camera);

// The edit's inputs for a view camera (checked): kModel carries `model` and the frame rule, placed
// about the mesh by edit::make_edit_job; explicit projections are used as given.
edit::EditInputs to_inputs(const ViewCamera& camera, const render::ModelCamera& model = {},
                           sampling::FrameMode frame = sampling::FrameMode::kAuto);
// The camera of a render of `mesh` (user frame) at width x height pixels.
render::Camera to_camera(const ViewCamera& camera, const geometry::Mesh& mesh,
                         const render::ModelCamera& model, sampling::FrameMode frame, int width,
                         int height);

// What a model folder states for itself in vecset_defaults.json (every key optional), over
// TripoSG's pipeline defaults.
struct ModelDefaults {
  int extract_resolution = 0;       // finest cells of the ladder; 0: TripoSG's (octree depth 9)
  int64_t surface_points = 204800;  // VAE encoder input
  float mask_threshold = 0.5f;      // share of a patch the edit mask must cover
  render::ModelCamera camera;       // "camera": the model's condition images (TripoSG: bench)
  std::string domain = "general";   // "domain": general | toy-world
};
ModelDefaults model_defaults(const std::string& model_dir);
// The notice shown when a toy model is given a real asset (empty for general models).
std::string domain_notice(const std::string& domain);

// Resolutions of an extraction: the settings', else the model's default ladder.
std::vector<int> extract_resolutions(const ExtractSettings& settings, const ModelDefaults& model);

// The public closed sets as the library's own (names.cpp).
sampling::FrameMode to_internal(Frame frame);
edit::Preset to_internal(Preset preset);
torch::Device to_internal(const Device& device);  // kUnsupported when CUDA is not there
torch::ScalarType to_internal(Dtype dtype, const Device& device);  // auto resolved

// At the API boundary, LibTorch's own errors become vecset::Error (kRuntime, the message without
// its backtrace), so that a host program catches one type.
[[noreturn]] void rethrow_tensor_error(const std::exception& e);

}  // namespace vecset::api

// Closes a function-try-block of a public function: `R f(...) try { ... } VECSET_API_CATCH`.
#define VECSET_API_CATCH                    \
  catch (const c10::Error& e) {             \
    ::vecset::api::rethrow_tensor_error(e); \
  }
