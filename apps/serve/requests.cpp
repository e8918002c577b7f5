#include "requests.h"

#include <cmath>
#include <filesystem>
#include <sstream>

namespace vecset::serve {
namespace sfs = std::filesystem;

namespace {

struct InputDef {
  std::string name, kind;
  bool required;
  std::string help;
};
struct ParamDef {
  std::string name, type;  // number | integer | boolean | string
  double min, max;
  nlohmann::json def;
  std::string help;
  std::vector<std::string> choices = {};  // strings
};
struct KindDef {
  std::string name, help;
  std::vector<InputDef> inputs;
  std::vector<ParamDef> params;
};

constexpr double kMaxSeed = 9007199254740991.0;  // 2^53 - 1: exact in JSON numbers

// The ranges and defaults are the library's (camera_limits(), the settings' defaults), not
// restated here.
std::vector<ParamDef> camera_params() {
  const CameraLimits l = camera_limits();
  const ViewCamera d;
  // The float values as the decimals they were written as (89.9, not 89.90000152).
  auto n = [](float v) { return std::round(static_cast<double>(v) * 1e6) / 1e6; };
  return {{"azimuth", "number", -n(l.max_abs_azimuth_deg), n(l.max_abs_azimuth_deg),
           n(d.azimuth_deg), "camera azimuth in degrees (0: front, +Z; 90: +X)"},
          {"elevation", "number", -n(l.max_abs_elevation_deg), n(l.max_abs_elevation_deg),
           n(d.elevation_deg), "camera elevation in degrees (above: positive)"},
          {"projection",
           "string",
           0,
           0,
           "model",
           "model: the model's own camera (GET /api/v1/schema camera), placed about the object as "
           "the edit frames it; perspective / orthographic: the explicit camera below, in the "
           "mesh's frame, looking at the origin",
           {to_string(Projection::kModel), to_string(Projection::kPerspective),
            to_string(Projection::kOrthographic)}},
          {"distance", "number", n(l.min_distance), n(l.max_distance), n(d.distance),
           "explicit camera: distance from the origin (Edit3D-Bench: 1.8)"},
          {"fov", "number", n(l.min_fov_deg), n(l.max_fov_deg), n(d.fov_deg),
           "explicit perspective camera: vertical field of view"},
          {"ortho_half", "number", n(l.min_ortho_half), n(l.max_ortho_half), n(d.ortho_half),
           "explicit orthographic camera: half the view height"}};
}

const std::vector<KindDef>& kinds() {
  static const std::vector<KindDef> table = [] {
    std::vector<KindDef> t;
    KindDef edit{
        "edit", "VecSet-Edit: change the masked part of a mesh from one edited view", {}, {}};
    edit.inputs = {
        {"mesh", "mesh", true, "the source mesh"},
        {"edited_view", "image", true, "the view, edited"},
        {"mask", "image", true, "the edit mask (white = edit), the views' aspect ratio"},
        {"source_view", "image", false, "the view before the edit (rendered when absent)"}};
    edit.params = camera_params();
    edit.params.push_back({"preset",
                           "string",
                           0,
                           0,
                           to_string(EditSettings{}.preset),
                           "parameter preset (docs/edit-presets.md)",
                           {to_string(Preset::kOfficial), to_string(Preset::kPaper)}});
    edit.params.push_back(
        {"schedule",
         "string",
         0,
         0,
         to_string(EditSettings{}.schedule),
         "shorter diffusion schedules for CPUs: fast 20 / 20 / 25 and faster 10 / 10 / 15 seeding "
         "/ gating / edit steps (docs/benchmarks.md); step parameters in params.edit win",
         {to_string(Schedule::kPreset), to_string(Schedule::kFast), to_string(Schedule::kFaster)}});
    edit.params.push_back({"seed", "integer", 0, kMaxSeed, static_cast<double>(EditSettings{}.seed),
                           "seed of every random draw"});
    edit.params.push_back(
        {"texture", "boolean", 0, 1, false,
         "bake the source's colours where unchanged and the edited view's where changed"});
    edit.params.push_back({"diagnostics", "boolean", 0, 1, true,
                           "token overlay, V_E / V_P meshes and a side-by-side picture"});
    edit.params.push_back(
        {"scene", "boolean", 0, 1, false,
         "the mesh is a glTF scene of several objects and the view is of the whole scene: the "
         "objects the mask covers are edited, the rest written back as they were "
         "(docs/scenes.md; one view, no more_views)"});
    edit.params.push_back({"scene_min_share", "number", 0.001, 1, SceneEditFiles{}.min_share,
                           "with scene: the share of an object's visible pixels the mask must "
                           "cover for the object to be edited"});
    t.push_back(edit);
    KindDef gen{"generate",
                "image to 3D",
                {{"image", "image", true, "the condition image (RGBA over white)"}},
                {}};
    const GenerateSettings g;
    gen.params = {
        {"seed", "integer", 0, kMaxSeed, static_cast<double>(g.seed), "the initial noise"},
        {"steps", "integer", 1, 1000, g.steps, "diffusion steps"},
        {"guidance", "number", 0, 100, g.guidance, "classifier-free guidance (<= 1: off)"}};
    t.push_back(gen);
    KindDef rt{"roundtrip",
               "encode a mesh and decode it again (the VAE's round trip)",
               {{"mesh", "mesh", true, "the mesh"}},
               {}};
    rt.params = {{"seed", "integer", 0, kMaxSeed, static_cast<double>(RoundtripSettings{}.seed),
                  "surface sampling and token subset"}};
    t.push_back(rt);
    KindDef bake{"bake", "colour an edited mesh from the source and the edited view", {}, {}};
    bake.inputs = {{"source", "mesh", true, "the source mesh (with colours or texture)"},
                   {"edited", "mesh", true, "the edited mesh"},
                   {"edited_view", "image", true, "the edited view"}};
    bake.params = camera_params();
    t.push_back(bake);
    return t;
  }();
  return table;
}

const KindDef& kind_of(const std::string& name) {
  std::string known;
  for (const auto& k : kinds()) {
    if (k.name == name) return k;
    known += (known.empty() ? "" : ", ") + k.name;
  }
  throw Error(ErrorCode::kUsage,
              "kind: '" + name.substr(0, 40) + "' is not a job kind (" + known + ")");
}

std::string type_name(const nlohmann::json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "a boolean";
  if (v.is_number()) return "a number";
  if (v.is_string()) return "a string";
  if (v.is_array()) return "an array";
  return "an object";
}

const nlohmann::json& object_field(const nlohmann::json& body, const std::string& key,
                                   const std::string& field, bool required) {
  static const nlohmann::json empty = nlohmann::json::object();
  if (!body.contains(key)) {
    if (required) throw Error(ErrorCode::kUsage, field + " is required");
    return empty;
  }
  const auto& v = body.at(key);
  if (!v.is_object())
    throw Error(ErrorCode::kUsage, field + ": expected an object, got " + type_name(v));
  return v;
}

void no_unknown_keys(const nlohmann::json& obj, const std::vector<std::string>& known,
                     const std::string& where) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (std::find(known.begin(), known.end(), it.key()) != known.end()) continue;
    std::string list;
    for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
    throw Error(ErrorCode::kUsage,
                where + "." + it.key().substr(0, 60) + ": unknown key (known: " + list + ")");
  }
}

