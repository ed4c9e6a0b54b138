// `pickcell status`: against a real HTTP server on loopback (cpp-httplib's, serving what
// pickcelld's /status.json serves), the summary and --json output, and the exit codes when no
// server answers or the answer is not a pickcell status.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "cli/status_command.hpp"
#include "support/run_pickcell.hpp"

// Last: it brings <resolv.h>, whose `_res` macro breaks Eigen's headers included after it.
#include <httplib.h>

namespace pickcell::cli {
namespace {

constexpr const char* kStatus = R"({
  "version": "0.1.0", "state": "fault", "fault": "camera_fault",
  "fault_reason": "grab timed out after 2000 ms",
  "calibration": {"active": true, "created": "2024-05-17T08:30:00Z", "verdict": "ok",
                  "sigma_mm": 0.085, "sigma_deg": 0.0017,
                  "file": "/var/lib/pickcell/calibration.yaml"},
  "counts": {"camera_fault": 1, "success": 7, "target_not_found": 1}, "cycles": 9,
  "cycle_ms": {"p50": 35.0, "p99": 2000.0}, "modbus_clients": 2, "heartbeat": 4242,
  "records_dropped": 3, "last_image": "00000009", "last_overlay": "00000009.overlay",
  "last_failures": ["00000009.overlay"]
}
)";

// A server on a free loopback port answering /status.json with `body`.
class FakeStatusServer {
 public:
  explicit FakeStatusServer(std::string body, int status = 200) {
    std::signal(SIGPIPE, SIG_IGN);
    server_.Get("/status.json", [body, status](const httplib::Request&, httplib::Response& res) {
      res.status = status;
      res.set_content(body, "application/json");
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~FakeStatusServer() {
    server_.stop();
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }

 private:
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
};

struct Output {
  int code = -1;
  std::string out;
  std::string err;
};

Output status(const std::vector<std::string>& args) {
  std::ostringstream out, err;
  const Console console{out, err};
  Output o;
  try {
    o.code = runStatus(io::parseArgs(statusSpec(), args), console);
  } catch (const UsageError& e) {
    err << io::usageErrorText(e);
    o.code = kExitBadInput;
  }
  o.out = out.str();
  o.err = err.str();
  return o;
}

TEST(StatusCommand, PrintsTheSummary) {
  FakeStatusServer server(kStatus);
  const Output o = status({"--url", server.url()});
  ASSERT_EQ(o.code, kExitOk) << o.err;
  EXPECT_NE(o.out.find("state        fault (camera_fault: grab timed out after 2000 ms)"),
            std::string::npos)
      << o.out;
  EXPECT_NE(o.out.find("verdict ok, created 2024-05-17T08:30:00Z, sigma 0.085 mm / 0.0017 deg"),
            std::string::npos)
      << o.out;
  EXPECT_NE(o.out.find("9 answered; cycle p50 35.0 ms, p99 2000.0 ms"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("  success                       7\n"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("2 client(s), heartbeat 4242"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("3 dropped"), std::string::npos) << o.out;
}

TEST(StatusCommand, JsonIsTheServersDocument) {
  FakeStatusServer server(kStatus);
  const Output o = status({"--url", server.url() + "/", "--json"});
  ASSERT_EQ(o.code, kExitOk) << o.err;
  EXPECT_EQ(nlohmann::json::parse(o.out), nlohmann::json::parse(kStatus));
}

// A loopback port: listening with `backlog` (the kernel completes connections nobody accepts), or
// closed again when `listening` is false (nothing answers there).
class LoopbackPort {
 public:
  explicit LoopbackPort(bool listening) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof(a);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &length);
    port_ = ntohs(a.sin_port);
    if (listening) {
      EXPECT_EQ(::listen(fd_, 8), 0);
    } else {
      close();
    }
  }
  ~LoopbackPort() { close(); }
  int fd() const { return fd_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  std::string hostPort() const { return "127.0.0.1:" + std::to_string(port_); }

 private:
  void close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  int fd_ = -1;
  int port_ = 0;
};

TEST(StatusCommand, NoServerIsExit1WithTheReason) {
  const LoopbackPort closed(false);
  const Output o = status({"--url", closed.url()});
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(
      o.err.find("pickcell: error: no answer from " + closed.url() + ": could not connect to " +
                 closed.hostPort() + ": connection refused (is pickcelld running"),
      std::string::npos)
      << o.err;
  EXPECT_TRUE(o.out.empty());
}

TEST(StatusCommand, ASilentServerTimesOutAndSaysSo) {
  const LoopbackPort silent(true);  // connections complete, nothing is ever read or sent
  const auto start = std::chrono::steady_clock::now();
  const Output o = status({"--url", silent.url(), "--timeout", "0.3"});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find("no answer from " + silent.url() +
                       ": timed out waiting for the answer after 0.3 s"),
            std::string::npos)
      << o.err;
  EXPECT_EQ(o.err.find("http.port"), std::string::npos) << o.err;  // something did answer
  EXPECT_GE(seconds, 0.25);
  EXPECT_LT(seconds, 2.0);
  EXPECT_EQ(status({"--url", silent.url(), "--timeout", "0"}).code, kExitBadInput);
}

TEST(StatusCommand, AServerThatHangsUpIsNotATimeout) {
  const LoopbackPort port(true);
  std::thread hang_up([&] {
    const int client = ::accept(port.fd(), nullptr, nullptr);
    if (client >= 0) ::close(client);
  });
  const Output o = status({"--url", port.url()});
  hang_up.join();
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find("the server closed the connection without an answer"), std::string::npos)
      << o.err;
}

TEST(StatusCommand, AnAnswerThatIsNoStatusIsExit1AndSaysWhatItLacks) {
  FakeStatusServer not_json("<html>hello</html>");
  Output o = status({"--url", not_json.url()});
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find(not_json.url() + "/status.json is not a pickcell status document: the "
                                        "answer is not JSON (it begins '<html>hello</html>')"),
            std::string::npos)
      << o.err;
  FakeStatusServer other_json(R"({"hello": "world", "n": 1})");
  o = status({"--url", other_json.url()});
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find("is not a pickcell status document: it has no 'state' and 'counts'"),
            std::string::npos)
      << o.err;
  EXPECT_NE(o.err.find("it has hello, n)"), std::string::npos) << o.err;
  FakeStatusServer array("[1, 2]");
  o = status({"--url", array.url()});
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find("the answer is JSON, but not an object"), std::string::npos) << o.err;
  FakeStatusServer forbidden("403 Forbidden", 403);
  o = status({"--url", forbidden.url()});
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find("answered HTTP 403"), std::string::npos) << o.err;
}

