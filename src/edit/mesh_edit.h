// VecSet-Edit on meshes: the whole job from a mesh, its view, an edited view and a 2-D mask to the
// edited mesh in the input's frame (the API behind `vecset edit`).
//
//   EditJob job = load_edit_job(inputs);     validates and loads every input (nothing written)
//   EditOutput out = run_edit(pipeline, job, options, progress);
//   write_edit_outputs(out, paths);          .glb (atomic), report JSON, diagnostics
//
// Frames: the mesh goes into TripoSG's frame (benchmark x2 or automatic normalisation), is turned
// by view_to_front(azimuth, elevation) so that the view becomes the model's front view, edited,
// and turned and scaled back exactly. The mask is mapped onto the image-token grid through the
// same resize and centre crop as the image (MaskMapping::kCropAligned) unless the reference's
// full-frame mapping is asked for.
#pragma once

#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "edit/vecset_edit.h"
#include "geometry/frame.h"
#include "geometry/mesh.h"
#include "model/image_processor.h"
#include "render/camera.h"
#include "sampling/pipeline.h"

namespace vecset::edit {

struct EditInputs {
  std::string mesh_path;
  std::string source_view_path;  // empty: rendered from the camera
  std::string edited_view_path;
  std::string mask_path;
  float azimuth_deg = 0.f;
  float elevation_deg = 0.f;
  // Camera of the views in the mesh's frame, looking at `target` (explicit cameras: the origin).
  float distance = 1.8f;
  float fov_deg = 49.13f;
  bool orthographic = false;  // orthographic views (toy cases): ortho_half = half view height
  float ortho_half = 0.5f;
  geometry::Vec3 target{0, 0, 0};
  // When set, the views come from the model's camera: make_edit_job replaces distance, fov,
  // ortho_half and target by place_model_camera(mesh, ...) with this frame mode (the edit's).
  std::optional<render::ModelCamera> model_camera;
  sampling::FrameMode frame = sampling::FrameMode::kAuto;
};

// The camera of the views in the user's frame, of a scene scaled by `scale` about the origin.
render::Camera view_camera(const EditInputs& in, int width, int height, float scale = 1.f);

// The model's camera for the view (azimuth, elevation) of `mesh` (user frame): its model-frame
// front camera carried into the user's frame through the edit's own frames (view_to_front, then
// sampling::choose_frame(turned mesh, mode)): an orbit camera at (azimuth, elevation) at distance
// / scale about the point that becomes the model-frame origin. A render with it, turned and framed
// as the edit does, is exactly the model's condition view of the framed object.
render::Camera model_view_camera(const geometry::Mesh& mesh, float azimuth_deg, float elevation_deg,
                                 const render::ModelCamera& camera, sampling::FrameMode mode,
                                 int width, int height);
// The same placement written into `in` (distance, fov or ortho_half, target, and model_camera),
// for the mesh.
void place_model_camera(EditInputs& in, const geometry::Mesh& mesh,
                        const render::ModelCamera& camera, sampling::FrameMode mode);

struct EditJob {
  EditInputs inputs;
  geometry::Mesh mesh;  // as read, user frame
  Image source_view;    // RGB(A), the size of the edited view
  Image edited_view;
  Image mask;        // 1 channel in [0, 1], resized to the views' size
  Image silhouette;  // the mesh's mask seen from the camera
  bool source_rendered = false;
};

struct EditOptions {
  EditParams params = EditParams::preset_params(Preset::kOfficial, 21);
  sampling::FrameMode frame = sampling::FrameMode::kAuto;
  sampling::EncodeOptions encode;  // surface points, tokens, seed, mean/sample
  geometry::ExtractOptions extract;
  model::MaskMapping mask_mapping = model::MaskMapping::kCropAligned;
  float mask_patch_threshold = 0.5f;  // a patch is masked when more than this share of it is
  bool diagnostics = false;           // token overlay and V_E / V_P meshes
  // With the source kept, the decodes are refined only where the result can use them
  // (decode_region); true refines them over the whole box (the same result, more queries).
  bool decode_everywhere = false;
  // When set, V_E comes from this function of the encoded source (model frame) instead of
  // Token Seeding and Gating: baselines and ablations (all tokens, tokens in a known box).
  std::function<TokenSet(const sampling::EncodedMesh&)> editable_override;
};

struct EditOutput {
  geometry::Mesh edited;  // user frame (with the source kept: kept_source's parts merged)
  // When the source was kept outside the change region (EditParams::keep_source): the source's
  // part and the decode's part, apart (the texture bake colours only the added part).
  std::optional<KeptSource> kept_source;
  EditResult result;
  torch::Tensor query_points;  // [1, T, 3] the source tokens' query points, the edit's model frame
  nlohmann::json report;
  // Diagnostics (when asked for).
  Image token_overlay;            // selected tokens over a render of the source mesh
  geometry::Mesh editable_only;   // decoded from V_E alone (user frame)
  geometry::Mesh preserved_only;  // decoded from V_P alone (user frame)
  Image side_by_side;             // I_S | I_E | mask | result render
  Image keep_overlay;             // result in the edit view: kept source grey, replaced orange
};

// Reads and checks every input; throws with the file or field named: missing or unreadable files,
// views of different sizes, a mask of another aspect ratio than the views (resized when only the
// resolution differs), a mask that is empty, full, or touches no part of the object.
EditJob load_edit_job(const EditInputs& inputs, int render_size = 512);
// The same checks on inputs already in memory (an empty source view: rendered from the camera);
// the paths in `inputs` may be empty and only name the inputs in messages. The model's camera is
// placed about `place_about` when given (a later view of a several-view edit: the views were
// rendered about the mesh as it was given), else about `mesh`.
EditJob make_edit_job(const EditInputs& inputs, geometry::Mesh mesh, Image source_view,
                      Image edited_view, Image mask, const geometry::Mesh* place_about = nullptr);
// Throws kUsage naming the option for a camera that cannot be (non-finite angles, |elevation| >=
// 90, a non-positive distance, field of view or orthographic half height).
void check_edit_camera(const EditInputs& inputs);
// A mask image as the edit reads it: one channel (to_grey), resized to W x H (it must have that
// aspect ratio: kShape), 1 where it is over 0.5, else 0. kInvalidInput naming `mask_name` for an
// image of no pixels, non-finite values or no pixel on.
Image binary_mask(const Image& mask_image, int W, int H, const std::string& mask_name);

// The preset's parameters for the pipeline's own transformer (its block count resolved here, the
// one place that reads it).
EditParams preset_params(sampling::Pipeline& pipeline, Preset preset);

EditOutput run_edit(sampling::Pipeline& pipeline, const EditJob& job, const EditOptions& options,
                    const EditProgress& progress = {});

// Writes the edited mesh atomically: out.edited, or, with the source kept and textured, a .glb of
// two primitives (the kept part with its own UVs and texture, the added part with colours). A .glb
// carries `toy_world` as its toy-world mark when it is not null (io::toy_world_mark).
void write_edited_mesh(const EditOutput& out, const std::string& path,
                       const nlohmann::json& toy_world = nullptr);

// Writes the edited mesh to `mesh_path` (write_edited_mesh), the report to `report_path` when not
// empty and the diagnostics into `diagnostics_dir` when not empty. Refuses to overwrite any input.
// The edit of a toy-world object is one too: the source file's mark goes on, with "edited": true.
void write_edit_outputs(const EditOutput& out, const EditJob& job, const std::string& mesh_path,
                        const std::string& report_path, const std::string& diagnostics_dir);

// What a person should know about the job's views (empty when nothing): an explicit camera
// that is not the model's, or a given source view whose object outline disagrees with the mesh
// rendered from the job's camera (silhouette IoU under 0.8: it was rendered with another camera,
// from another side or of another mesh). Each line names the cameras and the figure.
std::vector<std::string> camera_warnings(const EditJob& job);

// The object's pixels in a view: alpha >= 0.5 when the image has transparency, else the pixels
// farther than 0.1 (any channel) from the mean colour of the image border (its background).
Image view_foreground(const Image& view);

// 1 where two images of one size agree within `tolerance` in every colour channel. The edit uses
// 0.03: unchanged pixels of a faithful edit agree far closer, while a replacement of similar
// colour differs at least by its shading.
Image same_pixels(const Image& a, const Image& b, float tolerance);

// The 2-D mask grown by `radius` pixels (square neighbourhood), binary.
Image grow_mask(const Image& mask, int radius);

// Per pixel (row-major), the Euclidean distance in pixels from its centre to the nearest pixel
// over 0.5 (0 on the mask, +inf everywhere when it is empty): the exact transform of
// Felzenszwalb and Huttenlocher, one pass per axis.
std::vector<float> mask_distance(const Image& mask);

// Where the kept result can take triangles from a decode (keep_source.h: the change region lies
// in the grown mask's frustum, grown by its voxel margin and smoothing, and its tests read the
// decodes up to tau from there), widened by the extraction's refine_margin: a model-frame point
// is in it when its edit-view pixel lies within that reach of the grown mask, measured laterally
// at the point's depth (x1.5 for the slant of a perspective ray, +2 px for the pixel grid).
// The decodes of a keep-source edit are refined only there (ExtractOptions::refine_where): the
// result is the same, bit for bit where the field is.
std::function<bool(const geometry::Vec3&)> decode_region(const EditJob& job,
                                                         const geometry::Similarity& to_user,
                                                         const EditParams& params,
                                                         const geometry::ExtractOptions& extract);
// The reach above, model frame: (margin + 5) change-region voxels + tau + refine_margin.
float decode_region_reach(const KeepSourceOptions& keep, const geometry::ExtractOptions& extract);

// A white-background shaded render of `mesh` (grey when it has no colours or texture).
Image render_shaded(const geometry::Mesh& mesh, const render::Camera& camera);

// Draws token query points (model frame, front view) over an image rendered with `camera` in
// the same frame: seeds red, gated additions orange, preserved grey.
Image draw_tokens(const Image& base, const render::Camera& camera, const torch::Tensor& points,
                  const TokenSet& seeds, const TokenSet& editable);

}  // namespace vecset::edit
