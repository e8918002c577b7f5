// The allocator policy: a freed large block is reused without faulting its pages in again.
#include "core/allocator.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <optional>

#include <cstdlib>
#include <cstring>
#include <string>

#include "cli_run.h"

namespace {

long minor_faults() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

// Faults taken while one block of n bytes is allocated, written and freed.
long faults_of_one_block(std::size_t n) {
  const long before = minor_faults();
  char* p = static_cast<char*>(std::malloc(n));
  if (!p) return -1;
  std::memset(p, 1, n);
  asm volatile("" : : "r"(p) : "memory");  // the writes must happen
  std::free(p);
  return minor_faults() - before;
}

TEST(UnitAllocator, AFreedLargeBlockIsReusedWithoutNewPageFaults) {
  if (!vecset::keep_freed_memory_for_reuse()) GTEST_SKIP() << "not glibc, or tuned by the user";
  const std::size_t n = std::size_t(96) << 20;  // over glibc's largest default mmap threshold
  const long pages = static_cast<long>(n / 4096);
  faults_of_one_block(n);  // the heap grows once
  const long again = faults_of_one_block(n);
  ASSERT_GE(again, 0);
  // Without the policy every page faults again (a fresh mapping each time).
  EXPECT_LT(again, pages / 10) << again << " faults for " << pages << " pages";
}

TEST(UnitAllocator, LeavesAnAllocatorTheUserTunedAlone) {
  const char* old = std::getenv("GLIBC_TUNABLES");
  const std::string saved = old ? old : "";
  ::setenv("GLIBC_TUNABLES", "glibc.malloc.mmap_threshold=65536", 1);
  EXPECT_FALSE(vecset::keep_freed_memory_for_reuse());
  if (old)
    ::setenv("GLIBC_TUNABLES", saved.c_str(), 1);
  else
    ::unsetenv("GLIBC_TUNABLES");
}

// Sets (or with nullopt unsets) an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, std::optional<std::string> value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    if (value)
      ::setenv(name, value->c_str(), 1);
    else
      ::unsetenv(name);
  }
  ~ScopedEnv() {
    if (old_)
      ::setenv(name_, old_->c_str(), 1);
    else
      ::unsetenv(name_);
  }

 private:
  const char* name_;
  std::optional<std::string> old_;
};

// The program starts itself again under the tunables (glibc reads them only at start-up), keeps
// a user's own malloc tuning and other tunables, and VECSET_ALLOCATOR=system opts out.
TEST(E2EAllocator, TheProgramRestartsUnderTheTunablesUnlessTheUserChoseTheAllocator) {
  if (!vecset::allocator_tunables_can_apply())
    GTEST_SKIP() << "not glibc, or a sanitizer's allocator";
  {
    ScopedEnv t("GLIBC_TUNABLES", std::nullopt), a("VECSET_ALLOCATOR", std::nullopt);
    EXPECT_EQ(vecset::testing::program_allocator_policy(), "glibc tunables (huge pages)");
  }
  {
    ScopedEnv t("GLIBC_TUNABLES", "glibc.elision.enable=0"), a("VECSET_ALLOCATOR", std::nullopt);
    EXPECT_EQ(vecset::testing::program_allocator_policy(), "glibc tunables (huge pages)");
  }
  {
    ScopedEnv t("GLIBC_TUNABLES", std::nullopt), a("VECSET_ALLOCATOR", "system");
    EXPECT_EQ(vecset::testing::program_allocator_policy(), "freed blocks kept (mallopt)");
  }
  {
    ScopedEnv t("GLIBC_TUNABLES", "glibc.malloc.mmap_threshold=65536"),
        a("VECSET_ALLOCATOR", std::nullopt);
    EXPECT_EQ(vecset::testing::program_allocator_policy(), "system");
  }
}

}  // namespace
