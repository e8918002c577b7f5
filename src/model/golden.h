// Number-for-number checks against reference outputs, for any small config, from a folder laid
// out like tests/data/golden/triposg (its README describes every tensor):
//   <dir>/vae/{config.json, weights.safetensors, cases.safetensors}
//   <dir>/transformer/{config.json, weights.safetensors, cases.safetensors}
//   <dir>/manifest-{vae,transformer}.json   released-size key lists (checked on the meta device)
//
//   run_golden(dir, options) -> GoldenReport   builds each model from its config, loads it
//   strictly,
//       runs every case (VAE: "enc" encode with the given candidates and eps, decode cases such as
//       "dec"/"ae"; DiT: forward cases "a", "b", ... and the 4-step "loop" with the file's sigmas)
//       and compares every tensor the case holds. Inputs are listed, never compared; any other
//       tensor without a check ends up in `unchecked`.
//   A tensor passes when |ours - golden| <= tol + rtol |golden| everywhere, with rtol 0 unless the
//   caller sets one: the tolerance is absolute. Per group: vae.* 2e-5, *.probs 1e-5, dit.temb 1e-5,
//   dit.blocks/dit.output 5e-5, dit.cfg 5e-4, dit.loop 1e-3, vae.fps exact, structure exact.
//   (DiT block values reach about 11, so an rtol of 1e-5 would widen 5e-5 to about 1.6e-4 and let
//   the LayerNorm/RMSNorm eps mistakes of 6e-5 to 7e-5 through.)
#pragma once

#include <string>
#include <vector>

namespace vecset::model {

struct GoldenCheck {
  std::string file;   // "vae/cases.safetensors", "manifest-vae.json", ...
  std::string name;   // tensor key ("enc.moments")
  std::string group;  // tolerance group ("vae.posterior")
  double max_abs = 0;
  double tol = 0;
  bool pass = false;
  std::string note;  // shape mismatch or structural difference
};

struct GoldenGroup {
  std::string name;
  double max_abs = 0;
  double tol = 0;
  int count = 0;
  int failed = 0;
};

struct GoldenReport {
  std::vector<GoldenCheck> checks;
  std::vector<std::string> inputs;     // "file:key" used as inputs
  std::vector<std::string> unchecked;  // "file:key" neither input nor compared
  bool ok() const;
  std::vector<GoldenGroup> groups() const;  // in first-appearance order
  void append(const GoldenReport& other);
};

struct GoldenOptions {
  double rtol = 0;           // relative term on top of the group's absolute tolerance
  int64_t decode_chunk = 0;  // query chunk of the VAE decoder; 0: all queries at once
  // The models in bf16 (inputs cast as the pipeline casts them), each tensor within 2^-5 of its
  // peak magnitude or its group's fp32 tolerance, whichever is larger (bf16 keeps 8 bits).
  bool bf16 = false;
  // The yardstick of a bf16 run: fp32 arithmetic on the weights and model inputs rounded to bf16,
  // i.e. the error that bf16 storage alone causes (tolerances as with `bf16`).
  bool bf16_rounded_fp32 = false;
};

GoldenReport run_golden_vae(const std::string& dir, const GoldenOptions& options = {});
GoldenReport run_golden_transformer(const std::string& dir, const GoldenOptions& options = {});
GoldenReport run_golden_manifests(const std::string& dir);
// All of the above whose files exist; kNotFound when the folder holds none of them.
GoldenReport run_golden(const std::string& dir, const GoldenOptions& options = {});

// Tolerance of a group (see the header comment).
double golden_tolerance(const std::string& group);

}  // namespace vecset::model
