// Texture after an edit: the edit's result baked with the source mesh's colours and the edited
// view, in the edit's camera and frame scale (docs/texture.md). One helper for `vecset edit
// --texture` and the Edit3D-Bench adapter.
#pragma once

#include "edit/mesh_edit.h"
#include "texture/bake.h"

namespace vecset::eval {

// Replaces out->edited by its baked copy and returns the baking statistics.
texture::BakeStats bake_edit_result(const edit::EditJob& job, edit::EditOutput* out,
                                    texture::BakeOptions options = {});

}  // namespace vecset::eval
