// Texture after an edit: the edit's result baked with the source mesh's colours and the edited
// view, in the edit's camera and frame scale (docs/texture.md). One helper for `vecset edit
// --texture` and the Edit3D-Bench adapter.
#pragma once

#include "edit/mesh_edit.h"
#include "texture/bake.h"

namespace vecset::edit {

// Replaces out->edited by its baked copy and returns the baking statistics. When the edit kept the
// source (out->kept_source), only the added part is baked and the kept part keeps its own colours.
texture::BakeStats bake_edit_result(const edit::EditJob& job, edit::EditOutput* out,
                                    texture::BakeOptions options = {});

// The result of an edit with colours: `result` baked as a whole, or, with the source kept, the
// added part baked (written back into *kept) and merged with the kept part.
geometry::Mesh bake_result(const geometry::Mesh& source, const geometry::Mesh& result,
                           edit::KeptSource* kept, const Image& edited_view,
                           const render::Camera& camera, const texture::BakeOptions& options,
                           texture::BakeStats* stats);

}  // namespace vecset::edit
