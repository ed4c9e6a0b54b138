// The read-only status web server of pickcelld (cpp-httplib, Debian's libcpp-httplib-dev):
//
//   /                       the status page (HTML and CSS, a small script polling /status.json)
//   /status.json            statusJson() of a fresh snapshot
//   /metrics                prometheusText() (Prometheus text format 0.0.4)
//   /records/               the PNG files of the records directory, newest first
//   /records/NAME.png       one of them (NAME: http_files::safeName)
//   /calibration/report/    the report directory's index.html and the files beside it
//
// GET only: every other method is answered 405 (Allow: GET) and nothing ever writes. Clients not
// in allowed_clients get 403. The server runs on its own threads and asks `source` for a
// snapshot per request; the source must copy what it needs under short locks (it is never
// called from the cycle thread).
//
// A hostile or broken client cannot hold the server or the process: one request per connection,
// the whole request must arrive within request_timeout and be at most max_request_bytes, every
// read or write must progress within io_timeout, a connection lives at most connection_limit,
// `threads` connections are served at once and at most `max_pending` wait; connections beyond
// that are answered 503 at once, so open file descriptors stay bounded.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "io/errors.hpp"
#include "service/status_snapshot.hpp"

namespace pickcell::service {

struct HttpStatusOptions {
  std::string bind = "127.0.0.1";  ///< IPv4 address; "0.0.0.0" = every interface
  std::uint16_t port = 8080;       ///< 0 picks a free port (tests); port() tells which
  /// "a.b.c.d" or "a.b.c.d/n" (modbus/client_rule.hpp's form); empty allows any client.
  std::vector<std::string> allowed_clients;
  std::filesystem::path records_directory;  ///< empty: /records/ answers 404
  std::filesystem::path report_directory;   ///< empty or without index.html: 404
  int threads = 4;
  int max_pending = 16;
  std::chrono::milliseconds request_timeout{5000};
  std::chrono::milliseconds io_timeout{5000};
  std::chrono::milliseconds connection_limit{60000};
  std::size_t max_request_bytes = 16 * 1024;
  std::size_t max_file_bytes = std::size_t{64} << 20;
  std::size_t max_listed_records = 500;
};

/// Setup failed: bad address or rule, port in use. key() names the configuration key.
class HttpStatusError : public InputError {
 public:
  using InputError::InputError;
};

struct HttpStatusStats {
  std::uint64_t connections = 0;      ///< accepted
  std::uint64_t refused_clients = 0;  ///< 403: not in allowed_clients
  std::uint64_t refused_methods = 0;  ///< 405
  std::uint64_t overloaded = 0;       ///< 503: no thread and no queue place free
};

class HttpStatusServer {
 public:
  using SnapshotSource = std::function<StatusSnapshot()>;

  /// Binds and listens (nothing is served before start()). Throws HttpStatusError naming
  /// http.bind, http.port or http.allowed_clients[i].
  HttpStatusServer(HttpStatusOptions options, SnapshotSource source);
  ~HttpStatusServer();  ///< stops
  HttpStatusServer(const HttpStatusServer&) = delete;
  HttpStatusServer& operator=(const HttpStatusServer&) = delete;

  /// Starts serving on its own threads; returns at once.
  void start();
  /// Closes the port and every open connection, joins the threads. Idempotent.
  void stop();
  std::uint16_t port() const;
  HttpStatusStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickcell::service
