#include "service/logging.hpp"

namespace pickcell::service {

std::string priorityPrefix(LogLevel level) {
  return "<" + std::to_string(static_cast<int>(level)) + ">";
}

Logger::Logger(std::ostream& out, LogLevel level) : out_(out), level_(level) {}

void Logger::setLevel(LogLevel level) {
  const std::lock_guard lock(mutex_);
  level_ = level;
}

bool Logger::enabled(LogLevel level) const {
  const std::lock_guard lock(mutex_);
  return static_cast<int>(level) <= static_cast<int>(level_);
}

void Logger::log(LogLevel level, std::string_view message) {
  const std::lock_guard lock(mutex_);
  if (static_cast<int>(level) > static_cast<int>(level_)) return;
  // One record per line: a message with newlines is split so each line keeps its priority.
  std::size_t start = 0;
  while (start <= message.size()) {
    const std::size_t nl = message.find('\n', start);
    const std::string_view line =
        message.substr(start, nl == std::string_view::npos ? std::string_view::npos : nl - start);
    if (!line.empty() || start == 0) out_ << priorityPrefix(level) << line << '\n';
    if (nl == std::string_view::npos) break;
    start = nl + 1;
  }
  out_.flush();
}

}  // namespace pickcell::service