TEST(StatusCommand, AStatusWithOnlyStateAndCountsPrintsDashes) {
  FakeStatusServer bare(R"({"state": "ready", "counts": {}, "calibration": null})");
  const Output o = status({"--url", bare.url()});
  ASSERT_EQ(o.code, kExitOk) << o.err;
  EXPECT_NE(o.out.find("state        ready\ncalibration  none\n"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("cycle p50 -, p99 -"), std::string::npos) << o.out;
}

TEST(StatusCommand, TakesTheDocumentsOwnUrl) {
  FakeStatusServer server(kStatus);
  for (const std::string& url :
       {server.url() + "/status.json", server.url() + "/status.json/", server.url() + "//"}) {
    const Output o = status({"--url", url, "--json"});
    ASSERT_EQ(o.code, kExitOk) << url << ": " << o.err;
    EXPECT_EQ(nlohmann::json::parse(o.out), nlohmann::json::parse(kStatus));
  }
  // The messages name the document once, not /status.json/status.json.
  FakeStatusServer empty("{}");
  const Output o = status({"--url", empty.url() + "/status.json"});
  EXPECT_EQ(o.code, 1);
  EXPECT_EQ(o.err.rfind("pickcell: error: " + empty.url() + "/status.json is not a pickcell", 0),
            0u)
      << o.err;
  EXPECT_NE(o.err.find("it has no keys)"), std::string::npos) << o.err;
}

TEST(StatusCommand, BadUrlsAreUsageErrors) {
  for (const char* url : {"https://127.0.0.1:8080", "127.0.0.1:8080", "http://", "http://h:0",
                          "http://h:99999", "http://h:80x"}) {
    const Output o = status({"--url", url});
    EXPECT_EQ(o.code, kExitBadInput) << url;
    EXPECT_NE(o.err.find("--url is '"), std::string::npos) << o.err;
  }
  EXPECT_EQ(status({"extra"}).code, kExitBadInput);
}

TEST(StatusCommand, IsACommandOfThePickcellTool) {
  const auto help = pickcell::testing::runPickcell({"help"});
  EXPECT_NE(help.out.find("status"), std::string::npos) << help.out;
  const auto r = pickcell::testing::runPickcell({"status", "--url", "http://127.0.0.1:1"});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("no answer from http://127.0.0.1:1"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace pickcell::cli
