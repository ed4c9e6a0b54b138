// Headless Chromium (Debian's `chromium`) for the browser tests: find it, load a page with its
// DOM dumped after the scripts ran, a screenshot and the browser's log (with the page's console
// messages) kept under the build directory as test artefacts, killed after a time limit; and
// the two DOM look-ups the tests use.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "support/temp_dir.hpp"

namespace pickcell::testing {

/// The GTEST_SKIP message when chromium is not installed.
inline constexpr const char* kNoChromium =
    "chromium is not installed (Debian: apt-get install chromium; tests/setup-debian.sh installs "
    "it): the page was not loaded in a browser";

inline std::optional<std::filesystem::path> findChromium() {
  if (access("/usr/bin/chromium", X_OK) == 0) return std::filesystem::path("/usr/bin/chromium");
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    for (const char* name : {"chromium", "chromium-browser"}) {
      const std::filesystem::path candidate = std::filesystem::path(dir) / name;
      if (access(candidate.c_str(), X_OK) == 0) return candidate;
    }
  }
  return std::nullopt;
}

/// Build directory artefacts: next to bin/, where the test binaries are.
inline std::filesystem::path artefactDirectory() {
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe");
  const std::filesystem::path dir = exe.parent_path().parent_path() / "test-artefacts";
  std::filesystem::create_directories(dir);
  return dir;
}

inline std::string readArtefact(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

struct ChildRun {
  int exit_code = -1;
  bool timed_out = false;
};

/// Runs `argv` in its own process group with stdout and stderr to files; the group is killed
/// after `limit` (the browser's helper processes go with it).
inline ChildRun runWithLimit(const std::vector<std::string>& argv, const std::filesystem::path& out,
                             const std::filesystem::path& err, std::chrono::seconds limit) {
  std::vector<std::string> args = argv;
  std::vector<char*> c_args;
  for (auto& a : args) c_args.push_back(a.data());
  c_args.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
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
  if (!run.timed_out && WIFEXITED(status)) run.exit_code = WEXITSTATUS(status);
  return run;
}

struct PageOptions {
  int width = 412;  ///< a phone's
  int height = 915;
  int virtual_time_ms = 3000;  ///< for the page's scripts and timers
};

struct PageLoad {
  int exit_code = -1;
  bool timed_out = false;
  std::string dom;  ///< the DOM after the scripts ran (--dump-dom)
  std::string log;  ///< Chromium's stderr: with --enable-logging, every console message
  std::filesystem::path screenshot;  ///< artefacts/NAME.png
};

/// Loads `url` in headless Chromium with a fresh profile; the DOM, log and screenshot are kept
/// as artefactDirectory()/NAME.dom.html, NAME.chromium.log and NAME.png.
inline PageLoad loadPage(const std::filesystem::path& chromium, const std::string& url,
                         const std::string& name, const PageOptions& options = {}) {
  const std::filesystem::path artefacts = artefactDirectory();
  TempDir profile("pickcell-chromium");
  const std::filesystem::path dom = artefacts / (name + ".dom.html");
  const std::filesystem::path log = artefacts / (name + ".chromium.log");
  PageLoad page;
  page.screenshot = artefacts / (name + ".png");
  std::error_code ec;
  std::filesystem::remove(page.screenshot, ec);
  const ChildRun run = runWithLimit(
      {chromium.string(), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
       "--no-default-browser-check", "--disable-extensions", "--disable-background-networking",
       "--disable-component-update", "--disable-sync", "--enable-logging=stderr", "--v=0",
       "--user-data-dir=" + profile.path().string(),
       "--window-size=" + std::to_string(options.width) + "," + std::to_string(options.height),
       "--virtual-time-budget=" + std::to_string(options.virtual_time_ms),
       "--screenshot=" + page.screenshot.string(), "--dump-dom", url},
      dom, log, std::chrono::seconds(90));
  page.exit_code = run.exit_code;
  page.timed_out = run.timed_out;
  page.dom = readArtefact(dom);
  page.log = readArtefact(log);
  return page;
}

/// The start tag of the element with `id`, or "".
inline std::string startTag(const std::string& dom, const std::string& id) {
  std::smatch m;
  return std::regex_search(dom, m, std::regex("<[a-z]+ [^>]*id=\"" + id + "\"[^>]*>")) ? m.str()
                                                                                       : "";
}

/// The text directly inside the element with `id`, or "".
inline std::string elementText(const std::string& dom, const std::string& id) {
  std::smatch m;
  return std::regex_search(dom, m, std::regex("id=\"" + id + "\"[^>]*>([^<]*)<")) ? m[1].str()
                                                                                 : "";
}

}  // namespace pickcell::testing
