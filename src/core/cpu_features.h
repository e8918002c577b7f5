// What this CPU's cores can do for the matrix multiplies of a forward: read from CPUID and checked
// against the state the operating system saves (XCR0), so a feature the kernel leaves off counts
// as absent. x86-64 only; elsewhere every field is false.
#pragma once

#include <string>
#include <vector>

namespace vecset {

struct CpuFeatures {
  bool avx2 = false;
  bool avx512f = false;
  bool avx512_bf16 = false;  // VDPBF16PS: bf16 dot products at twice the fp32 rate per register
  bool avx512_vnni = false;
  bool avx_vnni = false;
  bool amx_bf16 = false;  // AMX tiles (Sapphire Rapids and later)
  bool amx_int8 = false;

  // Whether bf16 matrix multiplies run natively (AVX512-BF16 or AMX-BF16): LibTorch's CPU bf16
  // GEMMs go through oneDNN's kernels for them, about 3x the fp32 rate on such cores; without them
  // bf16 is emulated and slower than fp32.
  bool native_bf16() const { return avx512_bf16 || amx_bf16; }
  // The names of the features present, in a fixed order ("avx2", "avx512f", "avx512_bf16", ...).
  std::vector<std::string> names() const;
};

// Detected once per process.
const CpuFeatures& cpu_features();

}  // namespace vecset
