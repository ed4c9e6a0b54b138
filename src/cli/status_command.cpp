#include "cli/status_command.hpp"

#include <csignal>
#include <cstdio>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "cli/cli.hpp"

// Last: it brings <resolv.h>, whose `_res` macro breaks Eigen's headers included after it.
#include <httplib.h>

namespace pickcell::cli {
namespace {

using Json = nlohmann::json;

constexpr const char* kDefaultUrl = "http://127.0.0.1:8080";
constexpr int kExitNoAnswer = 1;

struct Url {
  std::string host;
  int port = 80;
  std::string prefix;  // a path the server is mounted under (a reverse proxy), without '/' at end
};

// http://HOST[:PORT][/PREFIX]; nothing else (the status server speaks plain HTTP only).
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
  if (!c.value("active", false)) {
    out << "none\n";
    return;
  }
  out << "verdict " << text(c["verdict"], "unknown") << ", created "
      << text(c["created"], "unknown") << ", sigma " << number(c["sigma_mm"], 3, " mm") << " / "
      << number(c["sigma_deg"], 4, " deg")
      << (c["file"].is_string() ? " (" + c["file"].get<std::string>() + ")" : "") << "\n";
}

void printSummary(std::ostream& out, const Json& s) {
  out << "state        " << text(s["state"]);
  if (s["fault"].is_string()) {
    out << " (" << s["fault"].get<std::string>()
        << (s["fault_reason"].is_string() ? ": " + s["fault_reason"].get<std::string>() : "")
        << ")";
  }
  out << "\n";
  printCalibration(out, s["calibration"]);
  const Json& times = s["cycle_ms"];
  out << "cycles       " << text(s["cycles"], "0") << " answered; cycle p50 "
      << number(times["p50"], 1, " ms") << ", p99 " << number(times["p99"], 1, " ms")
      << " (last 1000)\n";
  for (const auto& [name, count] : s["counts"].items()) {
    char line[128];
    std::snprintf(line, sizeof(line), "  %-22s %8s\n", name.c_str(), text(count).c_str());
    out << line;
  }
  out << "modbus       " << text(s["modbus_clients"]) << " client(s), heartbeat "
      << text(s["heartbeat"]) << "\n";
  out << "records      " << text(s["records_dropped"], "0") << " dropped; last image "
      << text(s["last_image"]) << ", "
      << (s["last_failures"].is_array() ? s["last_failures"].size() : 0) << " recent failure(s)\n";
}

}  // namespace

const io::CommandSpec& statusSpec() {
  static const io::CommandSpec spec{
      "pickcell status",
      {"[--url URL] [--json]"},
      "Asks a running pickcelld for its status (its status server's /status.json) and\n"
      "prints it: state and fault, the active calibration, answered requests per result,\n"
      "cycle time p50/p99 over the last 1000 cycles, Modbus clients, heartbeat, records.\n",
      {},
      {{"url", "URL",
        std::string("the status server (default ") + kDefaultUrl +
            "; pickcelld's http.bind and http.port)"},
       {"json", "", "print the /status.json document as the server sent it"}},
      {},
      {{"0", "the status was read (whatever the cell's state)"},
       {"1", "no answer from the server, or an answer that is not a pickcell status"},
       {"2", "usage error"}}};
  return spec;
}

int runStatus(const io::ParsedArgs& args, const Console& console) {
  if (!args.positional.empty()) {
    throw UsageError(args.command, "unexpected argument '" + args.positional[0] + "'");
  }
  const std::string url_text = args.value("url").value_or(kDefaultUrl);
  const Url url = parseUrl(args.command, url_text);
  std::signal(SIGPIPE, SIG_IGN);  // a server closing early must give an error, not kill us
  httplib::Client client(url.host, url.port);
  client.set_connection_timeout(std::chrono::seconds(2));
  client.set_read_timeout(std::chrono::seconds(5));
  const httplib::Result result = client.Get(url.prefix + "/status.json");
  if (!result) {
    console.err << "pickcell: error: no answer from " << url_text << ": "
                << httplib::to_string(result.error())
                << " (is pickcelld running with http.port set?)\n";
    return kExitNoAnswer;
  }
  if (result->status != 200) {
    console.err << "pickcell: error: " << url_text << "/status.json answered HTTP "
                << result->status << ": " << result->body.substr(0, 200) << "\n";
    return kExitNoAnswer;
  }
  const Json status = Json::parse(result->body, nullptr, false);
  if (status.is_discarded() || !status.is_object() || !status.contains("state") ||
      !status.contains("counts")) {
    console.err << "pickcell: error: " << url_text
                << "/status.json is not a pickcell status document\n";
    return kExitNoAnswer;
  }
  if (args.flag("json")) {
    console.out << result->body;
  } else {
    printSummary(console.out, status);
  }
  return kExitOk;
}

}  // namespace pickcell::cli
