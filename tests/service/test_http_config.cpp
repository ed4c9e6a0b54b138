// The `http:` keys of pickcelld's configuration (README "Configuration"):
// defaults, values, mistakes refused with the key path, and that changing them
// needs a restart.
#include <gtest/gtest.h>

#include <string>

#include "io/errors.hpp"
#include "service/daemon_config.hpp"
#include "support/daemon_configs.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::service {
namespace {

using pickcell::testing::TempDir;

DaemonConfig load(const TempDir &dir, const std::string &extra) {
  dir.write("pickcelld.yaml", testing::minimalDaemonConfig() +
                                  "state_directory: state\n" + extra);
  return loadDaemonConfig(dir / "pickcelld.yaml");
}

TEST(HttpConfig, DefaultsAreLocalhost8080ForAnyClient) {
  TempDir dir;
  const DaemonConfig c = load(dir, "");
  EXPECT_EQ(c.http.bind, "127.0.0.1");
  EXPECT_EQ(c.http.port, 8080);
  EXPECT_TRUE(c.http.allowed_clients.empty());
}

TEST(HttpConfig, ValuesAreRead) {
  TempDir dir;
  const DaemonConfig c =
      load(dir, "http: {bind: 0.0.0.0, port: 0, allowed_clients: "
                "[192.168.10.0/24, 10.0.0.5]}\n");
  EXPECT_EQ(c.http.bind, "0.0.0.0");
  EXPECT_EQ(c.http.port, 0); // off
  EXPECT_EQ(c.http.allowed_clients,
            (std::vector<std::string>{"192.168.10.0/24", "10.0.0.5"}));
}

TEST(HttpConfig, MistakesNameTheirKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"http: {bind: localhost}\n", "http.bind"},
      {"http: {port: 70000}\n", "http.port"},
      {"http: {port: web}\n", "http.port"},
      {"http: {allowed_clients: [10.0.0.1, 10.0.0.0/33]}\n",
       "http.allowed_clients[1]"},
      {"http: {allowed_clients: 10.0.0.1}\n", "http.allowed_clients"},
      {"http: {threads: 8}\n", "http.threads"},
  };
  for (const auto &[text, key] : cases) {
    TempDir dir;
    try {
      load(dir, text);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InputError &e) {
      EXPECT_EQ(e.key(), key) << text << ": " << e.what();
      EXPECT_GT(e.line(), 0) << e.what();
    }
  }
}

TEST(HttpConfig, ChangingItNeedsARestart) {
  TempDir dir;
  const DaemonConfig running = load(dir, "http: {port: 8080}\n");
  const DaemonConfig fresh = load(dir, "http: {port: 8081}\n");
  const std::vector<std::string> changed = restartOnlyChanges(running, fresh);
  ASSERT_EQ(changed.size(), 1u);
  EXPECT_EQ(changed[0], "http.port (8080 -> 8081)");
}

} // namespace
} // namespace pickcell::service
