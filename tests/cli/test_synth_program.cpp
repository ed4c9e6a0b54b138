// pickcell-synth as a new user meets it, through the real binary (beside the pickcell binary):
// the messages for a board it cannot draw, an --out that is a file and a default that must follow
// --samples, and a second run into the same directory, which needs --force and then leaves
// nothing of the first set.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/run_pickcell.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::testing {
namespace {

namespace fs = std::filesystem;

// The real pickcell-synth (test_cli depends on it).
RunResult runSynth(const std::vector<std::string>& args) {
  const fs::path binary = PICKCELL_SYNTH_BINARY;
  EXPECT_TRUE(fs::exists(binary)) << binary << " is not built";
  TempDir io("pickcell-synth-run");
  std::vector<std::string> argv_text = {binary.string()};
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(::open((io / "out").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600), STDOUT_FILENO);
    ::dup2(::open((io / "err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600), STDERR_FILENO);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, readFile(io / "out"), readFile(io / "err")};
}

// A small, quick set: 320 x 200 images.
std::vector<std::string> small(const fs::path& out, const std::string& samples,
                               std::vector<std::string> extra = {}) {
  std::vector<std::string> args = {"--out", out.string(), "--samples", samples,    "--validation",
                                   "1",     "--width",    "320",       "--height", "200"};
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

TEST(SynthProgram, ABoardItCannotDrawIsNamedWithTheOption) {
  TempDir dir;
  dir.write("tag.yaml", "type: apriltag\nfamily: 36h11\nsize_mm: 50\nid: 0\n");
  const std::string tag = (dir / "tag.yaml").string();
  const RunResult r = runSynth(small(dir / "out", "3", {"--target", tag}));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err.rfind("pickcell-synth: error: --target " + tag +
                            ": type apriltag cannot be rendered; pickcell's renderer draws circle "
                            "grids, chessboards and ChArUco boards\n",
                        0),
            0u)
      << r.err;
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(SynthProgram, AnOutThatIsAFileSaysSoOnce) {
  TempDir dir;
  dir.write("file", "x");
  RunResult r = runSynth(small(dir / "file", "3"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "pickcell-synth: error: " + (dir / "file").string() +
                       ": exists and is not a directory\n");
  r = runSynth(small(dir / "file" / "set", "3"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "pickcell-synth: error: " + (dir / "file" / "set").string() +
                       ": cannot be created: " + (dir / "file").string() +
                       " is a file, not a directory\n");
  EXPECT_EQ(readFile(dir / "file"), "x");
}

TEST(SynthProgram, TheOutliersDefaultFollowsTheSamples) {
  TempDir dir;
  RunResult r = runSynth(small(dir / "two", "2"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("wrote 2 calibration and 1 validation samples (0 outliers)"),
            std::string::npos)
      << r.out;
  r = runSynth(small(dir / "three", "3"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("(1 outlier) to "), std::string::npos) << r.out;
  r = runSynth(small(dir / "six", "6"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("(2 outliers)"), std::string::npos) << r.out;
  // Given explicitly, it must fit.
  r = runSynth(small(dir / "bad", "2", {"--outliers", "3"}));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--outliers is 3, expected at most --samples (2)"), std::string::npos)
      << r.err;
}

TEST(SynthProgram, ASecondRunNeedsForceAndLeavesNothingOfTheFirst) {
  TempDir dir;
  const fs::path out = dir / "cell";
  ASSERT_EQ(runSynth(small(out, "4")).exit_code, 0);
  dir.write("cell/calibration/calibration.yaml", "from the first set\n");
  dir.write("cell/calibration/calibration.detections.json", "{}\n");

  RunResult r = runSynth(small(out, "2"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("cell: exists and is not empty; use --force to replace it as a whole"),
            std::string::npos)
      << r.err;
  EXPECT_TRUE(fs::exists(out / "calibration" / "images" / "0004.png"));

  r = runSynth(small(out, "2", {"--force"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out / "calibration" / "images" / "0002.png"));
  for (const char* stale :
       {"images/0003.png", "images/0004.png", "calibration.yaml", "calibration.detections.json"}) {
    EXPECT_FALSE(fs::exists(out / "calibration" / stale)) << stale;
  }
  int beside = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++beside;
  EXPECT_EQ(beside, 1);  // no temporary directory left next to it
}

}  // namespace
}  // namespace pickcell::testing
