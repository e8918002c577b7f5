// A TripoSG model folder with seeded random weights, at the released sizes or at small ones, for
// timing the whole edit where the released weights cannot be downloaded (`vecset bench edit-time`).
//
// The weights are each module's own initialisation under the seed, with one change: the VAE
// decoder's output is made a sphere's field. A random decoder's field crosses zero everywhere, so a
// coarse-to-fine extraction would refine every cell (a dense 504^3 decode); a real decoder refines
// near one surface. So the final cross block's output maps (attention out-projection, feed-forward
// out) are zero, proj_query writes +-x, +-y, +-z and a constant into six channels, and proj_out
// reads the constant's channel after the LayerNorm: field = s (1/sqrt(1 + r^2) - 1/sqrt(1 + r0^2)),
// positive inside radius r0, with s chosen so that |field| < 0.95 (the ladder's near-surface
// test, besides the sign change) holds within `sphere_band` of the surface: unscaled, the field
// stays under 0.95 everywhere and every level would be refined densely (129 M queries at 504).
// How wide a real decoder's band is has not been measured (its field's scale on the released
// weights is unknown); the default, one cell of the ladder's coarsest level (2.01 / 63), makes
// the band test add little to the sign change's marks. Every product of the decoder still runs
// (zeros multiply like any other weights), so the timing is that of a real decode of a surface of
// that size.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace vecset::train {

struct RandomModelOptions {
  bool quick = false;              // small configs (seconds) instead of the released ones
  uint64_t seed = 0;               // torch::manual_seed before each module is built
  double sphere_radius = 0.6;      // r0 of the decoder's field, model frame
  double sphere_band = 2.01 / 63;  // half-width of the |field| < 0.95 shell, model frame
  std::string weights = "f16";     // f16 or f32 on disk (the loader converts to the run's dtype)
};

// Writes the folder (vae, transformer, image_encoder_dinov2, feature_extractor_dinov2, scheduler,
// model_index.json; no vecset_defaults.json, so the folder reads as a TripoSG download) and
// random_model.json (the options and the parameter counts) last. A folder whose random_model.json
// states the same options is left as it is. Returns random_model.json's content.
// The field's factor s for a sphere of radius r0 whose |field| < 0.95 shell is `band` wide.
double sphere_field_scale(double r0, double band);

nlohmann::json write_random_model(const std::string& dir, const RandomModelOptions& options);

}  // namespace vecset::train
