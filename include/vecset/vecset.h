// vecset: VecSet 3D generative models (TripoSG: VAE + diffusion transformer + DINOv2) and
// VecSet-Edit, as a C++ library. This header is the whole public API; it needs nothing but the C++
// standard library (no LibTorch, no JSON library), and the `vecset` program is built on it alone.
//
// Load a model folder once into an Engine and run as many jobs as you like on it:
//
//   vecset::Engine engine({"models/vecset-tiny"});                 // or a TripoSG folder
//   vecset::EditRequest req;
//   req.mesh = vecset::load_mesh("chair.glb");                     // or fill MeshBuffer arrays
//   req.edited_view = vecset::load_image("chair_edited.png");      // 8-bit RGB(A)
//   req.mask = vecset::load_image("chair_mask.png");               // white = edit
//   req.camera.azimuth_deg = 30;                                   // the views' camera, degrees
//   vecset::JobControl ctl;
//   ctl.on_progress = [](const vecset::Progress& p) { ... p.stage, p.step, p.steps ... };
//   ctl.cancel = &my_atomic_bool;                                   // checked between steps
//   vecset::EditResult out = engine.edit(req, ctl);
//   vecset::save_mesh_parts("chair_edited.glb", out.parts);         // or use out.mesh
//
// Errors: every function throws vecset::Error (<vecset/error.h>) with a stable code and a message
// that names the field or file and what was expected; a cancelled job throws ErrorCode::kCancelled
// and has written nothing. Meshes and images cross the API as plain arrays (below). Results are
// deterministic for a seed on one machine and thread count.
//
// Threads: set_threads() sets the CPU threads of every later job (0: all cores). An Engine runs one
// job at a time; share it between threads only with your own lock.
// Logging: messages go to stderr unless set_log_sink() gives them a function of yours.
//
// Linking: CMake `find_package(vecset)` then `target_link_libraries(app PRIVATE vecset::vecset)`
// (a shared library that exports only what this header declares; docs/library.md). Closed sets
// of names (presets, frames, devices, dtypes, render passes) are enums, each with to_string() and
// a parse_*() that takes the same spelling as the CLI and the HTTP API.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <vecset/error.h>
#include <vecset/export.h>
#include <vecset/version.h>

namespace vecset {

// The library's version ("0.2.0"): compare with VECSET_VERSION_STRING, the header's.
VECSET_API std::string version();
// The same with its LibTorch version and whether CUDA is usable (`vecset version`).
VECSET_API std::string version_string();

// ---------------------------------------------------------------------------------------------
// Process-wide settings
enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3, kQuiet = 4 };
using LogSink = std::function<void(LogLevel level, const std::string& message)>;
VECSET_API void set_log_sink(LogSink sink);  // empty: stderr
VECSET_API void set_log_level(LogLevel level);
// Writes one message through the sink, when `level` passes the threshold.
VECSET_API void write_log(LogLevel level, const std::string& message);
VECSET_API void set_threads(int threads);  // CPU threads of LibTorch and its BLAS; 0: every core
VECSET_API int threads();
// Makes glibc keep freed large blocks for reuse instead of unmapping them (3x faster CPU decodes
// on this kind of machine; docs in src/core/allocator.h). Process-wide, so a host program opts in;
// call it before the first Engine. Leaves a user-tuned allocator alone; returns whether it is on.
VECSET_API bool keep_freed_memory_for_reuse();
// For a program's main(), first thing: runs the program again (same arguments and PID) with glibc
// malloc tunables that keep freed blocks and give large blocks transparent huge pages, which
// mallopt() cannot do from inside the process (a released-size decode takes 98% fewer page
// faults; docs/conventions.md, "Memory"). Returns without restarting when the user tunes malloc
// (GLIBC_TUNABLES, MALLOC_*_), VECSET_ALLOCATOR=system is set, or it cannot help.
VECSET_API void restart_with_tuned_allocator(char** argv);
// The allocator policy in force: "glibc tunables (huge pages)", "freed blocks kept (mallopt)" or
// "system".
VECSET_API std::string allocator_policy();
// Returns the freed memory the allocator keeps to the system, so that the resident size of a
// long-lived host (a server between jobs) is what it uses. Cheap between jobs; not thread-bound.
VECSET_API void release_freed_memory();

// ---------------------------------------------------------------------------------------------
// Closed sets. to_string() gives the one spelling that the CLI, the HTTP API and the reports use;
// parse_*() reads it back and throws kUsage naming `what` and the choices for anything else.

