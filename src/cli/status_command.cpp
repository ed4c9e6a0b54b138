#include "cli/status_command.hpp"

#include <netdb.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/cli.hpp"

// Last: it brings <resolv.h>, whose `_res` macro breaks Eigen's headers included after it.
#include <httplib.h>

namespace pickcell::cli {
namespace {

using Json = nlohmann::json;

constexpr const char* kDefaultUrl = "http://127.0.0.1:8080";
constexpr const char* kDocument = "/status.json";
constexpr int kExitNoAnswer = 1;
constexpr double kDefaultTimeoutS = 5;
constexpr double kConnectTimeoutS = 2;  // at most: a listening server accepts at once

struct Url {
  std::string host;
  int port = 80;
  std::string prefix;  // a path the server is mounted under (a reverse proxy), without '/' at end

  std::string base() const { return "http://" + host + ":" + std::to_string(port) + prefix; }
  std::string document() const { return base() + kDocument; }
};

bool endsWith(const std::string& text, std::string_view end) {
  return text.size() >= end.size() && text.compare(text.size() - end.size(), end.size(), end) == 0;
}

// http://HOST[:PORT][/PREFIX][/status.json]; nothing else (the status server speaks plain HTTP
// only). The document's own URL, pasted from a browser, names the same server.
Url parseUrl(const std::string& command, const std::string& text) {
  constexpr std::string_view kScheme = "http://";
  const auto bad = [&](const std::string& why) {
    return UsageError(command, "--url is '" + text + "': " + why +
                                   " (expected http://HOST[:PORT], e.g. " + kDefaultUrl + ")");
  };
  if (text.rfind(kScheme, 0) != 0) throw bad("not an http:// URL");
  std::string rest = text.substr(kScheme.size());
  Url url;
  if (const auto slash = rest.find('/'); slash != std::string::npos) {
    url.prefix = rest.substr(slash);
    rest.resize(slash);
    while (!url.prefix.empty() && url.prefix.back() == '/') url.prefix.pop_back();
    if (endsWith(url.prefix, kDocument))
      url.prefix.resize(url.prefix.size() - std::strlen(kDocument));
    while (!url.prefix.empty() && url.prefix.back() == '/') url.prefix.pop_back();
  }
  if (const auto colon = rest.rfind(':'); colon != std::string::npos) {
    const std::string port = rest.substr(colon + 1);
    if (port.empty() || port.size() > 5 ||
        port.find_first_not_of("0123456789") != std::string::npos || std::stoi(port) < 1 ||
        std::stoi(port) > 65535) {
      throw bad("the port is not 1..65535");
    }
    url.port = std::stoi(port);
    rest.resize(colon);
  }
  if (rest.empty()) throw bad("no host");
  url.host = rest;
  return url;
}

std::string secondsText(double seconds) {
  char text[32];
  std::snprintf(text, sizeof text, "%g s", seconds);
  return text;
}

std::string lowerFirst(std::string text) {
  if (!text.empty() && text[0] >= 'A' && text[0] <= 'Z') text[0] = static_cast<char>(text[0] + 32);
  return text;
}

// cpp-httplib says only "Connection": one more attempt of our own gets the system's reason
// (connection refused, no route to host, a name that does not resolve).
std::string connectFailure(const Url& url, double timeout_s) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  const std::string port = std::to_string(url.port);
  if (const int rc = ::getaddrinfo(url.host.c_str(), port.c_str(), &hints, &found); rc != 0) {
    return "cannot resolve the host name '" + url.host + "': " + lowerFirst(::gai_strerror(rc));
  }
  std::string reason = "could not connect to " + url.host + ":" + port;
  for (const addrinfo* a = found; a != nullptr; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    const auto usec = static_cast<long>(timeout_s * 1e6);
    const timeval tv{usec / 1000000, usec % 1000000};  // bounds connect() on Linux
    ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    const bool connected = ::connect(fd, a->ai_addr, a->ai_addrlen) == 0;
    const int error = errno;
    ::close(fd);
    if (connected) {
      reason += " at first (it answers now: try again)";
      break;
    }
    const bool timed_out = error == EINPROGRESS || error == EAGAIN;
    reason = "could not connect to " + url.host + ":" + port + ": " +
             (timed_out ? "timed out after " + secondsText(timeout_s)
                        : lowerFirst(std::strerror(error)));
  }
  ::freeaddrinfo(found);
  return reason;
}

struct Timeouts {
  double connect_s = kConnectTimeoutS;
  double read_s = kDefaultTimeoutS;
};

// Why connecting failed: a timeout (the clock tells), or the system's reason.
std::string connectText(const Url& url, const Timeouts& timeouts, double elapsed_s) {
  if (elapsed_s < 0.9 * timeouts.connect_s) return connectFailure(url, timeouts.connect_s);
  return "could not connect to " + url.host + ":" + std::to_string(url.port) +
         ": timed out after " + secondsText(timeouts.connect_s);
}

// cpp-httplib's error names ("Connection", "Read") in plain words, with what to check.
std::string failureText(httplib::Error error, const Url& url, const Timeouts& timeouts,
                        double elapsed_s) {
  constexpr const char* kNotRunning = " (is pickcelld running with http.port set?)";
  constexpr const char* kOtherServer = " (is this pickcelld's status server?)";
  switch (error) {
    case httplib::Error::Connection:
    case httplib::Error::ConnectionTimeout:
      return connectText(url, timeouts, elapsed_s) + kNotRunning;
    case httplib::Error::Read:
      // The same error for a server that says nothing and one that hangs up: the clock tells.
      if (elapsed_s >= 0.9 * timeouts.read_s) {
        return "timed out waiting for the answer after " + secondsText(timeouts.read_s) +
               ": the connection was accepted, but nothing came back" + kOtherServer;
      }
      return std::string("the server closed the connection without an answer") + kOtherServer;
    case httplib::Error::Write:
      // A server that hangs up at once can do so before the request is out (EPIPE, reset).
      return std::string("the server closed the connection without an answer, before the "
                         "request was sent") +
             kOtherServer;
    case httplib::Error::ExceedRedirectCount:
      return "too many redirects";
    case httplib::Error::Compression:
      return "the answer's compressed body cannot be decoded";
    default:
      return "the HTTP request failed (cpp-httplib error " + httplib::to_string(error) + ")";
  }
}

// A missing key reads as null (a const json's operator[] must not be asked for one).
const Json& field(const Json& object, const char* key) {
  static const Json kNull;
  const auto it = object.find(key);
  return it == object.end() ? kNull : *it;
}

std::string beginning(const std::string& body) {
  std::string text = body.substr(0, 40);
  for (char& c : text) c = c == '\n' || c == '\r' || c == '\t' ? ' ' : c;
  return text + (body.size() > 40 ? "..." : "");
}

// Why `status` is no pickcell status document, or "" when it is one.
std::string notAStatus(const std::string& body, const Json& status) {
  if (body.empty()) return "the answer is empty";
  if (status.is_discarded()) return "the answer is not JSON (it begins '" + beginning(body) + "')";
  if (!status.is_object()) return "the answer is JSON, but not an object";
  std::string missing;
  for (const char* key : {"state", "counts"}) {
    if (!status.contains(key)) missing += std::string(missing.empty() ? "'" : " and '") + key + "'";
  }
  if (!missing.empty()) {
    std::string keys;
    for (const auto& item : status.items()) keys += (keys.empty() ? "" : ", ") + item.key();
    return "it has no " + missing +
           " (expected pickcelld's keys state, counts, calibration, "
           "...; it has " +
           (keys.empty() ? "no keys" : keys) + ")";
  }
  if (!status["state"].is_string()) return "its 'state' is not a string";
  if (!status["counts"].is_object()) return "its 'counts' is not an object";
  return "";
}

std::string text(const Json& value, const std::string& none = "-") {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_number() || value.is_boolean()) return value.dump();
  return none;
}

