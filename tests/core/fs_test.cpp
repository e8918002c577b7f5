// Writes that fail part-way (a full disk, a file-size limit, a folder that cannot be written): a
// vecset::Error that names the file and the system's reason, no file under the final name, no
// temporary left beside it, and an existing file of that name unchanged.
#include "core/fs.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/error.h"

namespace {
namespace stdfs = std::filesystem;

std::string fresh_dir(const std::string& name) {
  const auto dir = stdfs::temp_directory_path() / ("vecset_fs_test_" + name);
  stdfs::remove_all(dir);
  stdfs::create_directories(dir);
  return dir.string();
}

std::vector<std::string> names_in(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : stdfs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  return out;
}

// Runs `f` in a child whose files may not grow past `limit` bytes (RLIMIT_FSIZE, with SIGXFSZ
// ignored, so that a write past it fails with EFBIG as on a full disk). Returns the message of the
// vecset::Error it threw, or "no error" / "other exception".
std::string in_child_with_file_limit(rlim_t limit, const std::function<void()>& f) {
  int fd[2];
  if (::pipe(fd) != 0) return "pipe failed";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fd[0]);
    std::signal(SIGXFSZ, SIG_IGN);
    struct rlimit rl {};
    rl.rlim_cur = rl.rlim_max = limit;
    ::setrlimit(RLIMIT_FSIZE, &rl);
    std::string report = "no error";
    try {
      f();
    } catch (const vecset::Error& e) {
      report = e.what();
    } catch (...) {
      report = "other exception";
    }
    const ssize_t n = ::write(fd[1], report.data(), report.size());
    ::_exit(n < 0 ? 1 : 0);
  }
  ::close(fd[1]);
  std::string out;
  char buf[512];
  for (ssize_t n; (n = ::read(fd[0], buf, sizeof buf)) > 0;) out.append(buf, size_t(n));
  ::close(fd[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return out;
}

TEST(UnitFs, AWriteThatRunsOutOfSpaceNamesTheCauseAndLeavesNothing) {
  const std::string dir = fresh_dir("fsize");
  const std::string path = dir + "/result.glb";
  const std::vector<char> big(1 << 20, 'x');
  const std::string message = in_child_with_file_limit(
      64 << 10, [&] { vecset::fs::write_bytes_atomic(path, big.data(), big.size()); });
  EXPECT_NE(message.find("cannot write " + path + " (1048576 bytes): File too large"),
            std::string::npos)
      << message;
  EXPECT_TRUE(names_in(dir).empty()) << names_in(dir).front();
  // A file already under that name is left as it was.
  vecset::fs::write_text_atomic(path, "kept");
  in_child_with_file_limit(64 << 10,
                           [&] { vecset::fs::write_bytes_atomic(path, big.data(), big.size()); });
  EXPECT_EQ(vecset::fs::read_text(path, "kept file"), "kept");
  EXPECT_EQ(names_in(dir), std::vector<std::string>{"result.glb"});
  // Under the limit the same call writes the whole file.
  EXPECT_EQ(in_child_with_file_limit(
                4 << 20, [&] { vecset::fs::write_bytes_atomic(path, big.data(), big.size()); }),
            "no error");
  EXPECT_EQ(stdfs::file_size(path), big.size());
}

TEST(UnitFs, AFolderThatCannotBeWrittenIsNamed) {
  const std::string dir = fresh_dir("notadir");
  // A file where the output's folder should be: no user, root included, can write under it.
  vecset::fs::write_text_atomic(dir + "/blocker", "a file");
  try {
    vecset::fs::write_text_atomic(dir + "/blocker/out.json", "{}");
    ADD_FAILURE() << "wrote under a file";
  } catch (const vecset::Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/blocker/out.json"), std::string::npos) << e.what();
  }
  EXPECT_EQ(vecset::fs::read_text(dir + "/blocker", "blocker"), "a file");
  EXPECT_EQ(names_in(dir), std::vector<std::string>{"blocker"});
}

}  // namespace