// The edit's parameter preset (docs/edit-presets.md): the authors' code, or the paper's text.
enum class Preset { kOfficial, kPaper };
// How a job frames the mesh for the model: auto (bench when the mesh fits Edit3D-Bench's +-0.5
// box, else normalize), bench (x2, Edit3D-Bench's scale), normalize (its bounds to +-0.95),
// model (as given: already in the model frame).
enum class Frame { kAuto, kBench, kNormalize, kModel };
// fp16: CUDA only. bf16: CUDA, and CPUs with native bf16 (AVX512-BF16 or AMX; elsewhere it runs,
// emulated, slower than fp32). auto: bf16 on a CPU with native bf16, fp32 on other CPUs and on
// CUDA.
enum class Dtype { kFp32, kFp16, kBf16, kAuto };
// Where the model runs: "cpu", "cuda" (device 0) or "cuda:N".
struct Device {
  enum Kind { kCpu, kCuda };
  Kind kind = kCpu;
  int index = 0;
};
// Ray-cast passes (render_view).
enum class RenderPass { kColor, kNormal, kDepth, kMask, kFace, kView };
// How the texture bake finds the changed surface: by distance to the source, or by six-view
// position masks as the authors' code does.
enum class ChangeDetection { kDistance, kRender };
// Shorter diffusion schedules of an edit, for CPUs: the seeding / gating / edit-loop steps.
// preset: the preset's own (official: 50 / 50 / 50, 81 DiT forwards); fast: 20 / 20 / 25 (38
// forwards); faster: 10 / 10 / 15 (22 forwards). What each costs in accuracy on the toy benchmark
// is in docs/benchmarks.md ("Fewer steps"); `steps`, `seeding-steps` and `gating-steps` given as
// parameters win over the schedule.
enum class Schedule { kPreset, kFast, kFaster };

VECSET_API const char* to_string(Preset preset);         // "official", "paper"
VECSET_API const char* to_string(Frame frame);           // "auto", "bench", "normalize", "model"
VECSET_API const char* to_string(Dtype dtype);           // "fp32", "fp16", "bf16", "auto"
VECSET_API std::string to_string(const Device& device);  // "cpu", "cuda:0"
VECSET_API const char* to_string(RenderPass pass);       // "color", ... "view"
VECSET_API const char* to_string(ChangeDetection detection);  // "distance", "render"
VECSET_API const char* to_string(Schedule schedule);          // "preset", "fast", "faster"
VECSET_API Preset parse_preset(const std::string& name, const std::string& what = "preset");
VECSET_API Schedule parse_schedule(const std::string& name, const std::string& what = "schedule");
// The step parameters a schedule sets ({} for preset): steps, seeding-steps, gating-steps.
VECSET_API std::map<std::string, double> schedule_params(Schedule schedule);
VECSET_API Frame parse_frame(const std::string& name, const std::string& what = "frame");
VECSET_API Dtype parse_dtype(const std::string& name, const std::string& what = "dtype");
// The dtype that `dtype` means on `device` (auto resolved; the others as they are).
VECSET_API Dtype resolve_dtype(Dtype dtype, const Device& device);
VECSET_API Device parse_device(const std::string& name, const std::string& what = "device");
VECSET_API RenderPass parse_render_pass(const std::string& name, const std::string& what = "pass");
VECSET_API ChangeDetection parse_change_detection(const std::string& name,
                                                  const std::string& what = "detect");

// A word for a POSIX shell: as it is when it is plain, else in single quotes (the commands that
// vecset prints for a person to run, and the ones it runs).
VECSET_API std::string shell_quote(const std::string& word);

// ---------------------------------------------------------------------------------------------
// Plain data

// 8-bit image, rows top to bottom, channels interleaved (1 grey/mask, 3 RGB, 4 RGBA).
struct ImageBuffer {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint8_t> pixels;  // height * width * channels
  bool empty() const { return pixels.empty(); }
};

// Triangle mesh; every array is flat. Colours, UVs and texture are optional.
struct MeshBuffer {
  std::vector<float> positions;    // 3 per vertex
  std::vector<int32_t> triangles;  // 3 vertex indices per face, counter-clockwise from outside
  std::vector<float> colors;       // empty or 3 per vertex, RGB in [0, 1]
  std::vector<float> uvs;          // empty or 2 per vertex (glTF convention: v down)
  ImageBuffer texture;             // baseColor texture (with uvs)
  float base_color[4] = {1, 1, 1, 1};
  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return triangles.size() / 3; }
  bool empty() const { return triangles.empty(); }
};