std::string number_text(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

ViewCamera camera_of(const nlohmann::json& p) {
  ViewCamera c;
  c.azimuth_deg = p.at("azimuth").get<float>();
  c.elevation_deg = p.at("elevation").get<float>();
  c.projection = parse_projection(p.at("projection").get<std::string>());
  c.distance = p.at("distance").get<float>();
  c.fov_deg = p.at("fov").get<float>();
  c.ortho_half = p.at("ortho_half").get<float>();
  return c;
}

}  // namespace

double number_field(const nlohmann::json& v, const std::string& field, double min, double max,
                    bool integer) {
  if (!v.is_number())
    throw Error(ErrorCode::kUsage, field + ": expected a number, got " + type_name(v));
  const double d = v.get<double>();
  if (!std::isfinite(d) || d < min || d > max)
    throw Error(ErrorCode::kUsage, field + ": " + number_text(d) + " is out of range [" +
                                       number_text(min) + ", " + number_text(max) + "]");
  if (integer && d != std::floor(d))
    throw Error(ErrorCode::kUsage, field + ": expected an integer, got " + number_text(d));
  return d;
}

JobKinds::JobKinds(AssetStore& assets, int transformer_blocks, std::string model_dir)
    : assets_(assets),
      edit_params_(edit_parameters(transformer_blocks)),
      model_dir_(std::move(model_dir)) {}

