#include "service/logging.hpp"

#include <time.h>

#include <array>
#include <cstdio>

#include "cell/pick_cycle.hpp"
#include "cell/register_map.hpp"

namespace pickcell::service {
namespace {

constexpr std::string_view kIdentifier = "pickcelld";

int priorityOf(LogLevel level) {
  return static_cast<int>(level);
}

}  // namespace

std::string priorityPrefix(LogLevel level) {
  return "<" + std::to_string(priorityOf(level)) + ">";
}

std::string utcTimestamp(std::chrono::system_clock::time_point when) {
  const auto since_epoch = when.time_since_epoch();
  const auto seconds = std::chrono::floor<std::chrono::seconds>(since_epoch);
  const auto millis = std::chrono::duration_cast<std::chrono::milliseconds>(since_epoch - seconds);
  const time_t whole = static_cast<time_t>(seconds.count());
  tm utc{};
  gmtime_r(&whole, &utc);
  std::array<char, 40> text{};
  const std::size_t n = std::strftime(text.data(), text.size(), "%Y-%m-%dT%H:%M:%S", &utc);
  std::snprintf(text.data() + n, text.size() - n, ".%03dZ", static_cast<int>(millis.count()));
  return text.data();
}

LogOutput stderrLogOutput() {
  return stderrIsJournal() ? LogOutput::kJournal : LogOutput::kText;
}

CycleLogFields cycleLogFields(const cell::CycleOutcome& outcome) {
  const cell::CycleResult& r = outcome.result;
  const std::optional<cell::Command> command =
      r.command == 0 ? cell::Command::kNone : cell::knownCommand(r.command);
  CycleLogFields fields;
  fields.request_id = r.response_id;
  fields.command = command ? std::string(cell::commandName(*command)) : std::to_string(r.command);
  fields.job = r.job;
  fields.result = std::string(cell::resultCodeName(r.code));
  fields.cycle_ms = r.cycle_time_ms;
  return fields;
}

Logger::Logger(std::ostream& out, LogLevel level, LogOutput output)
    : out_(out), level_(level), output_(output) {}

void Logger::setLevel(LogLevel level) {
  const std::lock_guard lock(mutex_);
  level_ = level;
}

bool Logger::enabled(LogLevel level) const {
  const std::lock_guard lock(mutex_);
  return priorityOf(level) <= priorityOf(level_);
}

std::uint64_t Logger::journalFailures() const {
  const std::lock_guard lock(mutex_);
  return journal_failures_;
}

void Logger::log(LogLevel level, std::string_view message) {
  emit(level, message, {});
}

void Logger::cycle(const CycleLogFields& fields, LogLevel level, std::string_view message) {
  const std::array<JournalField, 5> journal_fields{{
      {"PICKCELL_REQUEST_ID", std::to_string(fields.request_id)},
      {"PICKCELL_COMMAND", fields.command},
      {"PICKCELL_JOB", std::to_string(fields.job)},
      {"PICKCELL_RESULT", fields.result},
      {"PICKCELL_CYCLE_MS", std::to_string(fields.cycle_ms)},
  }};
  emit(level, message, journal_fields);
}

void Logger::emit(LogLevel level, std::string_view message, std::span<const JournalField> fields) {
  const std::lock_guard lock(mutex_);
  if (priorityOf(level) > priorityOf(level_)) return;
  if (output_ == LogOutput::kJournal) {
    // One entry, newlines and all: the journal keeps multi-line messages whole.
    while (!message.empty() && message.back() == '\n') message.remove_suffix(1);
    if (sendJournalEntry(priorityOf(level), message, kIdentifier, fields) >= 0) return;
    ++journal_failures_;
    writeLines(level, message, true);
    return;
  }
  writeLines(level, message, false);
}

// One record per line: a message with newlines is split so each line keeps its level.
void Logger::writeLines(LogLevel level, std::string_view message, bool prefixed) {
  const std::string head = prefixed ? priorityPrefix(level)
                                    : utcTimestamp(std::chrono::system_clock::now()) + " " +
                                          std::string(logLevelName(level)) + " ";
  std::size_t start = 0;
  while (start <= message.size()) {
    const std::size_t nl = message.find('\n', start);
    const std::string_view line =
        message.substr(start, nl == std::string_view::npos ? std::string_view::npos : nl - start);
    if (!line.empty() || start == 0) out_ << head << line << '\n';
    if (nl == std::string_view::npos) break;
    start = nl + 1;
  }
  out_.flush();
}

}  // namespace pickcell::service
