// Every installed program of the build as a user and help2man meet it: --help (usage on stdout,
// exit 0, laid out for help2man), -h, --version ("<program> <version>"), a bad option (exit 2,
// the option named, --help pointed at); then pickcell-sim-plc finding the daemon through its
// configuration and pickcell-camera-probe reading a pickcelld.yaml as it is.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "daemon_harness.hpp"

namespace pickcell::integration {
namespace {

struct Output {
  int code = -1;
  std::string out;
  std::string err;
};

// Runs `argv` with stdout and stderr in files of `dir`; killed after `timeout`.
Output runProgram(const std::vector<std::string>& argv, const fs::path& dir,
                  milliseconds timeout = milliseconds(20000)) {
  static int counter = 0;
  const fs::path base = dir / ("run-" + std::to_string(counter++));
  std::vector<std::string> args = argv;
  std::vector<char*> c_args;
  for (auto& a : args) c_args.push_back(a.data());
  c_args.push_back(nullptr);
  const std::string out_file = base.string() + ".out";
  const std::string err_file = base.string() + ".err";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600), STDOUT_FILENO);
    ::dup2(::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600), STDERR_FILENO);
    ::execv(c_args[0], c_args.data());
    ::_exit(127);
  }
  Output o;
  const auto deadline = Clock::now() + timeout;
  int status = 0;
  while (::waitpid(pid, &status, WNOHANG) == 0) {
    if (Clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(milliseconds(5));
  }
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  o.out = readText(out_file);
  o.err = readText(err_file);
  return o;
}

struct Program {
  const char* name;
  const char* binary;
};

const Program kPrograms[] = {
    {"pickcell", PICKCELL_TOOL_BINARY},
    {"pickcelld", PICKCELLD_BINARY},
    {"pickcell-sim-plc", PICKCELL_SIM_PLC_BINARY},
    {"pickcell-camera-probe", PICKCELL_CAMERA_PROBE_BINARY},
    {"pickcell-synth", PICKCELL_SYNTH_BINARY},
};

void PrintTo(const Program& program, std::ostream* os) {
  *os << program.name;
}

// "pickcell_sim_plc": a test name has no '-'.
std::string testName(const ::testing::TestParamInfo<Program>& param) {
  std::string name = param.param.name;
  for (char& c : name) c = c == '-' ? '_' : c;
  return name;
}

class Programs : public ::testing::TestWithParam<Program> {
 protected:
  ScratchDir dir_;
};

