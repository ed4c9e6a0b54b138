// The one parser of `allowed_clients` entries (used by the Modbus server and the daemon's
// configuration check).
#include <arpa/inet.h>

#include <gtest/gtest.h>

#include "modbus/client_rule.hpp"

namespace pickcell::drivers {
namespace {

std::uint32_t ipv4(const char* text) {
  in_addr a{};
  EXPECT_EQ(inet_pton(AF_INET, text, &a), 1) << text;
  return ntohl(a.s_addr);
}

TEST(ClientRule, PlainAddressIsOneHost) {
  const auto rule = parseClientRule("192.168.10.5");
  ASSERT_TRUE(rule.has_value());
  EXPECT_EQ(rule->prefix_length, 32);
  EXPECT_EQ(rule->mask, 0xffffffffu);
  EXPECT_TRUE(rule->matches(ipv4("192.168.10.5")));
  EXPECT_FALSE(rule->matches(ipv4("192.168.10.6")));
}

TEST(ClientRule, PrefixIsANetworkWithItsHostBitsCleared) {
  const auto rule = parseClientRule("10.1.2.3/8");
  ASSERT_TRUE(rule.has_value());
  EXPECT_EQ(rule->prefix_length, 8);
  EXPECT_EQ(rule->network, ipv4("10.0.0.0"));
  EXPECT_TRUE(rule->matches(ipv4("10.200.0.1")));
  EXPECT_FALSE(rule->matches(ipv4("11.0.0.1")));
  const auto any = parseClientRule("0.0.0.0/0");
  ASSERT_TRUE(any.has_value());
  EXPECT_EQ(any->mask, 0u);
  EXPECT_TRUE(any->matches(ipv4("203.0.113.7")));
  const auto host = parseClientRule("127.0.0.1/32");
  ASSERT_TRUE(host.has_value());
  EXPECT_FALSE(host->matches(ipv4("127.0.0.2")));
}

TEST(ClientRule, AnythingElseIsRefusedWithTheReason) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"plc-1", "is not an IPv4 address"},
      {"", "is not an IPv4 address"},
      {"10.0.0.256", "is not an IPv4 address"},
      {"10.0.0/8", "is not an IPv4 address"},
      {"10.0.0.0/33", "has a prefix length above 32"},
      {"10.0.0.0/", "has a bad prefix length"},
      {"10.0.0.0/-1", "has a bad prefix length"},
      {"10.0.0.0/008", "has a bad prefix length"},
      {"10.0.0.0/8/8", "has a bad prefix length"},
      {"10.0.0.0/ 8", "has a bad prefix length"},
  };
  for (const auto& [text, reason] : cases) {
    std::string why;
    EXPECT_FALSE(parseClientRule(text, &why).has_value()) << text;
    EXPECT_EQ(why, reason) << text;
    EXPECT_FALSE(parseClientRule(text).has_value()) << text;
  }
}

}  // namespace
}  // namespace pickcell::drivers