// The camera a model's condition images come from, in the model frame (+Y up, front +Z, the
// object framed into the +-1 box as the job frames it): the front camera at `distance` on +Z.
// A model folder states it in vecset_defaults.json ("camera"); TripoSG folders that do not get
// Edit3D-Bench's camera (distance 1.8 at the benchmark's x0.5 scale: 3.6 here, fov 49.13).
struct ModelCamera {
  bool orthographic = false;
  float distance = 3.6f;
  float fov_deg = 49.13f;  // perspective: full vertical angle
  float ortho_half = 1.f;  // orthographic: half height of the view
  int image_size = 512;    // the size its views are rendered at unless asked otherwise
  float background[3] = {1, 1, 1};
};
// The camera a model folder states (reads vecset_defaults.json only; throws kCorrupt naming the
// field for a bad entry), and the same as JSON ({"projection": "orthographic", ...}).
VECSET_API ModelCamera model_camera(const std::string& model_dir);
VECSET_API std::string model_camera_json(const ModelCamera& camera);

// What a model folder says about the inputs it knows (vecset_defaults.json "domain"): "general"
// (TripoSG, the default) or "toy-world" (vecset-tiny: unions of simple primitives); and the
// sentence to show a person when the model is a toy model (empty for general models).
struct ModelDomain {
  std::string domain = "general";
  std::string notice;
  bool is_toy() const { return domain != "general"; }
  // The notice for an input mesh file: empty when the model is general or the file is a
  // toy-world object (is_toy_world_mesh), `notice` otherwise.
  VECSET_API std::string notice_for(const std::string& mesh_path) const;
};
VECSET_API ModelDomain model_domain(const std::string& model_dir);
// Whether a mesh file carries the toy world's mark (asset.extras.vecset_toy_world of a .glb or
// .gltf): the objects the toy world writes (the bundled demos among them) and the edits of them.
// Any other file, or one that cannot be read, is not (reading it is left to the job).
VECSET_API bool is_toy_world_mesh(const std::string& path);

// How a view's camera is given. kModel (the default): the model's camera (ModelCamera), placed
// about the object exactly as the job frames it (the view turned to the model's front, the mesh
// normalised or scaled x2 by the frame rule), so that the view is what the model was trained on.
// kPerspective, kOrthographic: a camera in the mesh's own frame looking at the origin, with
// `distance` and `fov_deg` or `ortho_half` (Edit3D-Bench's renders: perspective 1.8, 49.13).
enum class Projection { kModel, kPerspective, kOrthographic };
VECSET_API const char* to_string(Projection projection);  // "model", "perspective", "orthographic"
VECSET_API Projection parse_projection(const std::string& name,
                                       const std::string& what = "projection");

// The numbers a view camera may take (the edit, renders and bakes refuse others with kUsage naming
// the option; the server's schema states these).
struct CameraLimits {
  float max_abs_azimuth_deg = 360.f;
  float max_abs_elevation_deg = 89.9f;  // the orbit's up vector is undefined at +-90
  float min_distance = 0.01f, max_distance = 1000.f;
  float min_fov_deg = 1.f, max_fov_deg = 179.f;
  float min_ortho_half = 0.001f, max_ortho_half = 1000.f;
};
VECSET_API CameraLimits camera_limits();

// The camera of a view: azimuth 0 looks from +Z (the front), 90 from +X; elevation from above is
// positive.
struct ViewCamera {
  float azimuth_deg = 0.f;
  float elevation_deg = 0.f;
  Projection projection = Projection::kModel;
  float distance = 1.8f;    // kPerspective, kOrthographic: from the origin, the mesh's frame
  float fov_deg = 49.13f;   // kPerspective: vertical
  float ortho_half = 0.5f;  // kOrthographic: half the view height, the mesh's frame
};

