#include "core/cpu_features.h"

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

#include <cstdint>

namespace vecset {

namespace {

#if defined(__x86_64__) || defined(__i386__)
bool cpuid(unsigned leaf, unsigned subleaf, unsigned r[4]) {
  if (static_cast<unsigned>(__get_cpuid_max(0, nullptr)) < leaf) return false;
  __cpuid_count(leaf, subleaf, r[0], r[1], r[2], r[3]);
  return true;
}

uint64_t xcr0() {
  uint32_t lo = 0, hi = 0;
  __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
  return (uint64_t(hi) << 32) | lo;
}

CpuFeatures detect() {
  CpuFeatures f;
  unsigned r[4] = {0, 0, 0, 0};
  if (!cpuid(1, 0, r)) return f;
  const bool osxsave = (r[2] >> 27) & 1u;
  if (!osxsave) return f;
  const uint64_t x = xcr0();
  const bool ymm = (x & 0x6) == 0x6;            // SSE and AVX state
  const bool zmm = ymm && (x & 0xe0) == 0xe0;   // opmask, ZMM_Hi256, Hi16_ZMM
  const bool tiles = (x & 0x60000) == 0x60000;  // XTILECFG, XTILEDATA
  if (!cpuid(7, 0, r)) return f;
  const unsigned ebx7 = r[1], ecx7 = r[2], edx7 = r[3];
  f.avx2 = ymm && ((ebx7 >> 5) & 1u);
  f.avx512f = zmm && ((ebx7 >> 16) & 1u);
  f.avx512_vnni = f.avx512f && ((ecx7 >> 11) & 1u);
  f.amx_bf16 = tiles && ((edx7 >> 22) & 1u);
  f.amx_int8 = tiles && ((edx7 >> 25) & 1u);
  if (cpuid(7, 1, r)) {
    f.avx_vnni = ymm && ((r[0] >> 4) & 1u);
    f.avx512_bf16 = f.avx512f && ((r[0] >> 5) & 1u);
  }
  return f;
}
#else
CpuFeatures detect() {
  return {};
}
#endif

}  // namespace

std::vector<std::string> CpuFeatures::names() const {
  std::vector<std::string> n;
  const std::pair<bool, const char*> all[] = {{avx2, "avx2"},
                                              {avx512f, "avx512f"},
                                              {avx512_bf16, "avx512_bf16"},
                                              {avx512_vnni, "avx512_vnni"},
                                              {avx_vnni, "avx_vnni"},
                                              {amx_bf16, "amx_bf16"},
                                              {amx_int8, "amx_int8"}};
  for (const auto& [on, name] : all)
    if (on) n.emplace_back(name);
  return n;
}

const CpuFeatures& cpu_features() {
  static const CpuFeatures f = detect();
  return f;
}

}  // namespace vecset
