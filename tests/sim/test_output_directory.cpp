// Output directories filled as a whole (io/output_directory.hpp) and writeDataset() on them, on
// real files: what may be written, the exchange that leaves nothing of an earlier set, a failed
// fill that leaves the old set, and temporary directories of dead and of live writers.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "io/errors.hpp"
#include "io/output_directory.hpp"
#include "sim/synth_cell.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::sim {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;
using io::checkOutputDirectory;
using io::replaceDirectory;

std::string readText(const fs::path& path) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// The message of the InputError `f` throws, or "" when it throws none.
template <typename F>
std::string inputError(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

int entriesIn(const fs::path& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

TEST(OutputDirectory, SaysWhyADirectoryCannotTakeASet) {
  TempDir dir;
  dir.write("file", "x");
  dir.write("full/keep.txt", "x");
  fs::create_directories(dir / "empty");
  const auto check = [](const fs::path& out, bool force) {
    return inputError([&] { checkOutputDirectory(out, force, "write into it"); });
  };
  EXPECT_EQ(check(dir / "new" / "deeper", false), "");
  EXPECT_EQ(check(dir / "empty", false), "");
  EXPECT_EQ(check(dir / "full", true), "");
  EXPECT_EQ(check(dir / "full", false),
            (dir / "full").string() + ": exists and is not empty; use --force to write into it");
  EXPECT_EQ(check(dir / "file", true), (dir / "file").string() + ": exists and is not a directory");
  EXPECT_EQ(check(dir / "file" / "x", false),
            (dir / "file" / "x").string() + ": cannot be created: " + (dir / "file").string() +
                " is a file, not a directory");
}

TEST(OutputDirectory, ReplacesTheWholeDirectoryAndLeavesNoTemporary) {
  TempDir dir;
  dir.write("set/old.txt", "old");
  dir.write("set/sub/old.txt", "old");
  replaceDirectory(dir / "set/", [](const fs::path& fresh) {
    EXPECT_EQ(entriesIn(fresh), 0);
    std::ofstream(fresh / "new.txt") << "new";
  });
  EXPECT_EQ(readText(dir / "set" / "new.txt"), "new");
  EXPECT_EQ(entriesIn(dir / "set"), 1);
  EXPECT_EQ(entriesIn(dir.path()), 1);  // no .set.tmp-XXXXXX beside it
  EXPECT_EQ(fs::status(dir / "set").permissions() & fs::perms::all,
            fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                fs::perms::others_read | fs::perms::others_exec);
  // A directory that does not exist yet, with a missing parent.
  replaceDirectory(dir / "a" / "b",
                   [](const fs::path& fresh) { std::ofstream(fresh / "x") << "x"; });
  EXPECT_EQ(readText(dir / "a" / "b" / "x"), "x");
}

TEST(OutputDirectory, AFailedFillLeavesTheOldSet) {
  TempDir dir;
  dir.write("set/old.txt", "old");
  EXPECT_THROW(replaceDirectory(dir / "set",
                                [](const fs::path& fresh) {
                                  std::ofstream(fresh / "half.txt") << "half";
                                  throw std::runtime_error("disk full");
                                }),
               std::runtime_error);
  EXPECT_EQ(readText(dir / "set" / "old.txt"), "old");
  EXPECT_EQ(entriesIn(dir / "set"), 1);
  EXPECT_EQ(entriesIn(dir.path()), 1);
}

TEST(OutputDirectory, RemovesADeadWritersTemporaryButNotALiveOnes) {
  TempDir dir;
  dir.write(".set.tmp-dead01/image.png", "x");  // its writer died: nobody holds its lock
  dir.write(".set.tmp-live01/image.png", "x");
  dir.write(".set.tmp-toolong1/keep", "x");  // not the pattern: never touched
  const int live = ::open((dir / ".set.tmp-live01").c_str(), O_RDONLY | O_DIRECTORY);
  ASSERT_GE(live, 0);
  ASSERT_EQ(::flock(live, LOCK_EX | LOCK_NB), 0);
  replaceDirectory(dir / "set", [](const fs::path&) {});
  ::close(live);
  EXPECT_FALSE(fs::exists(dir / ".set.tmp-dead01"));
  EXPECT_TRUE(fs::exists(dir / ".set.tmp-live01" / "image.png"));
  EXPECT_TRUE(fs::exists(dir / ".set.tmp-toolong1" / "keep"));
  EXPECT_TRUE(fs::is_directory(dir / "set"));
}

SyntheticCell smallCell(int samples) {
  SceneConfig config;
  config.calibration_samples = samples;
  config.validation_samples = 1;
  config.outliers = 0;
  setImageSize(config, 320, 200);
  return generateCell(config);
}

TEST(WriteDataset, ReplacesAnEarlierSetWholeAndNothingElse) {
  TempDir dir;
  const fs::path out = dir / "cell";
  writeDataset(smallCell(3), out);
  std::ofstream(out / "calibration" / "calibration.yaml") << "a result of the first set\n";
  EXPECT_NE(inputError([&] {
              writeDataset(smallCell(2), out);
            }).find("cell: exists and is not empty; use --force to replace it as a whole"),
            std::string::npos);
  EXPECT_TRUE(fs::exists(out / "calibration" / "images" / "0003.png"));

  WriteOptions replace;
  replace.replace = true;
  writeDataset(smallCell(2), out, replace);
  EXPECT_TRUE(fs::exists(out / "calibration" / "images" / "0002.png"));
  EXPECT_FALSE(fs::exists(out / "calibration" / "images" / "0003.png"));
  EXPECT_FALSE(fs::exists(out / "calibration" / "calibration.yaml"));
  EXPECT_EQ(entriesIn(dir.path()), 1);

  // A directory of other files is no earlier set: even with replace it is left alone.
  dir.write("mine/notes.txt", "keep");
  EXPECT_NE(inputError([&] {
              writeDataset(smallCell(2), dir / "mine", replace);
            }).find("mine: holds files, but no truth.yaml of pickcell-synth"),
            std::string::npos);
  EXPECT_EQ(readText(dir / "mine" / "notes.txt"), "keep");
}

}  // namespace
}  // namespace pickcell::sim
