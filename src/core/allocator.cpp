#include "core/allocator.h"

#include <climits>
#include <cstdlib>
#include <cstring>
#include <string>

#include <unistd.h>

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

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitizerAllocator = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
constexpr bool kSanitizerAllocator = true;
#else
constexpr bool kSanitizerAllocator = false;
#endif
#else
constexpr bool kSanitizerAllocator = false;
#endif

bool g_kept = false;  // keep_freed_memory_for_reuse() put its policy in force

}  // namespace

std::string allocator_tunables() {
  return "glibc.malloc.mmap_threshold=1073741824:glibc.malloc.trim_threshold=1073741824:"
         "glibc.malloc.hugetlb=1";
}

bool allocator_tunables_can_apply() {
#if defined(__GLIBC__) && defined(__linux__)
  return !kSanitizerAllocator;
#else
  return false;
#endif
}

void restart_with_allocator_tunables(char** argv) {
#if defined(__GLIBC__) && defined(__linux__)
  if (!allocator_tunables_can_apply() || !argv || !argv[0] || user_tunes_malloc()) return;
  const char* choice = std::getenv("VECSET_ALLOCATOR");
  if (choice && std::strcmp(choice, "system") == 0) return;
  const char* old = std::getenv("GLIBC_TUNABLES");
  const std::string saved = old ? old : "";
  const std::string value =
      saved.empty() ? allocator_tunables() : saved + ":" + allocator_tunables();
  if (::setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
  ::execv("/proc/self/exe", argv);
  // Still here: the restart failed; go on as started.
  if (old)
    ::setenv("GLIBC_TUNABLES", saved.c_str(), 1);
  else
    ::unsetenv("GLIBC_TUNABLES");
#else
  (void)argv;
#endif
}

std::string allocator_policy_in_force() {
  const char* t = std::getenv("GLIBC_TUNABLES");
  if (t && std::strstr(t, allocator_tunables().c_str())) return "glibc tunables (huge pages)";
  if (g_kept) return "freed blocks kept (mallopt)";
  return "system";
}

bool keep_freed_memory_for_reuse(std::size_t bytes) {
#if defined(__GLIBC__)
  if (user_tunes_malloc()) return false;
  const int v = static_cast<int>(bytes > static_cast<std::size_t>(INT_MAX) ? INT_MAX : bytes);
  const bool ok = ::mallopt(M_MMAP_THRESHOLD, v) == 1 && ::mallopt(M_TRIM_THRESHOLD, v) == 1;
  if (!ok) log::debug("allocator: glibc refused an mmap/trim threshold of ", v, " bytes");
  g_kept = g_kept || ok;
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