nlohmann::json JobKinds::schema() const {
  nlohmann::json out;
  for (const auto& k : kinds()) {
    nlohmann::json inputs, params;
    for (const auto& i : k.inputs)
      inputs[i.name] = {{"kind", i.kind}, {"required", i.required}, {"help", i.help}};
    for (const auto& p : k.params) {
      nlohmann::json d = {{"type", p.type}, {"default", p.def}, {"help", p.help}};
      if (p.type == "number" || p.type == "integer") {
        d["min"] = p.min;
        d["max"] = p.max;
      }
      if (!p.choices.empty()) d["choices"] = p.choices;
      params[p.name] = d;
    }
    if (k.name == "edit")
      params["edit"] = {{"type", "object"},
                        {"default", nlohmann::json::object()},
                        {"help", "single edit parameters on top of the preset (edit_parameters)"}};
    out["kinds"][k.name] = {{"help", k.help}, {"inputs", inputs}, {"params", params}};
  }
  nlohmann::json eps = nlohmann::json::array();
  for (const auto& e : edit_params_)
    eps.push_back({{"name", e.name},
                   {"type", e.is_switch    ? "switch"
                            : e.is_integer ? "integer"
                                           : "number"},
                   {"min", e.min},
                   {"max", e.max},
                   {"defaults", e.defaults},
                   {"help", e.help}});
  out["edit_parameters"] = eps;
  out["presets"] = {to_string(Preset::kOfficial), to_string(Preset::kPaper)};
  out["schedules"] = {to_string(Schedule::kPreset), to_string(Schedule::kFast),
                      to_string(Schedule::kFaster)};
  return out;
}

nlohmann::json JobKinds::accept(const nlohmann::json& body) const {
  if (!body.is_object())
    throw Error(ErrorCode::kUsage,
                "the request body: expected a JSON object, got " + type_name(body));
  no_unknown_keys(body, {"kind", "inputs", "params"}, "body");
  if (!body.contains("kind") || !body["kind"].is_string())
    throw Error(ErrorCode::kUsage, "kind is required: a string (edit, generate, roundtrip, bake)");
  const KindDef& k = kind_of(body["kind"].get<std::string>());
  nlohmann::json out = {
      {"kind", k.name}, {"inputs", nlohmann::json::object()}, {"params", nlohmann::json::object()}};

  const auto& inputs = object_field(body, "inputs", "inputs", true);
  std::vector<std::string> names;
  for (const auto& i : k.inputs) names.push_back(i.name);
  if (k.name == "edit") names.push_back("more_views");
  no_unknown_keys(inputs, names, "inputs");
  std::map<std::string, nlohmann::json> infos;
  for (const auto& i : k.inputs) {
    const std::string field = "inputs." + i.name;
    if (!inputs.contains(i.name) || inputs[i.name].is_null()) {
      if (i.required)
        throw Error(ErrorCode::kUsage, field + " is required: an asset id (POST /api/v1/assets)");
      continue;
    }
    if (!inputs[i.name].is_string())
      throw Error(ErrorCode::kUsage,
                  field + ": expected an asset id string, got " + type_name(inputs[i.name]));
    const std::string id = inputs[i.name].get<std::string>();
    infos[i.name] = assets_.require(id, i.kind, field);
    out["inputs"][i.name] = id;
  }

  const auto& params = object_field(body, "params", "params", false);
  names.clear();
  for (const auto& p : k.params) names.push_back(p.name);
  if (k.name == "edit") names.push_back("edit");
  no_unknown_keys(params, names, "params");
  for (const auto& p : k.params) {
    const std::string field = "params." + p.name;
    if (!params.contains(p.name)) {
      out["params"][p.name] = p.def;
      continue;
    }
    const auto& v = params[p.name];
    if (p.type == "boolean") {
      if (!v.is_boolean())
        throw Error(ErrorCode::kUsage, field + ": expected true or false, got " + type_name(v));
      out["params"][p.name] = v;
    } else if (p.type == "string") {
      if (!v.is_string() ||
          std::find(p.choices.begin(), p.choices.end(), v.get<std::string>()) == p.choices.end()) {
        std::string list;
        for (const auto& c : p.choices) list += (list.empty() ? "" : " | ") + c;
        throw Error(ErrorCode::kUsage, field + ": expected one of " + list);
      }
      out["params"][p.name] = v;
    } else {
      const double d = number_field(v, field, p.min, p.max, p.type == "integer");
      out["params"][p.name] =
          p.type == "integer" ? nlohmann::json(static_cast<int64_t>(d)) : nlohmann::json(d);
    }
  }
  if (k.name == "edit") {
    const auto& ep = object_field(params, "edit", "params.edit", false);
    nlohmann::json accepted = nlohmann::json::object();
    for (auto it = ep.begin(); it != ep.end(); ++it) {
      const std::string field = "params.edit." + it.key().substr(0, 60);
      auto e = std::find_if(edit_params_.begin(), edit_params_.end(),
                            [&](const EditParameter& x) { return x.name == it.key(); });
      if (e == edit_params_.end()) {
        std::string list;
        for (const auto& x : edit_params_) list += (list.empty() ? "" : ", ") + x.name;
        throw Error(ErrorCode::kUsage, field + ": unknown edit parameter (known: " + list + ")");
      }
      if (e->is_switch) {
        if (!it.value().is_boolean())
          throw Error(ErrorCode::kUsage, field + ": a switch, expected true or false");
        if (it.value().get<bool>()) accepted[it.key()] = true;
      } else {
        const double d = number_field(it.value(), field, e->min, e->max, e->is_integer);
        accepted[it.key()] =
            e->is_integer ? nlohmann::json(static_cast<int64_t>(d)) : nlohmann::json(d);
      }
    }
    out["params"]["edit"] = accepted;
    // Sizes that can be checked from the assets' records: the views and the mask.
    check_view_sizes(infos.at("edited_view"), infos.at("mask"),
                     infos.count("source_view") ? &infos.at("source_view") : nullptr, "inputs.");
    if (inputs.contains("more_views")) out["inputs"]["more_views"] = accept_views(inputs);
    if (out["params"]["scene"].get<bool>() && out["inputs"].contains("more_views"))
      throw Error(ErrorCode::kUsage,
                  "params.scene: a scene edit takes one view of the scene (no "
                  "inputs.more_views)");
  }
  return out;
}