// Files. Reading: .glb/.gltf/.obj/.ply (meshes), PNG/JPEG/BMP/TGA (images); errors name `what`.
// Writing: to a temporary name, then renamed (no half-written file on failure).
VECSET_API MeshBuffer load_mesh(const std::string& path, const std::string& what = "mesh");
// The files a mesh refers to (an OBJ's mtllib and its materials' map_Kd, a glTF's buffers and
// images that are not data URIs) are read from the mesh's own folder only (no absolute path, no
// '..' out of it), as regular files of at most 256 MiB; a mesh that came from someone else (a
// server's upload) is read with external_references off: none is read, the mesh is read without
// them, and ignored_references (when given) gets their names as the file writes them.
struct MeshReadOptions {
  bool external_references = true;
  std::vector<std::string>* ignored_references = nullptr;
};
VECSET_API MeshBuffer load_mesh(const std::string& path, const std::string& what,
                                const MeshReadOptions& options);
VECSET_API ImageBuffer load_image(const std::string& path, const std::string& what = "image");
VECSET_API void save_mesh(const std::string& path, const MeshBuffer& mesh);  // .glb, .obj or .ply
// One .glb with one primitive per part (each with its own texture or colours).
VECSET_API void save_mesh_parts(const std::string& path, const std::vector<MeshBuffer>& parts);
// A scene of several objects as one .glb (what `vecset edit --scene` edits): one root node per
// object with its name, its local matrix (column-major, as glTF writes it; the identity is not
// written) and its mesh, written as save_mesh writes a .glb.
struct SceneObject {
  std::string name;
  MeshBuffer mesh;
  double matrix[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
};
VECSET_API void save_scene(const std::string& path, const std::vector<SceneObject>& objects);
VECSET_API void save_png(const std::string& path, const ImageBuffer& image);
VECSET_API std::vector<uint8_t> encode_png(const ImageBuffer& image);
VECSET_API void save_text(const std::string& path, const std::string& text);
// Throws kUsage when `output` is one of `inputs` (no job overwrites its own input).
VECSET_API void check_not_input(const std::string& output, const std::vector<std::string>& inputs);

// ---------------------------------------------------------------------------------------------
// Jobs: progress and cancel
// The stages, in the order a job meets them: "load" (a module's weights, once per Engine),
// "encode_image", "sample_surface", "select_queries", "encode" (the mesh into tokens), "sample"
// (generate's diffusion), "seeding" and "gating" (the edit's analysis passes), "edit" (the
// RePaint loop), "decode", "texture".
struct Progress {
  std::string stage;
  int step = 0;
  int steps = 0;
};
struct JobControl {
  std::function<void(const Progress&)> on_progress;
  // When set and true, the job stops at its next step (between diffusion steps, between stages)
  // and throws Error(kCancelled).
  const std::atomic<bool>* cancel = nullptr;
};

// Encoding a mesh into latent tokens.
// Defaults marked "the model's" come from the model folder's vecset_defaults.json when it states
// them (models/vecset-tiny does: a coarse extraction ladder, fewer surface samples, a lower mask
// threshold for its 8 x 8 patches), else from TripoSG's pipeline.
struct EncodeSettings {
  int64_t surface_points = 0;     // surface samples given to the VAE encoder (0: the model's,
                                  // TripoSG: 204800)
  int64_t tokens = 0;             // latent tokens (0: the model's)
  bool sample_posterior = false;  // sample the posterior instead of taking its mean
};

// Surface extraction: a coarse-to-fine ladder of grids up to `resolution` cells, or the model
// folder's default when 0 (vecset-tiny: 48 -> 96; TripoSG: its octree ladder 63 -> 504).
struct ExtractSettings {
  int resolution = 0;
  int octree_depth = 0;          // TripoSG ladder depth instead of a resolution (0: unused)
  bool dense = false;            // one dense grid at the finest resolution
  bool reference_scale = false;  // reproduce the reference's vertex scale quirk
  // Edits that keep the source: refine the decodes over the whole box instead of only near the
  // mask's frustum, where the result takes triangles from them (the same mesh up to the
  // decoder's rounding, more queries).
  bool everywhere = false;
};

// One tunable of the edit (docs/edit-presets.md): name, meaning, switch or number, the range the
// edit accepts and each preset's value ("official", "paper"; switches: 1 when on).
struct EditParameter {
  std::string name;
  std::string help;
  bool is_switch = false;
  bool is_integer = false;
  double min = 0, max = 0;
  std::map<std::string, double> defaults;
};
// The table behind `vecset edit`'s options and the edit's checks; the defaults are those of a
// model with `transformer_blocks` DiT blocks (0: TripoSG's 21; Engine::transformer_blocks()).
VECSET_API std::vector<EditParameter> edit_parameters(int transformer_blocks = 0);

struct EditSettings {
  Preset preset = Preset::kOfficial;
  Schedule schedule = Schedule::kPreset;  // shorter step counts on top of the preset
  std::map<std::string, double> params;   // on top of both (edit_parameters(); switches 1)
  uint64_t seed = 42;                     // every random draw of the job
  Frame frame = Frame::kAuto;
  float mask_threshold = -1.f;   // share of an image patch the mask must cover (< 0: the model's,
                                 // TripoSG: 0.5)
  bool full_frame_mask = false;  // map the mask from the full frame (the reference)
  EncodeSettings encode;
  ExtractSettings extract;
  bool texture = false;      // bake the source's colours where unchanged, I_E's where changed
  bool diagnostics = false;  // token overlay, V_E / V_P meshes, side-by-side picture
};

// One more view of an edit (EditRequest::more_views): its camera, the view edited and its mask;
// its source view may be empty (then rendered from the mesh as it is when this view's turn
// comes). Its size may differ from the other views'.
struct EditView {
  ViewCamera camera;
  ImageBuffer source_view;
  ImageBuffer edited_view;
  ImageBuffer mask;
};

// VecSet-Edit: the source mesh, one view of it (rendered from the camera when empty), that view
// edited, and a 2-D mask of the edit (white = edit; the views' aspect ratio).
//
// Several views: `more_views` are applied one after the other, after the request's own view; each
// view's edit starts from the previous one's result (with the source kept outside each change),
// in that view's own frame, its camera placed about the mesh as given (the views were rendered
// from it). View i (from 0) draws from the seed settings.seed + i. Every view's inputs are checked
// before the first edit runs; an error names the view. The report is the last view's, with
// "views" listing each view's own report (tokens selected, region changed).
struct EditRequest {
  MeshBuffer mesh;
  ImageBuffer source_view;
  ImageBuffer edited_view;
  ImageBuffer mask;
  ViewCamera camera;
  EditSettings settings;
  std::vector<EditView> more_views;
};

// A later view from files (EditFiles::more_views); source_view may be empty.
struct EditViewFiles {
  ViewCamera camera;
  std::string source_view, edited_view, mask;
};

// The same job from files; outputs are written only when the job succeeds (report and diagnostics
// when their paths are given). No output may be one of the inputs.
struct EditFiles {
  std::string mesh, source_view, edited_view, mask;  // source_view may be empty
  std::string output;                                // edited mesh (.glb)
  std::string report;                                // JSON report (optional)
  std::string diagnostics;                           // folder (optional; the last view's)
  ViewCamera camera;
  EditSettings settings;
  std::vector<EditViewFiles> more_views;  // applied after the first, in order (EditRequest)
};

struct EditResult {
  MeshBuffer mesh;                // the edited mesh in the input's frame
  std::vector<MeshBuffer> parts;  // kept source and added part when the source was kept, else
                                  // the one mesh (write_mesh_parts keeps their own textures)
  int64_t source_tokens = 0;
  int64_t editable_tokens = 0;
  int64_t pruned_tokens = 0;
  double seconds = 0.0;
  std::string report_json;  // everything measured (docs/cli.md, docs/keep-source.md)
  std::map<std::string, ImageBuffer> images;  // diagnostics: tokens, side_by_side, kept_source
  std::map<std::string, MeshBuffer> meshes;   // diagnostics: editable_only, preserved_only
};

// Editing objects inside a glTF scene (docs/scenes.md): one view of the whole scene, that view
// edited and a mask. The mask picks the objects it covers (an object-id render of the scene with
// the view's camera: an object is edited when the mask covers at least `min_share` of its visible
// pixels); each picked object is edited alone, in its own frame, seen from the side the scene
// camera sees it from, with the edited view and the mask carried into its own view (a crop and
// resample of the scene view about the object: edit/scene_edit.h); its edited mesh goes back
// under its node. Every other part of the document (nodes, meshes, materials, transforms, names,
// hierarchy, buffers) is written back as it was read (io/gltf_scene.h). Picked object i (from 0,
// in the scene's node order) draws from the seed settings.seed + i.
struct SceneEditFiles {
  std::string scene;        // .glb or .gltf with one or more mesh nodes
  std::string source_view;  // the scene's view before the edit (optional: each object's own
                            // view is then rendered from it alone)
  std::string edited_view;  // the scene's view, edited
  std::string mask;         // white = edit, the view's aspect ratio
  std::string output;       // .glb
  std::string report;       // JSON (optional): the picks, and each edited object's report
  std::string diagnostics;  // folder (optional): id render, each object's carried views, result
  ViewCamera camera;        // the view's camera (kModel: placed about the whole scene, as
                            // `vecset render` places it for the scene file)
  EditSettings settings;
  double min_share = 0.05;  // (0, 1]
};
struct SceneEditResult {
  std::vector<std::string> edited_nodes;  // the picked nodes' names ("node N" when unnamed)
  double seconds = 0.0;
  std::string report_json;
};

// Image to 3D.
struct GenerateSettings {
  int steps = 50;
  double guidance = 7.0;  // classifier-free guidance (<= 1: off)
  uint64_t seed = 42;     // the initial noise
  int64_t tokens = 0;     // latent tokens (0: the model's)
  ExtractSettings extract;
};
struct GenerateRequest {
  ImageBuffer image;  // RGBA composited over white
  GenerateSettings settings;
};
struct GenerateFiles {
  std::string image;
  std::string output;   // .glb, .obj or .ply
  std::string latents;  // optional .safetensors with the latents [1, T, C]
  std::string report;   // optional JSON
  GenerateSettings settings;
};
struct GenerateResult {
  MeshBuffer mesh;             // model frame (+Y up, front +Z)
  std::vector<float> latents;  // row-major, latent_shape [1, tokens, channels]
  std::vector<int64_t> latent_shape;
  std::string report_json;
};

// Encode a mesh and decode it again (the VAE's round trip), in the input's frame.
struct RoundtripSettings {
  Frame frame = Frame::kAuto;
  uint64_t seed = 42;  // surface sampling, token subset, posterior sample
  EncodeSettings encode;
  ExtractSettings extract;
};
struct RoundtripRequest {
  MeshBuffer mesh;
  RoundtripSettings settings;
};
struct RoundtripFiles {
  std::string mesh;
  std::string output;  // .glb, .obj or .ply
  std::string report;  // optional JSON (timings, Chamfer to the input)
  RoundtripSettings settings;
};
struct RoundtripResult {
  MeshBuffer mesh;
  std::string report_json;  // timings, frame, decode; Chamfer to the input (from files: only when
                            // a report file is asked for)
};

struct EngineOptions {
  std::string model_dir;  // a TripoSG folder as downloaded, or vecset-tiny
  Device device = {};     // (initialised, so that Engine engine({dir}) is warning-free)
  Dtype dtype = Dtype::kAuto;
  // FlashVDM's adaptive KV selection in the VAE decoder: each sub-volume's queries attend over
  // this share of the latent tokens (per head, the ones its probe queries score highest). 0: full
  // attention, the reference's. Its error and speed: docs/benchmarks.md.
  float adaptive_kv = 0.f;
};

class VECSET_API Engine {
 public:
  // Checks the options; the model folder opens at the first job (so that a job's own inputs are
  // checked first), at load() or at a question about the model. Each module's weights load on
  // first use, strictly: a missing, unexpected or mis-shaped weight is an error naming its key.
  explicit Engine(const EngineOptions& options);
  ~Engine();
  Engine(Engine&&) noexcept;
  Engine& operator=(Engine&&) noexcept;

