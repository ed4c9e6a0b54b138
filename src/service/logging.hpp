// pickcelld's log. Two outputs:
// - text (a terminal, a pipe, a file): one line per event, "2025-06-01T09:14:03.512Z warning
//   status: fault: camera_fault" (UTC, milliseconds, the level's name);
// - the journal, when stderr is the journal's stream (JOURNAL_STREAM matches it, as under
//   systemd): each event is one journal entry sent with sd_journal_sendv, with PRIORITY, and the
//   cycle lines also with PICKCELL_* fields (`journalctl -u pickcelld
//   PICKCELL_RESULT=target_not_found`). If the journal socket refuses an entry, the line goes to
//   the stream with its "<N>" priority prefix (sd-daemon(3)) so journald still files it right.
// Thread-safe: lines from the cycle, server and main threads never interleave.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <ostream>
#include <span>
#include <string>
#include <string_view>

#include "service/daemon_config.hpp"
#include "service/journal.hpp"

namespace pickcell::cell {
struct CycleOutcome;
}

namespace pickcell::service {

enum class LogOutput { kText, kJournal };

/// kJournal when this process's stderr is the journal (see journal.hpp), else kText.
LogOutput stderrLogOutput();

/// The journal fields of one cycle's line.
struct CycleLogFields {
  std::uint32_t request_id = 0;  ///< PICKCELL_REQUEST_ID
  std::string command;           ///< PICKCELL_COMMAND: "locate_and_pick", ...
  std::uint32_t job = 0;         ///< PICKCELL_JOB
  std::string result;            ///< PICKCELL_RESULT: "success", "target_not_found", ...
  std::uint32_t cycle_ms = 0;    ///< PICKCELL_CYCLE_MS
};

CycleLogFields cycleLogFields(const cell::CycleOutcome& outcome);

class Logger {
 public:
  /// Lines above `level` (less important) are dropped. With kJournal, `out` is only the fallback
  /// when the journal socket refuses an entry (pass std::cerr: it is the journal's stream).
  explicit Logger(std::ostream& out, LogLevel level = LogLevel::kInfo,
                  LogOutput output = LogOutput::kText);
  Logger(const Logger&) = delete;
  Logger& operator=(const Logger&) = delete;

  void setLevel(LogLevel level);
  bool enabled(LogLevel level) const;
  LogOutput output() const { return output_; }

  void log(LogLevel level, std::string_view message);
  void error(std::string_view message) { log(LogLevel::kError, message); }
  void warning(std::string_view message) { log(LogLevel::kWarning, message); }
  void notice(std::string_view message) { log(LogLevel::kNotice, message); }
  void info(std::string_view message) { log(LogLevel::kInfo, message); }
  void debug(std::string_view message) { log(LogLevel::kDebug, message); }
  /// One cycle's line; in the journal with `fields` as PICKCELL_* fields.
  void cycle(const CycleLogFields& fields, LogLevel level, std::string_view message);

  /// Journal entries refused by the socket (each then written to `out` as a prefixed line).
  std::uint64_t journalFailures() const;

 private:
  void emit(LogLevel level, std::string_view message, std::span<const JournalField> fields);
  void writeLines(LogLevel level, std::string_view message, bool prefixed);

  mutable std::mutex mutex_;
  std::ostream& out_;
  LogLevel level_;
  const LogOutput output_;
  std::uint64_t journal_failures_ = 0;
};

/// "<N>" for a level: the journald / sd-daemon(3) priority prefix.
std::string priorityPrefix(LogLevel level);

/// "2025-06-01T09:14:03.512Z" (UTC, milliseconds): the text output's time stamp and a cycle
/// record's time.
std::string utcTimestamp(std::chrono::system_clock::time_point when);

}  // namespace pickcell::service
