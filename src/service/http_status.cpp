#include "service/http_status.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "modbus/client_rule.hpp"
#include "service/http_files.hpp"
#include "service/status_page.hpp"

// Last: it brings <resolv.h>, whose `_res` macro breaks Eigen's headers included after it.
#include <httplib.h>

namespace pickcell::service {
namespace {

using Clock = std::chrono::steady_clock;

std::vector<drivers::ClientRule> parseRules(const std::vector<std::string>& texts) {
  std::vector<drivers::ClientRule> rules;
  for (std::size_t i = 0; i < texts.size(); ++i) {
    std::string why;
    const auto rule = drivers::parseClientRule(texts[i], &why);
    if (!rule) {
      throw HttpStatusError(
          "", 0, "http.allowed_clients[" + std::to_string(i) + "]",
          "is '" + texts[i] + "': " + why + "; expected an IPv4 address or a.b.c.d/n (n 0..32)");
    }
    rules.push_back(*rule);
  }
  return rules;
}

// "a.b.c.d" or its IPv4-mapped IPv6 form; anything else (IPv6) matches no rule.
bool allowed(const std::vector<drivers::ClientRule>& rules, std::string_view address) {
  if (rules.empty()) return true;
  constexpr std::string_view kMapped = "::ffff:";
  if (address.substr(0, kMapped.size()) == kMapped) address.remove_prefix(kMapped.size());
  in_addr parsed{};
  if (inet_pton(AF_INET, std::string(address).c_str(), &parsed) != 1) return false;
  const std::uint32_t host = ntohl(parsed.s_addr);
  return std::any_of(rules.begin(), rules.end(),
                     [host](const drivers::ClientRule& r) { return r.matches(host); });
}

struct Limits {
  std::chrono::milliseconds request_timeout;
  std::chrono::milliseconds io_timeout;
  std::chrono::milliseconds connection_limit;
  std::size_t max_request_bytes;
};

// One connection's socket as cpp-httplib's Stream, with the limits cpp-httplib 0.11 lacks: the
// request as a whole must arrive by a deadline and within a byte budget (its own timeouts only
// bound each single read, so a client trickling header lines could hold a thread for ever).
class LimitedStream final : public httplib::Stream {
 public:
  LimitedStream(int fd, const Limits& limits)
      : fd_(fd),
        limits_(limits),
        read_deadline_(Clock::now() + limits.request_timeout),
        end_(Clock::now() + limits.connection_limit) {}

  bool is_readable() const override { return offset_ < filled_ || wait(POLLIN, read_deadline_); }
  bool is_writable() const override { return wait(POLLOUT, end_); }

  ssize_t read(char* ptr, size_t size) override {
    if (offset_ == filled_) {
      if (received_ >= limits_.max_request_bytes || !wait(POLLIN, read_deadline_)) return -1;
      const std::size_t room = std::min(buffer_.size(), limits_.max_request_bytes - received_);
      const ssize_t n = ::recv(fd_, buffer_.data(), room, 0);
      if (n <= 0) return n;
      received_ += static_cast<std::size_t>(n);
      offset_ = 0;
      filled_ = static_cast<std::size_t>(n);
    }
    const std::size_t n = std::min(size, filled_ - offset_);
    std::memcpy(ptr, buffer_.data() + offset_, n);
    offset_ += n;
    return static_cast<ssize_t>(n);
  }

  // Never blocks beyond the limits: a peer that stops reading fails the write at io_timeout.
  ssize_t write(const char* ptr, size_t size) override {
    for (;;) {
      if (!wait(POLLOUT, end_)) return -1;
      const ssize_t n = ::send(fd_, ptr, size, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n >= 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) return n;
    }
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    address(&getpeername, ip, port);
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    address(&getsockname, ip, port);
  }
  int socket() const override { return fd_; }

 private:
  // Waits for `events` at most io_timeout and never beyond `deadline`.
  bool wait(short events, Clock::time_point deadline) const {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    const auto timeout = std::min(left, limits_.io_timeout);
    if (timeout.count() <= 0) return false;
    pollfd p{fd_, events, 0};
    int r = 0;
    do {
      r = ::poll(&p, 1, static_cast<int>(timeout.count()));
    } while (r < 0 && errno == EINTR);
    return r > 0 && (p.revents & (events | POLLHUP | POLLERR)) != 0;
  }