TEST_P(Programs, HelpVersionAndABadOption) {
  const Program& p = GetParam();
  const Output help = runProgram({p.binary, "--help"}, dir_.path());
  EXPECT_EQ(help.code, 0) << help.err;
  EXPECT_EQ(help.err, "");
  EXPECT_EQ(help.out.rfind(std::string("Usage: ") + p.name + " ", 0), 0u) << help.out;
  // A description line, then the options, each at the start of a line indented by two spaces,
  // and the exit status.
  const std::size_t options = help.out.find("\nOptions:\n  -");
  EXPECT_NE(options, std::string::npos) << help.out;
  EXPECT_LT(help.out.find('\n'), options);
  EXPECT_NE(help.out.find("\n  -h, --help "), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("\n  --version "), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("\nExit status:\n  0  "), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("\n  2  usage"), std::string::npos) << help.out;
  EXPECT_EQ(runProgram({p.binary, "-h"}, dir_.path()).out, help.out);

  const Output version = runProgram({p.binary, "--version"}, dir_.path());
  EXPECT_EQ(version.code, 0) << version.err;
  EXPECT_EQ(version.out, std::string(p.name) + " " + PICKCELL_PROJECT_VERSION + "\n");
  EXPECT_EQ(version.err, "");

  const Output bad = runProgram({p.binary, "--no-such-option"}, dir_.path());
  EXPECT_EQ(bad.code, 2) << bad.err;
  EXPECT_EQ(bad.out, "");
  EXPECT_NE(bad.err.find("unknown option '--no-such-option'"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find(std::string(p.name) + " --help"), std::string::npos) << bad.err;
}

// The man page help2man makes from --help and --version has the usual sections.
TEST_P(Programs, Help2manMakesAManPage) {
  if (!fs::exists("/usr/bin/help2man")) GTEST_SKIP() << "help2man is not installed";
  const Program& p = GetParam();
  const fs::path page = dir_ / "page.1";
  const Output made = runProgram(
      {"/usr/bin/help2man", "--no-info", "--output", page.string(), p.binary}, dir_.path());
  ASSERT_EQ(made.code, 0) << made.err;
  const std::string man = readText(page);
  EXPECT_NE(man.find(".SH NAME\n" + std::string(p.name)), std::string::npos) << man;
  EXPECT_NE(man.find(".SH SYNOPSIS\n.B " + std::string(p.name) + "\n"), std::string::npos) << man;
  EXPECT_NE(man.find(".SH DESCRIPTION\n"), std::string::npos) << man;
  EXPECT_NE(man.find(".SH OPTIONS\n"), std::string::npos) << man;
  EXPECT_NE(man.find("\\fB\\-\\-version\\fR\n"), std::string::npos) << man;
  EXPECT_NE(man.find(".SS \"Exit status:\""), std::string::npos) << man;
  EXPECT_NE(man.find(PICKCELL_PROJECT_VERSION), std::string::npos) << man;
}

INSTANTIATE_TEST_SUITE_P(Installed, Programs, ::testing::ValuesIn(kPrograms), testName);

TEST(SimPlcProgram, FindsTheDaemonThroughTheConfiguration) {
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = copyShippedSimCell(dir.path(), port);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  // No --port: the configuration's modbus.bind and modbus.port.
  const Output tool = runProgram({PICKCELL_SIM_PLC_BINARY, "--config", config_file.string(),
                                  "--cycles", "1", "--connect-timeout-ms", "20000"},
                                 dir.path(), milliseconds(40000));
  EXPECT_EQ(tool.code, 0) << tool.out << tool.err << daemon.log();
  EXPECT_NE(tool.out.find("pickcelld at 127.0.0.1:" + std::to_string(port) + ": map version"),
            std::string::npos)
      << tool.out;
  EXPECT_NE(tool.out.find("1 of 1 cycles good"), std::string::npos) << tool.out;

  // --port wins over the configuration.
  const int other = freePort();
  const Output elsewhere =
      runProgram({PICKCELL_SIM_PLC_BINARY, "--config", config_file.string(), "--port",
                  std::to_string(other), "--connect-timeout-ms", "300"},
                 dir.path());
  EXPECT_EQ(elsewhere.code, 3) << elsewhere.out << elsewhere.err;
  EXPECT_NE(elsewhere.err.find("no connection to pickcelld within 300 ms: cannot connect to "
                               "127.0.0.1:" +
                               std::to_string(other)),
            std::string::npos)
      << elsewhere.err;
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();

  // modbus.port 0 (any free port) cannot be found from the file.
  const fs::path any_port = copyShippedSimCell(dir.path(), 0);
  const Output zero =
      runProgram({PICKCELL_SIM_PLC_BINARY, "--config", any_port.string()}, dir.path());
  EXPECT_EQ(zero.code, 2) << zero.out << zero.err;
  EXPECT_NE(zero.err.find("key 'modbus.port': is 0"), std::string::npos) << zero.err;
}

TEST(CameraProbeProgram, ReadsAPickcelldConfigurationAsItIs) {
  ScratchDir dir;
  const fs::path config_file = copyShippedSimCell(dir.path(), freePort());
  const Output whole = runProgram({PICKCELL_CAMERA_PROBE_BINARY, config_file.string(), "2"},
                                  dir.path(), milliseconds(60000));
  EXPECT_EQ(whole.code, 0) << whole.out << whole.err;
  EXPECT_NE(whole.out.find("driver sim"), std::string::npos) << whole.out;
  EXPECT_NE(whole.out.find("2/2 ok"), std::string::npos) << whole.out;

  // The camera: section alone, as before, beside the files it names.
  const YAML::Node camera = YAML::LoadFile(config_file.string())["camera"];
  YAML::Emitter section;
  section << camera;
  writeText(dir / "camera-only.yaml", section.c_str());
  const Output alone =
      runProgram({PICKCELL_CAMERA_PROBE_BINARY, (dir / "camera-only.yaml").string(), "1"},
                 dir.path(), milliseconds(60000));
  EXPECT_EQ(alone.code, 0) << alone.out << alone.err;
  EXPECT_NE(alone.out.find("1/1 ok"), std::string::npos) << alone.out;

  // A bad camera section names its key; a bad COUNT is a usage error.
  writeText(dir / "bad.yaml", "camera:\n  driver: nope\nmodbus: {port: 1502}\n");
  const Output bad =
      runProgram({PICKCELL_CAMERA_PROBE_BINARY, (dir / "bad.yaml").string()}, dir.path());
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("camera.driver"), std::string::npos) << bad.err;
  const Output count =
      runProgram({PICKCELL_CAMERA_PROBE_BINARY, config_file.string(), "many"}, dir.path());
  EXPECT_EQ(count.code, 2);
  EXPECT_NE(count.err.find("COUNT is 'many', expected an integer 1..1000000"), std::string::npos)
      << count.err;
}

}  // namespace
}  // namespace pickcell::integration