void JobKinds::check_view_sizes(const nlohmann::json& ev, const nlohmann::json& mask,
                                const nlohmann::json* sv, const std::string& prefix) const {
  const double a_view = ev["width"].get<double>() / ev["height"].get<double>();
  const double a_mask = mask["width"].get<double>() / mask["height"].get<double>();
  if (std::abs(a_view - a_mask) > 0.01 * a_view)
    throw Error(ErrorCode::kShape, prefix + "mask: " + std::to_string(mask["width"].get<int>()) +
                                       "x" + std::to_string(mask["height"].get<int>()) +
                                       " has another aspect ratio than " + prefix +
                                       "edited_view (" + std::to_string(ev["width"].get<int>()) +
                                       "x" + std::to_string(ev["height"].get<int>()) + ")");
  if (sv && ((*sv)["width"] != ev["width"] || (*sv)["height"] != ev["height"]))
    throw Error(ErrorCode::kShape, prefix + "source_view must have " + prefix +
                                       "edited_view's size (" +
                                       std::to_string(ev["width"].get<int>()) + "x" +
                                       std::to_string(ev["height"].get<int>()) + ")");
}

nlohmann::json JobKinds::accept_views(const nlohmann::json& inputs) const {
  const auto& list = inputs["more_views"];
  if (!list.is_array())
    throw Error(ErrorCode::kUsage,
                "inputs.more_views: expected an array of views ({azimuth, elevation, "
                "edited_view, mask, source_view}), got " +
                    type_name(list));
  if (list.size() > kMaxMoreViews)
    throw Error(ErrorCode::kUsage, "inputs.more_views: at most " + std::to_string(kMaxMoreViews) +
                                       " views, got " + std::to_string(list.size()));
  const CameraLimits l = camera_limits();
  nlohmann::json out = nlohmann::json::array();
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string field = "inputs.more_views[" + std::to_string(i) + "]";
    const auto& v = list[i];
    if (!v.is_object())
      throw Error(ErrorCode::kUsage, field + ": expected an object, got " + type_name(v));
    no_unknown_keys(v, {"azimuth", "elevation", "edited_view", "mask", "source_view"}, field);
    nlohmann::json a = {
        {"azimuth", v.contains("azimuth")
                        ? number_field(v["azimuth"], field + ".azimuth", -l.max_abs_azimuth_deg,
                                       l.max_abs_azimuth_deg, false)
                        : 0.0},
        {"elevation", v.contains("elevation")
                          ? number_field(v["elevation"], field + ".elevation",
                                         -l.max_abs_elevation_deg, l.max_abs_elevation_deg, false)
                          : 0.0}};
    std::map<std::string, nlohmann::json> infos;
    for (const char* name : {"edited_view", "mask", "source_view"}) {
      const std::string f = field + "." + name;
      if (!v.contains(name) || v[name].is_null()) {
        if (std::string(name) != "source_view")
          throw Error(ErrorCode::kUsage, f + " is required: an asset id (POST /api/v1/assets)");
        continue;
      }
      if (!v[name].is_string())
        throw Error(ErrorCode::kUsage,
                    f + ": expected an asset id string, got " + type_name(v[name]));
      infos[name] = assets_.require(v[name].get<std::string>(), "image", f);
      a[name] = v[name];
    }
    check_view_sizes(infos.at("edited_view"), infos.at("mask"),
                     infos.count("source_view") ? &infos.at("source_view") : nullptr, field + ".");
    out.push_back(a);
  }
  return out;
}

