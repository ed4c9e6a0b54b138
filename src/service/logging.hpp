// pickcelld's log: one line per event on stderr, each prefixed with its syslog priority ("<3>"
// error ... "<7>" debug) so journald files it at the right level (SyslogLevelPrefix=, on by
// default). Thread-safe: lines from the cycle, server and main threads never interleave.
#pragma once

#include <mutex>
#include <ostream>
#include <string>
#include <string_view>

#include "service/daemon_config.hpp"

namespace pickcell::service {

class Logger {
 public:
  /// Lines above `level` (less important) are dropped.
  explicit Logger(std::ostream& out, LogLevel level = LogLevel::kInfo);
  Logger(const Logger&) = delete;
  Logger& operator=(const Logger&) = delete;

  void setLevel(LogLevel level);
  bool enabled(LogLevel level) const;

  void log(LogLevel level, std::string_view message);
  void error(std::string_view message) { log(LogLevel::kError, message); }
  void warning(std::string_view message) { log(LogLevel::kWarning, message); }
  void notice(std::string_view message) { log(LogLevel::kNotice, message); }
  void info(std::string_view message) { log(LogLevel::kInfo, message); }
  void debug(std::string_view message) { log(LogLevel::kDebug, message); }

 private:
  mutable std::mutex mutex_;
  std::ostream& out_;
  LogLevel level_;
};

/// "<N>" for a level: the journald / sd-daemon(3) priority prefix.
std::string priorityPrefix(LogLevel level);

}  // namespace pickcell::service
