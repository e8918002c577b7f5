// The job kinds of `vecset serve` (docs/api.md): their inputs and parameters as a table, which
// gives GET /schema, checks a POST /jobs body before anything is queued (unknown keys, types,
// ranges, assets of the right kind), fills in the defaults, and turns an accepted request into the
// library's file job and the equivalent command line.
#pragma once

#include <string>

#include <vecset/vecset.h>
#include <nlohmann/json.hpp>

#include "assets.h"

namespace vecset::serve {

class JobKinds {
 public:
  // `transformer_blocks`: the loaded model's, for the edit parameters' defaults.
  JobKinds(AssetStore& assets, int transformer_blocks, std::string model_dir);

  nlohmann::json schema() const;
  // The request with every default filled in; throws kUsage / kNotFound naming the field.
  nlohmann::json accept(const nlohmann::json& body) const;
  // `vecset <kind> ...` over the job's files.
  std::string command(const nlohmann::json& accepted, const std::string& folder) const;
  // Runs an accepted request; outputs land in `folder`.
  void run(Engine& engine, const nlohmann::json& accepted, const std::string& folder,
           const JobControl& control) const;

 private:
  // inputs.more_views of an edit: each view's angles and image assets, checked.
  nlohmann::json accept_views(const nlohmann::json& inputs) const;
  // A view's mask has its edited view's aspect ratio, its source view its size (asset records).
  void check_view_sizes(const nlohmann::json& edited_view, const nlohmann::json& mask,
                        const nlohmann::json* source_view, const std::string& prefix) const;
  static constexpr size_t kMaxMoreViews = 8;
  AssetStore& assets_;
  std::vector<EditParameter> edit_params_;
  std::string model_dir_;
};

// Checks a JSON value against a parameter's type and range (`field` names it in the error).
double number_field(const nlohmann::json& v, const std::string& field, double min, double max,
                    bool integer);

}  // namespace vecset::serve