std::string JobKinds::command(const nlohmann::json& a, const std::string& folder) const {
  const std::string kind = a["kind"];
  const auto& in = a["inputs"];
  const auto& p = a["params"];
  const std::string dir = sfs::absolute(folder).lexically_normal().string();
  auto asset = [&](const char* name) {
    return shell_quote(sfs::absolute(assets_.path(in[name])).lexically_normal().string());
  };
  std::string c = "vecset";
  if (kind == "bake") {
    c += " bake --source " + asset("source") + " --edited " + asset("edited") + " --edited-view " +
         asset("edited_view");
  } else {
    c += " " + kind + " --model " + shell_quote(model_dir_);
    if (kind == "generate")
      c += " --image " + asset("image");
    else
      c += " --mesh " + asset("mesh");
  }
  if (kind == "edit") {
    if (in.contains("source_view")) c += " --source-view " + asset("source_view");
    c += " --edited-view " + asset("edited_view") + " --mask " + asset("mask");
    for (const auto& v : in.value("more_views", nlohmann::json::array())) {
      auto path = [&](const char* name) {
        return sfs::absolute(assets_.path(v[name])).lexically_normal().string();
      };
      std::string view = number_text(v["azimuth"]) + "," + number_text(v["elevation"]) + "," +
                         path("edited_view") + "," + path("mask");
      if (v.contains("source_view")) view += "," + path("source_view");
      c += " --view " + shell_quote(view);
    }
  }
  if (kind == "edit" || kind == "bake") {
    c += " --azimuth " + number_text(p["azimuth"]) + " --elevation " + number_text(p["elevation"]);
    const std::string projection = p["projection"];
    if (projection == "perspective")
      c += " --projection perspective --distance " + number_text(p["distance"]) + " --fov " +
           number_text(p["fov"]);
    else if (projection == "orthographic")
      c += " --projection orthographic --distance " + number_text(p["distance"]) +
           " --ortho-half " + number_text(p["ortho_half"]);
    if (kind == "bake") c += " --model " + shell_quote(model_dir_);
  }
  if (kind == "edit") {
    if (p.value("scene", false))
      c += " --scene --scene-min-share " + number_text(p["scene_min_share"]);
    c += " --preset " + p["preset"].get<std::string>();
    const std::string schedule = p.value("schedule", to_string(Schedule::kPreset));
    if (schedule != to_string(Schedule::kPreset)) c += " --schedule " + schedule;
    if (p["texture"].get<bool>()) c += " --texture";
    if (p["diagnostics"].get<bool>()) c += " --diagnostics " + shell_quote(dir);
    for (auto it = p["edit"].begin(); it != p["edit"].end(); ++it)
      c += " --" + it.key() + (it.value().is_boolean() ? "" : " " + number_text(it.value()));
  }
  if (kind == "generate")
    c += " --steps " + number_text(p["steps"]) + " --guidance " + number_text(p["guidance"]);
  if (p.contains("seed")) c += " --seed " + number_text(p["seed"]);
  c += std::string(" --out ") + shell_quote(dir + "/result.glb") + " --report " +
       shell_quote(dir + "/report.json");
  return c;
}