std::string number(const Json& value, int decimals, const std::string& unit) {
  if (!value.is_number()) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value.get<double>());
  return buffer + unit;
}

void printCalibration(std::ostream& out, const Json& c) {
  out << "calibration  ";
  if (field(c, "active") != true) {
    out << "none\n";
    return;
  }
  out << "verdict " << text(field(c, "verdict"), "unknown") << ", created "
      << text(field(c, "created"), "unknown") << ", sigma "
      << number(field(c, "sigma_mm"), 3, " mm") << " / " << number(field(c, "sigma_deg"), 4, " deg")
      << (field(c, "file").is_string() ? " (" + field(c, "file").get<std::string>() + ")" : "")
      << "\n";
}

void printSummary(std::ostream& out, const Json& s) {
  out << "state        " << text(field(s, "state"));
  if (field(s, "fault").is_string()) {
    out << " (" << field(s, "fault").get<std::string>()
        << (field(s, "fault_reason").is_string()
                ? ": " + field(s, "fault_reason").get<std::string>()
                : "")
        << ")";
  }
  out << "\n";
  printCalibration(out, field(s, "calibration"));
  const Json& times = field(s, "cycle_ms");
  out << "cycles       " << text(field(s, "cycles"), "0") << " answered; cycle p50 "
      << number(field(times, "p50"), 1, " ms") << ", p99 " << number(field(times, "p99"), 1, " ms")
      << " (last 1000)\n";
  for (const auto& [name, count] : field(s, "counts").items()) {
    char line[128];
    std::snprintf(line, sizeof(line), "  %-22s %8s\n", name.c_str(), text(count).c_str());
    out << line;
  }
  out << "modbus       " << text(field(s, "modbus_clients")) << " client(s), heartbeat "
      << text(field(s, "heartbeat")) << "\n";
  out << "records      " << text(field(s, "records_dropped"), "0") << " dropped; last image "
      << text(field(s, "last_image")) << ", "
      << (field(s, "last_failures").is_array() ? field(s, "last_failures").size() : 0)
      << " recent failure(s)\n";
}

}  // namespace