  void address(int (*get)(int, sockaddr*, socklen_t*), std::string& ip, int& port) const {
    sockaddr_storage storage{};
    socklen_t length = sizeof(storage);
    ip.clear();
    port = -1;
    if (get(fd_, reinterpret_cast<sockaddr*>(&storage), &length) != 0) return;
    char text[INET6_ADDRSTRLEN] = {};
    if (storage.ss_family == AF_INET) {
      const auto* in = reinterpret_cast<const sockaddr_in*>(&storage);
      inet_ntop(AF_INET, &in->sin_addr, text, sizeof(text));
      port = ntohs(in->sin_port);
    } else if (storage.ss_family == AF_INET6) {
      const auto* in6 = reinterpret_cast<const sockaddr_in6*>(&storage);
      inet_ntop(AF_INET6, &in6->sin6_addr, text, sizeof(text));
      port = ntohs(in6->sin6_port);
    }
    ip = text;
  }

  int fd_;
  Limits limits_;
  Clock::time_point read_deadline_;
  Clock::time_point end_;
  std::array<char, 4096> buffer_{};
  std::size_t offset_ = 0;
  std::size_t filled_ = 0;
  std::size_t received_ = 0;
};

// A fixed pool with a bounded queue. cpp-httplib's own pool queues without limit, so a flood of
// connections would pile up open sockets; here a connection that finds the queue full is run at
// once on the accepting thread, where the server answers it 503 without reading it.
class BoundedPool final : public httplib::TaskQueue {
 public:
  BoundedPool(int threads, int max_pending, std::atomic<std::uint64_t>& accepted)
      : max_pending_(static_cast<std::size_t>(max_pending)), accepted_(accepted) {
    for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { work(); });
  }
  ~BoundedPool() override { shutdown(); }

  void enqueue(std::function<void()> fn) override {
    ++accepted_;  // every task is one accepted connection
    {
      const std::lock_guard lock(mutex_);
      if (!stopping_ && jobs_.size() < max_pending_) {
        jobs_.push_back(std::move(fn));
        wake_.notify_one();
        return;
      }
    }
    fn();  // on the accepting thread: answered 503 (see StatusServer::process_and_close_socket)
  }

  void shutdown() override {
    {
      const std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    for (auto& t : workers_) {
      if (t.joinable()) t.join();
    }
  }

 private:
  void work() {
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
        if (jobs_.empty()) return;  // stopping, and every accepted connection handled
        fn = std::move(jobs_.front());
        jobs_.pop_front();
      }
      fn();
    }
  }

  std::size_t max_pending_;
  std::atomic<std::uint64_t>& accepted_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_;
  bool stopping_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace

// cpp-httplib's server with its connection handling replaced: one request per connection
// through a LimitedStream, 503 for connections the pool has no room for, and every open
// connection known so that stop() can cut them.
class StatusServer final : public httplib::Server {
 public:
  StatusServer(const Limits& limits, std::atomic<std::uint64_t>& overloaded)
      : limits_(limits), overloaded_(overloaded) {}

  void setAcceptThread(std::thread::id id) { accept_thread_ = id; }

  /// Shuts down every open connection (their handlers then fail at once) and closes those
  /// still waiting for a thread unread.
  void cutConnections() {
    const std::lock_guard lock(open_mutex_);
    cut_ = true;
    for (const int fd : open_) ::shutdown(fd, SHUT_RDWR);
  }

  /// Closes the listening socket of a server that was never started.
  void closeUnstarted() {
    const int fd = svr_sock_.exchange(INVALID_SOCKET);
    if (fd != INVALID_SOCKET) ::close(fd);
  }

 private:
  bool process_and_close_socket(int fd) override {
    if (std::this_thread::get_id() == accept_thread_) {
      ++overloaded_;
      static constexpr char kBusy[] =
          "HTTP/1.1 503 Service Unavailable\r\nRetry-After: 1\r\nContent-Length: 0\r\n"
          "Connection: close\r\n\r\n";
      static_cast<void>(::send(fd, kBusy, sizeof(kBusy) - 1, MSG_NOSIGNAL | MSG_DONTWAIT));
      closeGently(fd);
      return false;
    }
    {
      const std::lock_guard lock(open_mutex_);
      if (cut_) {
        ::close(fd);
        return false;
      }
      open_.insert(fd);
    }
    LimitedStream stream(fd, limits_);
    bool closed = false;
    const bool ok = process_request(stream, true, closed, [](httplib::Request&) {});
    {
      const std::lock_guard lock(open_mutex_);
      open_.erase(fd);
    }
    closeGently(fd);
    return ok;
  }

  // Reads what already arrived before closing: closing with unread bytes makes the kernel send
  // a reset, which can destroy the answer before the client has read it. Never waits.
  static void closeGently(int fd) {
    ::shutdown(fd, SHUT_WR);
    char sink[4096];
    for (int i = 0; i < 16 && ::recv(fd, sink, sizeof(sink), MSG_DONTWAIT) > 0; ++i) {
    }
    ::close(fd);
  }

