// The status page in a real browser: headless Chromium (Debian's `chromium`)
// loads "/" from a status server fed with a fixed snapshot and real PNG
// records, runs the page's script, and the DOM it rendered is checked (state,
// counts, the image loaded at its natural size). The screenshot, at a phone's
// width, is kept under the build directory as a test artefact. Skipped only
// when chromium is not installed.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "status_fixture.hpp"
#include "support/run_pickcell.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;

std::optional<fs::path> findChromium() {
  if (access("/usr/bin/chromium", X_OK) == 0)
    return fs::path("/usr/bin/chromium"); // Debian's
  const char *path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    for (const char *name : {"chromium", "chromium-browser"}) {
      const fs::path candidate = fs::path(dir) / name;
      if (access(candidate.c_str(), X_OK) == 0)
        return candidate;
    }
  }
  return std::nullopt;
}

// Build directory artefacts: next to bin/, where the test binaries are.
fs::path artefactDirectory() {
  const fs::path exe = fs::read_symlink("/proc/self/exe");
  const fs::path dir = exe.parent_path().parent_path() / "test-artefacts";
  fs::create_directories(dir);
  return dir;
}

struct ChildRun {
  int exit_code = -1;
  bool timed_out = false;
};

// Runs `argv` with stdout and stderr to files, killed after `limit`.
ChildRun runWithLimit(const std::vector<std::string> &argv, const fs::path &out,
                      const fs::path &err, std::chrono::seconds limit) {
  std::vector<std::string> args = argv;
  std::vector<char *> c_args;
  for (auto &a : args)
    c_args.push_back(a.data());
  c_args.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0); // its own group: the browser's helper processes go with it
    const int out_fd = open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    const int err_fd = open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    dup2(out_fd, STDOUT_FILENO);
    dup2(err_fd, STDERR_FILENO);
    execv(c_args[0], c_args.data());
    _exit(127);
  }
  ChildRun run;
  const auto end = std::chrono::steady_clock::now() + limit;
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > end) {
      run.timed_out = true;
      kill(-pid, SIGKILL);
      waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (!run.timed_out && WIFEXITED(status))
    run.exit_code = WEXITSTATUS(status);
  return run;
}

// The start tag of the element with `id`, or "".
std::string startTag(const std::string &dom, const std::string &id) {
  std::smatch m;
  return std::regex_search(dom, m,
                           std::regex("<[a-z]+ [^>]*id=\"" + id + "\"[^>]*>"))
             ? m.str()
             : "";
}

std::string elementText(const std::string &dom, const std::string &id) {
  std::smatch m;
  return std::regex_search(dom, m,
                           std::regex("id=\"" + id + "\"[^>]*>([^<]*)<"))
             ? m[1].str()
             : "";
}

TEST(StatusPageBrowser, ChromiumRendersTheSnapshot) {
  const auto chromium = findChromium();
  if (!chromium) {
    GTEST_SKIP()
        << "chromium is not installed (Debian: apt-get install chromium; "
           "tests/setup-debian.sh installs it): the page was not loaded in a "
           "browser";
  }
  testing::StatusFixture f;
  auto &server = f.start();
  const fs::path artefacts = artefactDirectory();
  const fs::path screenshot = artefacts / "status-page.png";
  fs::remove(screenshot);
  pickcell::testing::TempDir profile("pickcell-chromium");
  const std::string url =
      "http://127.0.0.1:" + std::to_string(server.port()) + "/";
  const ChildRun run = runWithLimit(
      {chromium->string(), "--headless", "--no-sandbox", "--disable-gpu",
       "--no-first-run", "--no-default-browser-check", "--disable-extensions",
       "--disable-background-networking", "--disable-component-update",
       "--disable-sync", "--user-data-dir=" + profile.path().string(),
       "--window-size=412,915", "--virtual-time-budget=3000",
       "--screenshot=" + screenshot.string(), "--dump-dom", url},
      artefacts / "status-page.dom.html",
      artefacts / "status-page.chromium.log", std::chrono::seconds(90));
  const std::string dom =
      pickcell::testing::readFile(artefacts / "status-page.dom.html");
  ASSERT_FALSE(run.timed_out) << "chromium did not finish; see " << artefacts;
  ASSERT_EQ(run.exit_code, 0)
      << pickcell::testing::readFile(artefacts / "status-page.chromium.log");

  // The script ran and rendered what /status.json said.
  std::smatch updates;
  ASSERT_TRUE(std::regex_search(
      dom, updates, std::regex("<body[^>]*data-updates=\"([0-9]+)\"")))
      << dom.substr(0, 2000);
  EXPECT_GE(std::stoi(updates[1].str()), 1);
  EXPECT_NE(dom.find("data-online=\"1\""), std::string::npos);
  EXPECT_EQ(elementText(dom, "state"), "fault");
  EXPECT_NE(startTag(dom, "state").find("class=\"fault\""), std::string::npos);
  EXPECT_EQ(elementText(dom, "fault"), "camera_fault");
  EXPECT_EQ(elementText(dom, "fault-reason"), "grab timed out after 2000 ms");
  EXPECT_NE(dom.find("data-result=\"success\" data-count=\"7\""),
            std::string::npos);
  EXPECT_NE(dom.find("data-result=\"target_not_found\" data-count=\"1\""),
            std::string::npos);
  EXPECT_NE(dom.find("data-result=\"camera_fault\" data-count=\"1\""),
            std::string::npos);
  EXPECT_EQ(elementText(dom, "cycles"), "9");
  EXPECT_EQ(elementText(dom, "p50"), "35.0 ms");
  EXPECT_EQ(elementText(dom, "p99"), "2000.0 ms");
  EXPECT_EQ(elementText(dom, "modbus-clients"), "2");
  EXPECT_EQ(elementText(dom, "records-dropped"), "3");
  EXPECT_EQ(elementText(dom, "cal-verdict"), "ok");
  EXPECT_EQ(elementText(dom, "cal-created"), "2024-05-17T08:30:00Z");
  // The overlay PNG loaded in the browser, at the size the file has.
  const std::string image = startTag(dom, "last-image");
  EXPECT_NE(image.find("src=\"/records/00000009.overlay.png\""),
            std::string::npos)
      << image;
  EXPECT_NE(image.find("data-natural-width=\"64\""), std::string::npos)
      << image;
  EXPECT_NE(image.find("data-natural-height=\"48\""), std::string::npos)
      << image;
  EXPECT_EQ(image.find("hidden"), std::string::npos) << image;
  EXPECT_NE(dom.find("<img src=\"/records/00000008.overlay.png\""),
            std::string::npos);

  const cv::Mat shot = cv::imread(screenshot.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(shot.empty()) << "no screenshot at " << screenshot;
  EXPECT_EQ(shot.cols, 412);
  std::cout << "screenshot: " << screenshot.string() << "\n";
}

} // namespace
} // namespace pickcell::service
