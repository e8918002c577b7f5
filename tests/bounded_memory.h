// Runs a call in a child process whose address space may grow by at most `headroom_mb` over the
// parent's, and reports how it ended: a vecset::Error (with its code and message), a failed
// allocation, another exception, or no exception. For the hostile-input tests: a reader that
// allocates for a declared size before checking it fails here with kBadAlloc instead of passing.
#pragma once

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <functional>
#include <new>
#include <string>

#include "core/error.h"

namespace vecset::testing {

enum class BoundedEnd { kError, kBadAlloc, kOtherException, kNoException, kCrashed };

struct BoundedRun {
  BoundedEnd end = BoundedEnd::kCrashed;
  int code = 0;         // the vecset::Error's code (kError)
  std::string message;  // its message
};

inline BoundedRun run_with_bounded_memory(const std::function<void()>& f, long headroom_mb = 256) {
  long pages = 0;
  if (FILE* statm = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(statm, "%ld", &pages) != 1) pages = 0;
    std::fclose(statm);
  }
  const unsigned long long limit =
      static_cast<unsigned long long>(pages) * ::sysconf(_SC_PAGESIZE) +
      (static_cast<unsigned long long>(headroom_mb) << 20);
  int fd[2];
  BoundedRun out;
  if (::pipe(fd) != 0) return out;
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fd[0]);
    struct rlimit rl {};
    rl.rlim_cur = rl.rlim_max = limit;
    ::setrlimit(RLIMIT_AS, &rl);
    std::string report;
    int status = 0;
    try {
      f();
      status = 3;
    } catch (const Error& e) {
      report = std::to_string(static_cast<int>(e.code())) + " " + e.what();
      status = 0;
    } catch (const std::bad_alloc&) {
      status = 1;
    } catch (...) {
      status = 2;
    }
    if (!report.empty() && ::write(fd[1], report.data(), report.size()) < 0) status = 4;
    ::close(fd[1]);
    ::_exit(status);
  }
  ::close(fd[1]);
  std::string got;
  char buf[4096];
  ssize_t n = 0;
  while ((n = ::read(fd[0], buf, sizeof buf)) > 0) got.append(buf, static_cast<size_t>(n));
  ::close(fd[0]);
  int st = 0;
  ::waitpid(pid, &st, 0);
  if (!WIFEXITED(st)) return out;
  switch (WEXITSTATUS(st)) {
    case 0: {
      out.end = BoundedEnd::kError;
      const size_t space = got.find(' ');
      out.code = std::atoi(got.substr(0, space).c_str());
      out.message = space == std::string::npos ? "" : got.substr(space + 1);
      break;
    }
    case 1:
      out.end = BoundedEnd::kBadAlloc;
      break;
    case 2:
      out.end = BoundedEnd::kOtherException;
      break;
    case 3:
      out.end = BoundedEnd::kNoException;
      break;
    default:
      break;
  }
  return out;
}

// The call must end in a vecset::Error with `code` whose message contains `needle`, without
// growing its address space by more than `headroom_mb`.
#define VECSET_EXPECT_REFUSED_WITHIN(f, headroom_mb, code_, needle)                                \
  do {                                                                                             \
    const auto _run = ::vecset::testing::run_with_bounded_memory(f, headroom_mb);                  \
    EXPECT_EQ(static_cast<int>(_run.end), static_cast<int>(::vecset::testing::BoundedEnd::kError)) \
        << "0 error, 1 allocation failed, 2 other exception, 3 no exception, 4 crashed";           \
    EXPECT_EQ(_run.code, static_cast<int>(code_)) << _run.message;                                 \
    EXPECT_NE(_run.message.find(needle), std::string::npos) << _run.message;                       \
  } while (0)

}  // namespace vecset::testing