  Limits limits_;
  std::atomic<std::uint64_t>& overloaded_;
  std::thread::id accept_thread_;
  std::mutex open_mutex_;
  std::set<int> open_;
  bool cut_ = false;
};

struct HttpStatusServer::Impl {
  HttpStatusOptions options;
  SnapshotSource source;
  std::vector<drivers::ClientRule> rules;
  std::atomic<std::uint64_t> connections{0};
  std::atomic<std::uint64_t> overloaded{0};
  std::atomic<std::uint64_t> refused_clients{0};
  std::atomic<std::uint64_t> refused_methods{0};
  std::unique_ptr<StatusServer> server;
  std::thread thread;
  std::atomic<bool> ended{false};  // the accept loop returned
  std::mutex lifecycle;
  bool started = false;
  bool stopped = false;

  void routes();
  httplib::Server::HandlerResponse screen(const httplib::Request& req, httplib::Response& res);
  void serveFile(const std::filesystem::path& root, const std::string& relative,
                 httplib::Response& res) const;
  void listRecords(httplib::Response& res) const;
};

namespace {

constexpr const char* kText = "text/plain; charset=utf-8";
using Handled = httplib::Server::HandlerResponse;

// Only SO_REUSEADDR: cpp-httplib's default also sets SO_REUSEPORT, with which a second
// pickcelld would share the port silently instead of failing to start.
void reuseAddressOnly(int fd) {
  const int yes = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
}

std::string reasonPhrase(int status) {
  switch (status) {
    case 400:
      return "Bad Request";
    case 404:
      return "Not Found";
    case 413:
      return "Payload Too Large";
    case 414:
      return "URI Too Long";
    default:
      return "Error";
  }
}

void redirect(httplib::Server& server, const std::string& from, const std::string& to) {
  server.Get(from,
             [to](const httplib::Request&, httplib::Response& res) { res.set_redirect(to, 301); });
}

}  // namespace

Handled HttpStatusServer::Impl::screen(const httplib::Request& req, httplib::Response& res) {
  if (!allowed(rules, req.remote_addr)) {
    ++refused_clients;
    res.status = 403;
    res.set_content("403 Forbidden: this address is not in http.allowed_clients\n", kText);
    return Handled::Handled;
  }
  if (req.method != "GET") {
    ++refused_methods;
    res.status = 405;
    res.set_header("Allow", "GET");
    res.set_content("405 Method Not Allowed: the status server is read-only (GET only)\n", kText);
    return Handled::Handled;
  }
  return Handled::Unhandled;
}

void HttpStatusServer::Impl::serveFile(const std::filesystem::path& root,
                                       const std::string& relative, httplib::Response& res) const {
  http_files::ServedFile file = http_files::readServedFile(root, relative, options.max_file_bytes);
  if (file.status == http_files::ReadStatus::kOk) {
    res.set_content(std::move(file.bytes), file.content_type.c_str());
  } else {
    res.status = file.status == http_files::ReadStatus::kTooLarge ? 413 : 404;
  }
}

void HttpStatusServer::Impl::listRecords(httplib::Response& res) const {
  if (options.records_directory.empty()) {
    res.status = 404;
    return;
  }
  const std::vector<std::string> names =
      http_files::listPngs(options.records_directory, options.max_listed_records);
  // The names are safeName()s: nothing in them needs HTML escaping.
  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
      "<title>pickcell records</title></head><body><h1>Records</h1>\n<p>" +
      std::to_string(names.size()) +
      " image(s), newest first. <a href=\"/\">Status</a></p>\n<ul>\n";
  for (const auto& name : names) {
    html += "<li><a href=\"/records/" + name + ".png\">" + name + ".png</a></li>\n";
  }
  res.set_content(html + "</ul></body></html>\n", "text/html; charset=utf-8");
}

void HttpStatusServer::Impl::routes() {
  httplib::Server& s = *server;
  s.set_socket_options(reuseAddressOnly);
  s.set_payload_max_length(options.max_request_bytes);
  s.set_default_headers({{"Cache-Control", "no-store"}, {"X-Content-Type-Options", "nosniff"}});
  s.new_task_queue = [this] {
    return new BoundedPool(options.threads, options.max_pending, connections);
  };
  s.set_pre_routing_handler(
      [this](const httplib::Request& req, httplib::Response& res) { return screen(req, res); });
  s.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_header("Content-Security-Policy", statusPageContentSecurityPolicy());
    res.set_content(std::string(statusPageHtml()), "text/html; charset=utf-8");
  });
  s.Get("/status.json", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(statusJson(source()), "application/json");
  });
  s.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(prometheusText(source()), kPrometheusContentType);
  });
  s.Get("/records/", [this](const httplib::Request&, httplib::Response& res) { listRecords(res); });
  s.Get("/records/(.*)", [this](const httplib::Request& req, httplib::Response& res) {
    const std::string name = req.matches[1].str();
    if (!http_files::safeName(name) || !name.ends_with(".png")) {
      res.status = 404;
      return;
    }
    serveFile(options.records_directory, name, res);
  });
  s.Get("/calibration/report/", [this](const httplib::Request&, httplib::Response& res) {
    serveFile(options.report_directory, "index.html", res);
  });
  s.Get("/calibration/report/(.*)", [this](const httplib::Request& req, httplib::Response& res) {
    serveFile(options.report_directory, req.matches[1].str(), res);
  });
  redirect(s, "/records", "/records/");
  redirect(s, "/calibration/report", "/calibration/report/");
  s.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) {
      res.set_content(std::to_string(res.status) + " " + reasonPhrase(res.status) + "\n", kText);
    }
  });
  s.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr error) {
        res.status = 500;
        std::string what = "unknown exception";
        try {
          std::rethrow_exception(error);
        } catch (const std::exception& e) {
          what = e.what();
        } catch (...) {
        }
        res.set_content("500 Internal Server Error: " + what + "\n", kText);
      });
}

