// The systemd service notification protocol (sd_notify(3)) for pickcelld: READY=1 once camera
// and Modbus are up, STATUS= lines, WATCHDOG=1 from the cycle loop, STOPPING=1 on shutdown.
// Outside systemd (no NOTIFY_SOCKET) every call does nothing.
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <string_view>

namespace pickcell::service {

class Notifier {
 public:
  /// Reads NOTIFY_SOCKET and WATCHDOG_USEC / WATCHDOG_PID from the environment (libsystemd),
  /// leaving them set (the daemon starts no children that could misuse them).
  Notifier();

  /// Whether a service manager listens (NOTIFY_SOCKET set).
  bool enabled() const { return enabled_; }
  /// The watchdog timeout systemd expects (WatchdogSec=), nullopt when it is off.
  std::optional<std::chrono::microseconds> watchdogTimeout() const { return watchdog_; }

  void ready();
  void status(std::string_view text);
  void watchdog();
  void stopping();
  /// Sends any "KEY=value\n..." text; returns false if it could not be sent.
  bool send(const std::string& state);

 private:
  bool enabled_ = false;
  std::optional<std::chrono::microseconds> watchdog_;
};

}  // namespace pickcell::service
