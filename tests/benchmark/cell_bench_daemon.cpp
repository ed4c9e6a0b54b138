#include "cell_bench_daemon.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "cell/register_map.hpp"
#include "support/free_port.hpp"

namespace pickcell::bench {

namespace fs = std::filesystem;
using cell::reg::kRequestId;
using cell::reg::kResultBase;
using cell::reg::kResultEnd;

int freePort() { return testing::freePort(); }

long vmRssKb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::strtol(line.c_str() + 6, nullptr, 10);
  }
  return -1;
}

ModbusClient::ModbusClient(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
  modbus_set_response_timeout(ctx_, 2, 0);
  for (int i = 0; i < 200 && modbus_connect(ctx_) != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

ModbusClient::~ModbusClient() {
  modbus_close(ctx_);
  modbus_free(ctx_);
}

bool ModbusClient::read(int address, int count, std::uint16_t* out) {
  return modbus_read_registers(ctx_, address, count, out) == count;
}

bool ModbusClient::write(int address, const std::vector<std::uint16_t>& words) {
  return modbus_write_registers(ctx_, address, static_cast<int>(words.size()), words.data()) ==
         static_cast<int>(words.size());
}

double ModbusClient::cycle(std::uint16_t job, int* code) {
  std::uint16_t id = 0;
  if (!read(kRequestId, 1, &id)) return -1;
  ++id;
  std::vector<std::uint16_t> words(15, 0);
  words[0] = 1;  // locate-and-pick
  words[1] = job;
  words[14] = id;
  const auto start = Clock::now();
  if (!write(200, words)) return -1;
  std::uint16_t block[kResultEnd - kResultBase];
  for (;;) {
    if (!read(kResultBase, kResultEnd - kResultBase, block)) return -1;
    if (block[0] == id) break;
    if (Clock::now() - start > std::chrono::seconds(10)) return -1;
    // A PLC polls; 0.5 ms adds at most about that to the measured latency.
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  *code = block[1];
  return ms(Clock::now() - start);
}

bool ModbusClient::waitReady(std::chrono::milliseconds timeout) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    std::uint16_t state = 0;
    if (read(2, 1, &state) && state == 1) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

namespace {

std::string readText(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The shipped simulated cell's configuration, on the file camera, with this daemon's ports,
// state directory and records switch, and one more job whose target is not in the image.
void writeConfig(const DaemonSetup& setup, const fs::path& home, int modbus_port) {
  YAML::Node config = YAML::LoadFile((setup.config / "pickcelld.yaml").string());
  YAML::Node camera;
  camera["driver"] = "file";
  camera["file"]["path"] = (setup.dir / "frame.png").string();
  config["camera"] = camera;
  config["modbus"]["port"] = modbus_port;
  config["http"]["port"] = setup.http_port;
  config["state_directory"] = (home / "state").string();
  // notice: SIGUSR1's status line is logged, a success's cycle line (info) is not.
  config["log"]["level"] = "notice";
  if (!setup.records) {
    YAML::Node records;
    records["enabled"] = false;
    config["records"] = records;
  }
  YAML::Node job = YAML::Clone(config["jobs"][0]);
  job["id"] = static_cast<int>(Daemon::kJobNotInView);
  job["name"] = "target not in view";
  job["target_file"] = "flange-board.yaml";
  config["jobs"].push_back(job);
  YAML::Emitter out;
  out << config;
  std::ofstream(home / "pickcelld.yaml") << out.c_str() << "\n";
}

}  // namespace

Daemon::Daemon(const DaemonSetup& setup)
    : home_(setup.dir / setup.name), modbus_port_(freePort()), http_port_(setup.http_port) {
  fs::create_directories(home_);
  for (const auto& entry : fs::directory_iterator(setup.config)) {
    if (entry.path().extension() == ".yaml" && entry.path().filename() != "pickcelld.yaml") {
      fs::copy_file(entry.path(), home_ / entry.path().filename());
    }
  }
  writeConfig(setup, home_, modbus_port_);
  pid_ = ::fork();
  if (pid_ == 0) {
    const int fd = ::open((home_ / "daemon.log").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    ::dup2(fd, STDERR_FILENO);
    const std::string config_path = (home_ / "pickcelld.yaml").string();
    ::execl(setup.binary.c_str(), setup.binary.c_str(), "--config", config_path.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  if (pid_ < 0) throw std::runtime_error("fork failed");
}

Daemon::~Daemon() {
  if (pid_ > 0) stop();
}

std::string Daemon::log() const {
  return readText(home_ / "daemon.log");
}

std::string Daemon::statusLine() {
  const std::size_t before = log().size();
  ::kill(pid_, SIGUSR1);
  for (int i = 0; i < 100; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const std::string text = log();
    const std::size_t at = text.find("status: ", before);
    if (at == std::string::npos) continue;
    const std::size_t end = text.find('\n', at);
    if (end == std::string::npos) continue;
    return text.substr(at + 8, end - at - 8);
  }
  return "";
}

int Daemon::stop() {
  if (pid_ <= 0) return -1;
  ::kill(pid_, SIGTERM);
  int status = 0;
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

namespace {

void countRecord(const fs::path& path, RecordsOnDisk& on_disk) {
  const auto record = nlohmann::json::parse(readText(path), nullptr, false);
  if (!record.is_object()) return;
  const bool success = record.value("result", std::string()) == "success";
  on_disk.failures += success ? 0 : 1;
  on_disk.failures_with_images += !success && record.value("image", nlohmann::json()).is_string();
  on_disk.successes_without_points += success && record.value("detected_points", -1) == 0;
  on_disk.image_notes += record.contains("image_note");
}

}  // namespace

RecordsOnDisk scanRecords(const fs::path& directory) {
  RecordsOnDisk on_disk;
  std::error_code ec;
  for (fs::directory_iterator it(directory, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path& path = it->path();
    const std::string name = path.filename().string();
    std::error_code size_ec;
    const auto size = fs::file_size(path, size_ec);
    if (!size_ec) on_disk.bytes += size;
    if (path.extension() == ".png") {
      ++on_disk.png;
    } else if (path.extension() == ".json") {
      ++on_disk.json;
      on_disk.max_id = std::max(on_disk.max_id, std::strtol(name.c_str(), nullptr, 10));
      countRecord(path, on_disk);
    }
  }
  return on_disk;
}

}  // namespace pickcell::bench