HttpStatusServer::HttpStatusServer(HttpStatusOptions options, SnapshotSource source)
    : impl_(std::make_unique<Impl>()) {
  in_addr address{};
  if (inet_pton(AF_INET, options.bind.c_str(), &address) != 1) {
    throw HttpStatusError("", 0, "http.bind",
                          "is '" + options.bind +
                              "', expected an IPv4 address (e.g. 127.0.0.1 "
                              "or 0.0.0.0)");
  }
  if (options.threads < 1 || options.max_pending < 0 || !source) {
    throw std::invalid_argument("HttpStatusServer: threads >= 1, max_pending >= 0 and a source");
  }
  impl_->rules = parseRules(options.allowed_clients);
  impl_->options = std::move(options);
  impl_->source = std::move(source);
  const HttpStatusOptions& o = impl_->options;
  const Limits limits{o.request_timeout, o.io_timeout, o.connection_limit, o.max_request_bytes};
  impl_->server = std::make_unique<StatusServer>(limits, impl_->overloaded);
  impl_->routes();
  if (o.port == 0) {
    const int port = impl_->server->bind_to_any_port(o.bind);
    if (port > 0) impl_->options.port = static_cast<std::uint16_t>(port);
  } else if (!impl_->server->bind_to_port(o.bind, o.port)) {
    impl_->options.port = 0;
  }
  if (impl_->options.port == 0) {
    const int error = errno;
    throw HttpStatusError("", 0, "http.port",
                          "cannot listen on " + o.bind + ":" + std::to_string(o.port) + ": " +
                              std::strerror(error) + " (is another pickcelld running?)");
  }
}

HttpStatusServer::~HttpStatusServer() {
  stop();
}

void HttpStatusServer::start() {
  const std::lock_guard lock(impl_->lifecycle);
  if (impl_->started || impl_->stopped) return;
  impl_->started = true;
  StatusServer& server = *impl_->server;
  std::atomic<bool>& ended = impl_->ended;
  impl_->thread = std::thread([&server, &ended] {
    server.setAcceptThread(std::this_thread::get_id());
    server.listen_after_bind();
    ended = true;
  });
  // stop() can only end the accept loop once it runs.
  while (!server.is_running() && !ended) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void HttpStatusServer::stop() {
  const std::lock_guard lock(impl_->lifecycle);
  if (impl_->stopped) return;
  impl_->stopped = true;
  if (!impl_->started) {
    impl_->server->closeUnstarted();
    return;
  }
  impl_->server->stop();
  impl_->server->cutConnections();
  if (impl_->thread.joinable()) impl_->thread.join();
}

std::uint16_t HttpStatusServer::port() const {
  return impl_->options.port;
}

HttpStatusStats HttpStatusServer::stats() const {
  HttpStatusStats s;
  s.connections = impl_->connections.load();
  s.refused_clients = impl_->refused_clients.load();
  s.refused_methods = impl_->refused_methods.load();
  s.overloaded = impl_->overloaded.load();
  return s;
}

}  // namespace pickcell::service
