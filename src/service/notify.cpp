#include "service/notify.hpp"

#include <systemd/sd-daemon.h>

#include <cstdint>
#include <cstdlib>

namespace pickcell::service {

Notifier::Notifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  enabled_ = socket != nullptr && socket[0] != '\0';
  std::uint64_t usec = 0;
  // > 0: the watchdog is on for this process (WATCHDOG_PID, if set, names us).
  if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0) {
    watchdog_ = std::chrono::microseconds(static_cast<std::int64_t>(usec));
  }
}

bool Notifier::send(const std::string& state) {
  if (!enabled_) return false;
  return sd_notify(0, state.c_str()) > 0;
}

void Notifier::ready() {
  send("READY=1");
}

void Notifier::status(std::string_view text) {
  std::string line(text);
  // STATUS= is one line; a newline would start another assignment.
  for (char& c : line) {
    if (c == '\n') c = ' ';
  }
  send("STATUS=" + line);
}

void Notifier::watchdog() {
  send("WATCHDOG=1");
}

void Notifier::stopping() {
  send("STOPPING=1\nSTATUS=stopping");
}

}  // namespace pickcell::service
