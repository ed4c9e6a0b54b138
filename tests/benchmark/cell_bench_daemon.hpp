// pickcell-bench-cell's side of the wire: a Modbus client acting as the PLC or an HMI, and a real
// pickcelld started on a file-camera cell with records on or off.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <modbus/modbus.h>

#include "bench_stats.hpp"

namespace pickcell::bench {

int freePort();
long vmRssKb(pid_t pid);

class ModbusClient {
 public:
  explicit ModbusClient(int port);
  ~ModbusClient();
  ModbusClient(const ModbusClient&) = delete;
  ModbusClient& operator=(const ModbusClient&) = delete;
  bool read(int address, int count, std::uint16_t* out);
  bool write(int address, const std::vector<std::uint16_t>& words);
  /// One locate-and-pick request for job; the trigger-to-response time (ms), or < 0 when it
  /// got no answer. *code is the result code.
  double cycle(std::uint16_t job, int* code);
  /// Polls the state register until ready (1); false after timeout.
  bool waitReady(std::chrono::milliseconds timeout);

 private:
  modbus_t* ctx_;
};

struct DaemonSetup {
  std::string binary;             ///< pickcelld
  std::filesystem::path config;   ///< the shipped config directory (pickcelld.yaml and friends)
  std::filesystem::path dir;      ///< holds frame.png; the daemon's files go under dir/name
  std::string name;               ///< "records-off", "records-on"
  bool records = true;            ///< false: records: {enabled: false}
  int http_port = 0;              ///< 0: no status server
};

/// pickcelld on the file camera serving dir/frame.png, with the shipped simulated cell's jobs
/// plus job kJobNotInView, whose target (the flange board) is not in the image.
class Daemon {
 public:
  static constexpr std::uint16_t kJobNotInView = 3;
  explicit Daemon(const DaemonSetup& setup);  ///< writes the config and starts the process
  ~Daemon();                                  ///< stops it if still running
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  pid_t pid() const { return pid_; }
  int modbusPort() const { return modbus_port_; }
  int httpPort() const { return http_port_; }
  std::filesystem::path recordsDirectory() const { return home_ / "state" / "records"; }
  /// The daemon's stderr so far.
  std::string log() const;
  /// SIGUSR1, then the status line it logs ("" when none appeared within 5 s).
  std::string statusLine();
  /// SIGTERM and wait; the exit code (-1: killed by a signal).
  int stop();

 private:
  std::filesystem::path home_;
  int modbus_port_ = 0;
  int http_port_ = 0;
  pid_t pid_ = -1;
};

/// What is in a records directory: JSON records, PNG files, bytes, the highest record id.
struct RecordsOnDisk {
  int json = 0;
  int png = 0;
  std::uintmax_t bytes = 0;
  long max_id = 0;
  int failures = 0;                  ///< records of a result other than success
  int failures_with_images = 0;
  int successes_without_points = 0;  ///< successes whose JSON says 0 detected points
  int image_notes = 0;               ///< records with an "image_note"
};
RecordsOnDisk scanRecords(const std::filesystem::path& directory);

}  // namespace pickcell::bench
