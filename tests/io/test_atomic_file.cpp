// The atomic file writer: replacement, failure without damage, and removal of the temporary files
// a killed writer leaves behind (and only those).
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::io {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::TempDir;

std::string readText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::set<std::string> namesIn(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

// A temporary file as a writer creates it: the same pattern, the same call.
fs::path makeTemporary(const fs::path& target, const std::string& content) {
  std::string name = (target.parent_path() / (temporaryNamePrefix(target) + "XXXXXX")).string();
  const int fd = ::mkstemp(name.data());
  EXPECT_GE(fd, 0);
  EXPECT_EQ(::write(fd, content.data(), content.size()), static_cast<ssize_t>(content.size()));
  ::close(fd);
  return name;
}

TEST(AtomicFile, CreatesAndReplacesKeepingPermissions) {
  TempDir dir;
  const fs::path file = dir / "c.yaml";
  writeFileAtomically(file, "first\n");
  EXPECT_EQ(readText(file), "first\n");
  EXPECT_EQ(fs::status(file).permissions(), fs::perms(0644));
  fs::permissions(file, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  writeFileAtomically(file, std::string("second\0line\n", 12));
  EXPECT_EQ(readText(file), std::string("second\0line\n", 12));
  EXPECT_EQ(fs::status(file).permissions(),
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  EXPECT_EQ(namesIn(dir.path()), std::set<std::string>{"c.yaml"});
}

TEST(AtomicFile, RefusesAMissingDirectoryOrADirectoryTarget) {
  TempDir dir;
  try {
    writeFileAtomically(dir / "missing" / "c.yaml", "x");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), (dir / "missing" / "c.yaml").string());
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
  fs::create_directory(dir / "adir");
  EXPECT_THROW(writeFileAtomically(dir / "adir", "x"), InputError);
  EXPECT_TRUE(fs::is_directory(dir / "adir"));
  EXPECT_TRUE(fs::is_empty(dir / "adir"));
}

// The write itself fails half-way (the file size limit: EFBIG, as on a full disk): the old file
// is whole and no temporary file is left.
TEST(AtomicFile, AFailedWriteLeavesTheOldFileWhole) {
  TempDir dir;
  const fs::path file = dir / "c.yaml";
  writeFileAtomically(file, "old content\n");
  struct rlimit saved {};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  struct sigaction ignore {};
  struct sigaction previous {};
  ignore.sa_handler = SIG_IGN;
  ASSERT_EQ(::sigaction(SIGXFSZ, &ignore, &previous), 0);  // else the signal ends the test
  struct rlimit small = saved;
  small.rlim_cur = 4096;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string error;
  try {
    writeFileAtomically(file, std::string(1 << 20, 'x'));
  } catch (const InputError& e) {
    error = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &saved);
  ::sigaction(SIGXFSZ, &previous, nullptr);
  EXPECT_NE(error.find("cannot be written: write failed"), std::string::npos) << error;
  EXPECT_EQ(readText(file), "old content\n");
  EXPECT_EQ(namesIn(dir.path()), std::set<std::string>{"c.yaml"});
}

TEST(AtomicFile, RemovesTheTemporaryFileOfAKilledWriter) {
  TempDir dir;
  const fs::path file = dir / "c.yaml";
  writeFileAtomically(file, "old\n");
  const fs::path stale = makeTemporary(file, "half a fi");
  ASSERT_TRUE(fs::exists(stale));
  // Look-alikes that are not ours for this target stay.
  const std::set<std::string> others = {".c.yaml.tmp-abc12",  ".c.yaml.tmp-abc1234",
                                        ".c.yaml.tmp-abc12!", "c.yaml.tmp-abc123",
                                        ".d.yaml.tmp-abc123", ".c.yaml.tmp-abc123~"};
  for (const auto& name : others) std::ofstream(dir / name) << "keep";
  fs::create_directory(dir / ".c.yaml.tmp-dir123");

  writeFileAtomically(file, "new\n");
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_EQ(readText(file), "new\n");
  std::set<std::string> expected = others;
  expected.insert({"c.yaml", ".c.yaml.tmp-dir123"});
  EXPECT_EQ(namesIn(dir.path()), expected);
}

// A temporary file that its writer still holds (locked) is not stale.
TEST(AtomicFile, LeavesTheTemporaryFileOfALiveWriterAlone) {
  TempDir dir;
  const fs::path file = dir / "c.yaml";
  const fs::path live = makeTemporary(file, "being written");
  const int fd = ::open(live.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX), 0);
  writeFileAtomically(file, "mine\n");
  EXPECT_TRUE(fs::exists(live));
  EXPECT_EQ(readText(live), "being written");
  ::close(fd);  // the writer is gone: now it is stale
  writeFileAtomically(file, "again\n");
  EXPECT_FALSE(fs::exists(live));
  EXPECT_EQ(readText(file), "again\n");
}

// kill -9 in the middle of a write (as of `pickcell calibrate` killed while writing its file):
// the writer dies with its temporary file half written and nothing cleans up after it. The
// target is untouched, and the next write to it removes the leftover.
TEST(AtomicFile, AWriterKilledMidWriteLeavesTheOldFileAndTheNextWriteRemovesItsTemporary) {
  TempDir dir;
  const fs::path file = dir / "calibration.yaml";
  writeFileAtomically(file, "old content\n");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // Past 4 KiB the kernel raises SIGXFSZ inside write(); its handler is the kill -9.
    struct sigaction kill_self {};
    kill_self.sa_handler = [](int) { ::raise(SIGKILL); };
    ::sigaction(SIGXFSZ, &kill_self, nullptr);
    struct rlimit small {};
    ::getrlimit(RLIMIT_FSIZE, &small);
    small.rlim_cur = 4096;
    ::setrlimit(RLIMIT_FSIZE, &small);
    try {
      writeFileAtomically(file, std::string(1 << 20, 'x'));
    } catch (...) {
    }
    ::_exit(0);  // not reached when the kill works
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "status " << status;
  EXPECT_EQ(readText(file), "old content\n");
  std::set<std::string> left = namesIn(dir.path());
  left.erase("calibration.yaml");
  ASSERT_EQ(left.size(), 1u) << "the killed writer left no temporary file";
  const std::string temporary = *left.begin();
  EXPECT_EQ(temporary.rfind(temporaryNamePrefix(file), 0), 0u) << temporary;
  EXPECT_EQ(fs::file_size(dir / temporary), 4096u);

  writeFileAtomically(file, "new content\n");
  EXPECT_EQ(readText(file), "new content\n");
  EXPECT_EQ(namesIn(dir.path()), std::set<std::string>{"calibration.yaml"});
}

// The directory is flushed after the rename, so the rename survives a power loss. Shown by making
// that flush impossible: with one free file descriptor (the limit), the temporary file takes it,
// opening the directory then fails, and the error says the content is in place but not durable.
TEST(AtomicFile, TheDirectoryIsFlushedAfterTheRename) {
  TempDir dir;
  const fs::path file = dir / "c.yaml";
  writeFileAtomically(file, "old\n");
  const int lowest_free = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  ASSERT_GE(lowest_free, 0);
  ::close(lowest_free);
  struct rlimit saved {};
  ASSERT_EQ(::getrlimit(RLIMIT_NOFILE, &saved), 0);
  struct rlimit one_free = saved;
  one_free.rlim_cur = static_cast<rlim_t>(lowest_free) + 1;
  ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &one_free), 0);
  std::string error;
  try {
    writeFileAtomically(file, "new\n");
  } catch (const InputError& e) {
    error = e.what();
  }
  ::setrlimit(RLIMIT_NOFILE, &saved);
  EXPECT_NE(error.find("was replaced, but flushing directory '" + dir.path().string() + "' failed"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("may not survive a power loss"), std::string::npos) << error;
  EXPECT_EQ(readText(file), "new\n");  // renamed before the flush
  EXPECT_EQ(namesIn(dir.path()), std::set<std::string>{"c.yaml"});
}

TEST(AtomicFile, TemporaryNamePrefix) {
  EXPECT_EQ(temporaryNamePrefix("/a/b/calibration.yaml"), ".calibration.yaml.tmp-");
  EXPECT_EQ(temporaryNamePrefix("poses.csv"), ".poses.csv.tmp-");
}

TEST(ExchangeDurably, ExchangesBothRenamesOneAndLeavesNeither) {
  TempDir t;
  t.write("a/file", "a");
  t.write("b/file", "b");
  exchangeDurably(t / "a", t / "b");
  EXPECT_EQ(readText(t / "a" / "file"), "b");
  EXPECT_EQ(readText(t / "b" / "file"), "a");
  removeTree(t / "b");
  EXPECT_FALSE(fs::exists(t / "b"));
  exchangeDurably(t / "a", t / "b");  // only one: renamed
  EXPECT_FALSE(fs::exists(t / "a"));
  EXPECT_EQ(readText(t / "b" / "file"), "b");
  exchangeDurably(t / "x", t / "y");  // neither: nothing
  EXPECT_FALSE(fs::exists(t / "x"));
  EXPECT_FALSE(fs::exists(t / "y"));
  removeTree(t / "missing");  // nothing to remove: no error
}

}  // namespace
}  // namespace pickcell::io
