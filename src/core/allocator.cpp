#include "core/allocator.h"

#include <climits>
#include <cstdlib>
#include <cstring>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "core/log.h"

namespace vecset {

namespace {

bool user_tunes_malloc() {
  const char* t = std::getenv("GLIBC_TUNABLES");
  if (t && std::strstr(t, "malloc")) return true;
  return std::getenv("MALLOC_MMAP_THRESHOLD_") || std::getenv("MALLOC_TRIM_THRESHOLD_");
}

}  // namespace

bool keep_freed_memory_for_reuse(std::size_t bytes) {
#if defined(__GLIBC__)
  if (user_tunes_malloc()) return false;
  const int v = static_cast<int>(bytes > static_cast<std::size_t>(INT_MAX) ? INT_MAX : bytes);
  const bool ok = ::mallopt(M_MMAP_THRESHOLD, v) == 1 && ::mallopt(M_TRIM_THRESHOLD, v) == 1;
  if (!ok) log::debug("allocator: glibc refused an mmap/trim threshold of ", v, " bytes");
  return ok;
#else
  (void)bytes;
  return false;
#endif
}

void trim_freed_memory() {
#if defined(__GLIBC__)
  ::malloc_trim(0);
#endif
}

}  // namespace vecset
