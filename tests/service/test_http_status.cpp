// The status server over loopback with a real HTTP client (cpp-httplib's) and raw sockets:
// what each endpoint answers, that nothing but GET is served, that no URL leaves the served
// directories, allowed_clients, and that hostile clients cannot hold the server.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "service/http_status.hpp"
#include "status_fixture.hpp"
#include "support/run_pickcell.hpp"

// Last: it brings <resolv.h>, whose `_res` macro breaks Eigen's headers included after it.
#include <httplib.h>

namespace pickcell::service {
namespace {

using testing::rawExchange;
using testing::rawGet;
using testing::StatusFixture;

namespace fs = std::filesystem;

httplib::Client client(const HttpStatusServer& server) {
  httplib::Client c("127.0.0.1", server.port());
  c.set_connection_timeout(std::chrono::seconds(2));
  c.set_read_timeout(std::chrono::seconds(5));
  return c;
}

TEST(HttpStatus, StatusJsonCarriesTheSnapshot) {
  StatusFixture f;
  auto c = client(f.start());
  const auto r = c.Get("/status.json");
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  EXPECT_EQ(r->get_header_value("Cache-Control"), "no-store");
  const auto j = nlohmann::json::parse(r->body);
  for (const char* key : {"state", "fault", "counts", "cycle_ms", "records_dropped", "calibration",
                          "modbus_clients", "heartbeat"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["state"], "fault");
  EXPECT_EQ(j["fault"], "camera_fault");
  EXPECT_EQ(j["counts"]["success"], 7);
  EXPECT_EQ(j["cycle_ms"]["p99"], 2000.0);
  EXPECT_EQ(j["calibration"]["sigma_mm"], 0.085);
  EXPECT_EQ(j["heartbeat"], 4242);
}

TEST(HttpStatus, EachRequestGetsAFreshSnapshot) {
  StatusFixture f;
  std::atomic<int> calls{0};
  HttpStatusServer server(f.options(), [&] {
    StatusSnapshot s;
    s.heartbeat = static_cast<std::uint16_t>(++calls);
    return s;
  });
  server.start();
  auto c = client(server);
  EXPECT_EQ(nlohmann::json::parse(c.Get("/status.json")->body)["heartbeat"], 1);
  EXPECT_EQ(nlohmann::json::parse(c.Get("/status.json")->body)["heartbeat"], 2);
}

TEST(HttpStatus, MetricsAreTheTextFormat) {
  StatusFixture f;
  auto c = client(f.start());
  const auto r = c.Get("/metrics");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/plain; version=0.0.4; charset=utf-8");
  EXPECT_EQ(r->body, prometheusText(testing::sampleSnapshot()));
  EXPECT_NE(r->body.find("\npickcell_cycles_total{result=\"success\"} 7\n"), std::string::npos);
  EXPECT_NE(r->body.find("\npickcell_cycle_seconds_bucket{le=\"+Inf\"} 9\n"), std::string::npos);
}

TEST(HttpStatus, ThePageIsHtmlForAPhone) {
  StatusFixture f;
  auto c = client(f.start());
  const auto r = c.Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_NE(r->body.find("name=\"viewport\""), std::string::npos);
  EXPECT_NE(r->body.find("@media (max-width: 600px)"), std::string::npos);
  EXPECT_NE(r->body.find("fetch(\"/status.json\""), std::string::npos);
  EXPECT_NE(r->get_header_value("Content-Security-Policy").find("img-src 'self'"),
            std::string::npos);
}

TEST(HttpStatus, EveryMethodButGetIs405AndChangesNothing) {
  StatusFixture f;
  auto& server = f.start();
  auto c = client(server);
  std::size_t refused = 0;
  const auto expect405 = [&](const httplib::Result& r) {
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    EXPECT_EQ(r->status, 405);
    EXPECT_EQ(r->get_header_value("Allow"), "GET");
    ++refused;
  };
  expect405(c.Post("/status.json", "x", "text/plain"));
  expect405(c.Put("/records/00000009.png", "x", "image/png"));
  expect405(c.Delete("/records/00000009.png"));
  expect405(c.Patch("/", "x", "text/plain"));
  expect405(c.Options("/metrics"));
  expect405(c.Head("/"));
  EXPECT_TRUE(fs::exists(f.records() / "00000009.png"));
  EXPECT_EQ(server.stats().refused_methods, refused);
  // Methods cpp-httplib does not know are refused too (400: not a request it can parse).
  const auto odd = rawExchange(server.port(), "BREW /status.json HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_TRUE(odd.status == 400 || odd.status == 405) << odd.all;
}

TEST(HttpStatus, UnknownPathsAre404) {
  StatusFixture f;
  auto c = client(f.start());
  for (const char* path : {"/nope", "/status.json/x", "/records/missing.png", "/records/00000009",
                           "/records/00000009.jpg", "/calibration/report/missing.svg",
                           "/calibration/report/fig.exe", "/metrics/"}) {
    const auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
  }
}

TEST(HttpStatus, RecordsAreServedAndListedNewestFirst) {
  StatusFixture f;
  fs::last_write_time(f.records() / "00000008.overlay.png",
                      fs::file_time_type::clock::now() - std::chrono::hours(1));
  auto c = client(f.start());
  const auto png = c.Get("/records/00000009.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(png->body, pickcell::testing::readFile(f.records() / "00000009.png"));
  const auto list = c.Get("/records/");
  ASSERT_TRUE(list);
  EXPECT_EQ(list->status, 200);
  const auto newer = list->body.find("href=\"/records/00000009.png\"");
  const auto older = list->body.find("href=\"/records/00000008.overlay.png\"");
  ASSERT_NE(newer, std::string::npos) << list->body;
  ASSERT_NE(older, std::string::npos) << list->body;
  EXPECT_LT(newer, older);
  EXPECT_EQ(c.Get("/records")->status, 301);
}

TEST(HttpStatus, NoUrlReachesAFileOutsideTheServedDirectories) {
  StatusFixture f;
  fs::create_symlink(f.root() / "secret.png", f.records() / "link.png");
  fs::create_symlink(f.root() / "secret.png", f.report() / "link.png");
  const std::string secret = pickcell::testing::readFile(f.root() / "secret.png");
  auto& server = f.start();
  for (const std::string target : {"/records/../secret.png",
                                   "/records/..%2fsecret.png",
                                   "/records/%2e%2e/secret.png",
                                   "/records/%2E%2E%2Fsecret.png",
                                   "/records/%2e%2e%2fsecret.png",
                                   "/records/%252e%252e%252fsecret.png",
                                   "/records/..%5csecret.png",
                                   "/records/....//secret.png",
                                   "/records//secret.png",
                                   "/records/.%2e/secret.png",
                                   "/records/link.png",
                                   "/records/%2fetc%2fpasswd",
                                   "/records/..",
                                   "/records/.png",
                                   "/records/.secret.png",
                                   "/records/00000009.png%00.txt",
                                   "/calibration/report/../secret.png",
                                   "/calibration/report/%2e%2e/secret.png",
                                   "/calibration/report/%2e%2e%2fsecret.png",
                                   "/calibration/report/link.png",
                                   "/calibration/report//etc/passwd",
                                   "/calibration/report/../records/00000009.png",
                                   "/records/../../../../etc/passwd",
                                   "/./records/../secret.png"}) {
    const auto r = rawGet(server.port(), target);
    EXPECT_NE(r.status, 200) << target;
    EXPECT_NE(r.status, 0) << target << ": no answer";
    EXPECT_EQ(r.body.find(secret), std::string::npos) << target;
    EXPECT_EQ(r.body.find("root:"), std::string::npos) << target;
  }
  EXPECT_EQ(rawGet(server.port(), "/records/00000009.png").status, 200);  // the real one still is
}

TEST(HttpStatus, TheCalibrationReportDirectoryIsServed) {
  StatusFixture f;
  auto c = client(f.start());
  const auto index = c.Get("/calibration/report/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_EQ(index->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_NE(index->body.find("<title>report</title>"), std::string::npos);
  const auto svg = c.Get("/calibration/report/fig.svg");
  ASSERT_TRUE(svg);
  EXPECT_EQ(svg->status, 200);
  EXPECT_EQ(svg->get_header_value("Content-Type"), "image/svg+xml");
  EXPECT_EQ(c.Get("/calibration/report")->status, 301);
}

TEST(HttpStatus, WithoutAReportOrRecordsThoseAre404) {
  StatusFixture f;
  HttpStatusOptions o = f.options();
  o.report_directory = f.root() / "no-report";
  o.records_directory.clear();
  auto c = client(f.start(o));
  EXPECT_EQ(c.Get("/calibration/report/")->status, 404);
  EXPECT_EQ(c.Get("/records/")->status, 404);
  EXPECT_EQ(c.Get("/records/00000009.png")->status, 404);
  EXPECT_EQ(c.Get("/status.json")->status, 200);
}

TEST(HttpStatus, ClientsOutsideAllowedClientsAreRefused) {
  StatusFixture f;
  HttpStatusOptions refused = f.options();
  refused.allowed_clients = {"10.1.2.0/24", "192.168.0.7"};
  auto& server = f.start(refused);
  auto c = client(server);
  for (const char* path : {"/", "/status.json", "/metrics", "/records/00000009.png"}) {
    const auto r = c.Get(path);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403) << path;
    EXPECT_EQ(r->body.find("\"state\""), std::string::npos);
  }
  EXPECT_EQ(server.stats().refused_clients, 4u);

  StatusFixture g;
  HttpStatusOptions local = g.options();
  local.allowed_clients = {"10.1.2.0/24", "127.0.0.0/8"};
  auto d = client(g.start(local));
  EXPECT_EQ(d.Get("/status.json")->status, 200);
}

TEST(HttpStatus, BadSettingsNameTheirKey) {
  StatusFixture f;
  const auto source = [] { return StatusSnapshot{}; };
  HttpStatusOptions bad_rule = f.options();
  bad_rule.allowed_clients = {"127.0.0.1", "10.0.0.0/33"};
  try {
    HttpStatusServer server(bad_rule, source);
    FAIL() << "accepted a /33";
  } catch (const HttpStatusError& e) {
    EXPECT_EQ(e.key(), "http.allowed_clients[1]");
  }
  HttpStatusOptions bad_bind = f.options();
  bad_bind.bind = "localhost";
  try {
    HttpStatusServer server(bad_bind, source);
    FAIL() << "accepted a host name";
  } catch (const HttpStatusError& e) {
    EXPECT_EQ(e.key(), "http.bind");
  }
}

TEST(HttpStatus, APortInUseIsAnErrorNotASharedPort) {
  StatusFixture f;
  auto& first = f.start();
  HttpStatusOptions same = f.options();
  same.port = first.port();
  try {
    HttpStatusServer second(same, [] { return StatusSnapshot{}; });
    FAIL() << "a second server bound port " << same.port;
  } catch (const HttpStatusError& e) {
    EXPECT_EQ(e.key(), "http.port");
    EXPECT_NE(std::string(e.what()).find("in use"), std::string::npos) << e.what();
  }
  EXPECT_EQ(client(first).Get("/status.json")->status, 200);
}

TEST(HttpStatus, ASourceThatThrowsIs500AndTheServerGoesOn) {
  StatusFixture f;
  std::atomic<bool> fail{true};
  HttpStatusServer server(f.options(), [&]() -> StatusSnapshot {
    if (fail) throw std::runtime_error("bank gone");
    return {};
  });
  server.start();
  auto c = client(server);
  const auto r = c.Get("/status.json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 500);
  EXPECT_NE(r->body.find("bank gone"), std::string::npos);
  fail = false;
  EXPECT_EQ(c.Get("/status.json")->status, 200);
}

// Connections that trickle their request, or never end their headers, are cut at the request
// deadline; a normal client is answered meanwhile and afterwards.
TEST(HttpStatus, SlowAndEndlessRequestsCannotHoldTheServer) {
  StatusFixture f;
  HttpStatusOptions o = f.options();
  o.threads = 2;
  o.request_timeout = std::chrono::milliseconds(400);
  o.max_request_bytes = 4096;
  auto& server = f.start(o);
  std::vector<std::thread> attackers;
  for (int i = 0; i < 2; ++i) {
    attackers.emplace_back([&] {  // a header line every 100 ms, never the blank line
      std::string request = "GET / HTTP/1.1\r\n";
      for (int k = 0; k < 30; ++k) request += "X-Slow-" + std::to_string(k) + ": 1\r\n";
      const auto r = rawExchange(server.port(), request, std::chrono::seconds(3));
      EXPECT_NE(r.status, 200);
    });
  }
  const std::string endless = "GET / HTTP/1.1\r\n" + std::string(100000, 'a');
  const auto flood = rawExchange(server.port(), endless, std::chrono::seconds(3));
  EXPECT_NE(flood.status, 200);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(client(server).Get("/status.json")->status, 200);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  for (auto& t : attackers) t.join();
}

// More connections than threads plus queue places: the rest are answered 503 at once instead of
// piling up open sockets; once they are gone, requests are served again.
TEST(HttpStatus, AFloodOfConnectionsIsAnswered503) {
  StatusFixture f;
  HttpStatusOptions o = f.options();
  o.threads = 1;
  o.max_pending = 2;
  o.request_timeout = std::chrono::milliseconds(1500);
  auto& server = f.start(o);
  // Five silent connections (within the listen backlog, so all are accepted at once): one is
  // being read, two wait, two are answered 503, and so is the next request.
  std::vector<int> idle;
  for (int i = 0; i < 5; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(server.port());
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    idle.push_back(fd);
    // Let the one thread take the first: from then on the queue fills deterministically.
    if (i == 0) std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  const auto t0 = std::chrono::steady_clock::now();
  while (server.stats().connections < 5 &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(server.stats().overloaded, 2u);
  const auto busy = rawGet(server.port(), "/status.json");
  EXPECT_EQ(busy.status, 503) << busy.all;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1)) << "503 came late";
  EXPECT_EQ(server.stats().overloaded, 3u);
  for (const int fd : idle) ::close(fd);  // the held ones end as soon as their threads see it
  const auto closed = std::chrono::steady_clock::now();
  int status = 0;
  while (status != 200 && std::chrono::steady_clock::now() - closed < std::chrono::seconds(2)) {
    status = rawGet(server.port(), "/status.json").status;
  }
  EXPECT_EQ(status, 200);
  EXPECT_LT(std::chrono::steady_clock::now() - closed, std::chrono::seconds(1));
}

TEST(HttpStatus, StopCutsOpenConnectionsAtOnce) {
  StatusFixture f;
  HttpStatusOptions o = f.options();
  o.request_timeout = std::chrono::seconds(30);
  o.io_timeout = std::chrono::seconds(30);
  HttpStatusServer& server = f.start(o);
  std::thread holder(
      [&] { rawExchange(server.port(), "GET / HTTP/1.1\r\n", std::chrono::seconds(10)); });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const auto t0 = std::chrono::steady_clock::now();
  server.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1));
  holder.join();
  EXPECT_FALSE(client(server).Get("/status.json"));  // the port is closed
}

TEST(HttpStatus, AServerNeverStartedReleasesItsPort) {
  StatusFixture f;
  std::uint16_t port = 0;
  {
    HttpStatusServer unstarted(f.options(), [] { return StatusSnapshot{}; });
    port = unstarted.port();
  }
  HttpStatusOptions again = f.options();
  again.port = port;
  EXPECT_NO_THROW(HttpStatusServer(again, [] { return StatusSnapshot{}; }));
}

}  // namespace
}  // namespace pickcell::service