  EditResult edit(const EditRequest& request, const JobControl& control = {});
  EditResult edit(const EditFiles& files, const JobControl& control = {});
  SceneEditResult edit_scene(const SceneEditFiles& files, const JobControl& control = {});
  GenerateResult generate(const GenerateRequest& request, const JobControl& control = {});
  GenerateResult generate(const GenerateFiles& files, const JobControl& control = {});
  RoundtripResult roundtrip(const RoundtripRequest& request, const JobControl& control = {});
  RoundtripResult roundtrip(const RoundtripFiles& files, const JobControl& control = {});

  // Opens the folder and loads every module now (a server does this at start-up): kNotFound,
  // kCorrupt or kShape name the file or key.
  void load();

  // The model folder, device, dtype, the transformer's block count, the tokens, camera and
  // domain, from the folder's configs: no const method loads weights.
  std::string describe_json() const;
  int transformer_blocks() const;

  // The model's camera and domain (read from its folder when the Engine is made).
  const ModelCamera& camera() const;
  const ModelDomain& domain() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------------------------------------
// Jobs without a model

// Ray-cast passes: "color" (RGBA), "normal", "depth", "mask", "face"; and "view": the shaded RGB
// picture over white that an edit renders as its source view when none is given (grey where the
// mesh has no colours), with the same camera.
struct VECSET_API RenderSettings {
  ViewCamera camera;  // the model's camera by default, at Edit3D-Bench's elevation (15)
  ModelCamera model;  // the camera kModel places (model_camera(dir) of the model the view is for)
  Frame frame = Frame::kAuto;  // kModel: the frame rule of the job the view is for
  int size = 512;              // width and height in pixels
  RenderPass pass = RenderPass::kColor;
  int benchmark_view = -1;  // 0..15: Edit3D-Bench's view instead of `camera`
  int supersample = 1;      // samples per pixel along each axis
  bool unlit = false;       // surface colour without shading
  bool smooth = false;      // interpolated vertex normals
  RenderSettings();
};
VECSET_API ImageBuffer render_view(const MeshBuffer& mesh, const RenderSettings& settings);
// Where the settings' camera sits for `mesh` (the mesh's frame): what a viewer needs to show the
// same view (eye, target, up; the vertical field of view or the orthographic half height).
struct VECSET_API PlacedCamera {
  float eye[3] = {0, 0, 0};
  float target[3] = {0, 0, 0};
  float up[3] = {0, 1, 0};
  bool orthographic = false;
  float fov_deg = 0.f;
  float ortho_half = 0.f;
  std::string to_json() const;
};
VECSET_API PlacedCamera place_camera(const MeshBuffer& mesh, const RenderSettings& settings);
// Reads `mesh_path`, renders and writes the PNG `output`.
VECSET_API void render_view_file(const std::string& mesh_path, const std::string& output,
                                 const RenderSettings& settings);

// Detail-preserving texture baking (docs/texture.md): colours an edited mesh with the source's
// colours where the geometry is unchanged and with the edited view where it changed.
struct BakeSettings {
  ViewCamera camera;           // the edited view's camera (kModel: placed about the source)
  ModelCamera model;           // the camera kModel places
  Frame frame = Frame::kAuto;  // kModel: the frame rule of the edit
  float tau = 0.f;             // change threshold in the meshes' frame (0: tau_model / scale)
  float tau_model = 0.005f;    // change threshold in the +-1 model frame
  float frame_scale = 0.f;     // user -> model scale (0: the source's bounds to +-0.95)
  ChangeDetection detect = ChangeDetection::kDistance;
  int shrink = 1;  // rings the changed region is first shrunk by
  int grow = 2;    // rings it is then grown by
  // A multi-view generator's six pictures (result_0..5 of docs/texture.md, square, any size) of
  // the views write_multiview_inputs() describes: they colour what neither the source nor the
  // edited view shows. Empty: that part is filled by diffusion from its neighbours.
  std::vector<ImageBuffer> multiview_images;
  bool measure = false;  // masked PSNR/SSIM of 16 renders against the source
};
struct BakeFiles {
  std::string source, edited, edited_view;
  std::string output;  // .glb with vertex colours
  std::string report;  // optional JSON
  BakeSettings settings;
};
struct BakeResult {
  MeshBuffer mesh;
  std::string report_json;
  std::string summary;  // one line: changed / projected / multiview / filled fractions
};
VECSET_API BakeResult bake(const MeshBuffer& source, const MeshBuffer& edited,
                           const ImageBuffer& edited_view, const BakeSettings& settings);
VECSET_API BakeResult bake(const BakeFiles& files);
// Writes what a multi-view generator needs into `folder` (views.json with the six cameras, and per
// view the edited mesh's normal, position and coverage renders, the mask of what to paint and the
// source's colours; the edited view): the program then runs the generator on the folder and hands
// its pictures back in BakeSettings::multiview_images. The library itself never runs a program.
VECSET_API void write_multiview_inputs(const MeshBuffer& source, const MeshBuffer& edited,
                                       const ImageBuffer& edited_view, const BakeSettings& settings,
                                       const std::string& folder);
// The same from the files of a bake.
VECSET_API void write_multiview_inputs(const BakeFiles& files, const std::string& folder);

// Describes a model folder (components, configs, dtypes, missing files) as JSON and as a short
// text; with `load`, every module is also built and loaded strictly.
struct ModelDescription {
  std::string json;
  std::string text;
};
VECSET_API ModelDescription describe_model(const std::string& model_dir, bool load = false,
                                           const Device& device = {}, Dtype dtype = Dtype::kAuto);

}  // namespace vecset