const io::CommandSpec& statusSpec() {
  static const io::CommandSpec spec{
      "pickcell status",
      {"[--url URL] [--timeout S] [--json]"},
      "Asks a running pickcelld for its status (its status server's /status.json) and\n"
      "prints it: state and fault, the active calibration, answered requests per result,\n"
      "cycle time p50/p99 over the last 1000 cycles, Modbus clients, heartbeat, records.\n",
      {},
      {{"url", "URL",
        std::string("the status server (default ") + kDefaultUrl +
            "; pickcelld's http.bind and http.port); the page's own address, ending in "
            "/status.json, is taken too"},
       {"timeout", "S", "seconds to wait for the answer (default 5; connecting: at most 2)"},
       {"json", "", "print the /status.json document as the server sent it"}},
      {},
      {{"0", "the status was read (whatever the cell's state)"},
       {"1", "no answer from the server, or an answer that is not a pickcell status"},
       {"2", "usage error"}}};
  return spec;
}

namespace {

// The document, or nullopt after saying on `err` why there is none.
std::optional<std::string> fetchStatus(const Url& url, const Timeouts& timeouts,
                                       std::ostream& err) {
  std::signal(SIGPIPE, SIG_IGN);  // a server closing early must give an error, not kill us
  httplib::Client client(url.host, url.port);
  const auto microseconds = [](double s) {
    return std::chrono::microseconds(std::llround(s * 1e6));
  };
  client.set_connection_timeout(microseconds(timeouts.connect_s));
  client.set_read_timeout(microseconds(timeouts.read_s));
  const auto start = std::chrono::steady_clock::now();
  const httplib::Result result = client.Get(url.prefix + kDocument);
  const double elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!result) {
    err << "pickcell: error: no answer from " << url.base() << ": "
        << failureText(result.error(), url, timeouts, elapsed_s) << "\n";
    return std::nullopt;
  }
  if (result->status != 200) {
    err << "pickcell: error: " << url.document() << " answered HTTP " << result->status << ": "
        << beginning(result->body)
        << (result->status == 404 ? " (expected pickcelld's status server at --url)" : "") << "\n";
    return std::nullopt;
  }
  return result->body;
}

}  // namespace

int runStatus(const io::ParsedArgs& args, const Console& console) {
  if (!args.positional.empty()) {
    throw UsageError(args.command, "unexpected argument '" + args.positional[0] + "'");
  }
  const Url url = parseUrl(args.command, args.value("url").value_or(kDefaultUrl));
  Timeouts timeouts;
  timeouts.read_s =
      args.number("timeout", 0.05, 3600, "seconds, 0.05..3600").value_or(kDefaultTimeoutS);
  timeouts.connect_s = std::min(timeouts.read_s, kConnectTimeoutS);
  const std::optional<std::string> body = fetchStatus(url, timeouts, console.err);
  if (!body) return kExitNoAnswer;
  const Json status = Json::parse(*body, nullptr, false);
  if (const std::string why = notAStatus(*body, status); !why.empty()) {
    console.err << "pickcell: error: " << url.document()
                << " is not a pickcell status document: " << why << "\n";
    return kExitNoAnswer;
  }
  if (args.flag("json")) {
    console.out << *body;
  } else {
    printSummary(console.out, status);
  }
  return kExitOk;
}

}  // namespace pickcell::cli