namespace {
// The edit's settings from an accepted job's params.
void edit_settings(const nlohmann::json& p, EditSettings& s) {
  s.preset = parse_preset(p["preset"].get<std::string>(), "params.preset");
  s.schedule = parse_schedule(p.value("schedule", to_string(Schedule::kPreset)), "params.schedule");
  s.seed = p["seed"].get<uint64_t>();
  s.texture = p["texture"];
  for (auto it = p["edit"].begin(); it != p["edit"].end(); ++it)
    s.params[it.key()] = it.value().is_boolean() ? 1.0 : it.value().get<double>();
}
}  // namespace

void JobKinds::run(Engine& engine, const nlohmann::json& a, const std::string& folder,
                   const JobControl& control) const {
  const std::string kind = a["kind"];
  const auto& in = a["inputs"];
  const auto& p = a["params"];
  const std::string output = folder + "/result.glb", report = folder + "/report.json";
  // Meshes as their uploads were read: never with a file of the store that they name.
  std::vector<AssetStore::JobInput> held;
  auto mesh = [&](const nlohmann::json& id, const char* field) {
    held.push_back(assets_.job_input(id, std::string("inputs.") + field));
    return held.back().path;
  };
  held.reserve(2);
  if (kind == "edit" && p.value("scene", false)) {
    SceneEditFiles f;
    f.scene = mesh(in["mesh"], "mesh");
    if (in.contains("source_view")) f.source_view = assets_.path(in["source_view"]);
    f.edited_view = assets_.path(in["edited_view"]);
    f.mask = assets_.path(in["mask"]);
    f.output = output;
    f.report = report;
    if (p["diagnostics"].get<bool>()) f.diagnostics = folder;
    f.camera = camera_of(p);
    f.min_share = p["scene_min_share"].get<double>();
    edit_settings(p, f.settings);
    engine.edit_scene(f, control);
  } else if (kind == "edit") {
    EditFiles f;
    f.mesh = mesh(in["mesh"], "mesh");
    f.edited_view = assets_.path(in["edited_view"]);
    f.mask = assets_.path(in["mask"]);
    if (in.contains("source_view")) f.source_view = assets_.path(in["source_view"]);
    f.output = output;
    f.report = report;
    if (p["diagnostics"].get<bool>()) {
      f.diagnostics = folder;
      f.settings.diagnostics = true;
    }
    f.camera = camera_of(p);
    for (const auto& v : in.value("more_views", nlohmann::json::array())) {
      EditViewFiles view;
      view.camera = f.camera;
      view.camera.azimuth_deg = v["azimuth"].get<float>();
      view.camera.elevation_deg = v["elevation"].get<float>();
      view.edited_view = assets_.path(v["edited_view"]);
      view.mask = assets_.path(v["mask"]);
      if (v.contains("source_view")) view.source_view = assets_.path(v["source_view"]);
      f.more_views.push_back(view);
    }
    edit_settings(p, f.settings);
    engine.edit(f, control);
  } else if (kind == "generate") {
    GenerateFiles f;
    f.image = assets_.path(in["image"]);
    f.output = output;
    f.report = report;
    f.settings.seed = p["seed"].get<uint64_t>();
    f.settings.steps = p["steps"];
    f.settings.guidance = p["guidance"];
    engine.generate(f, control);
  } else if (kind == "roundtrip") {
    RoundtripFiles f;
    f.mesh = mesh(in["mesh"], "mesh");
    f.output = output;
    f.report = report;
    f.settings.seed = p["seed"].get<uint64_t>();
    engine.roundtrip(f, control);
  } else {
    BakeFiles f;
    f.source = mesh(in["source"], "source");
    f.edited = mesh(in["edited"], "edited");
    f.edited_view = assets_.path(in["edited_view"]);
    f.output = output;
    f.report = report;
    f.settings.camera = camera_of(p);
    f.settings.model = engine.camera();
    bake(f);
  }
}

}  // namespace vecset::serve
