// The scene edit (Engine::edit_scene): reads the scene and its view, picks the objects, edits each
// through the engine's own edit and writes the scene back with them replaced.
#pragma once

#include <functional>

#include <vecset/vecset.h>

#include "edit/mesh_edit.h"
#include "render/camera.h"

namespace vecset::api {

// What the scene job needs of the engine: the edit's inputs for a view camera (the model's camera
// and the frame rule of the settings), one object's edit with a seed, the cancel check, and the
// model's camera (the size of each object's view).
struct SceneEditHooks {
  std::function<edit::EditInputs(const ViewCamera&)> inputs;
  std::function<edit::EditOutput(const edit::EditJob&, uint64_t seed)> run;
  std::function<void()> check;
  render::ModelCamera model_camera;
};

SceneEditResult run_scene_edit(const SceneEditFiles& files, const SceneEditHooks& hooks);

}  // namespace vecset::api
