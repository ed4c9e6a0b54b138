#include "modbus/client_rule.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>

namespace pickcell::drivers {

std::optional<ClientRule> parseClientRule(std::string_view text, std::string* why) {
  const auto fail = [&](const char* reason) -> std::optional<ClientRule> {
    if (why != nullptr) *why = reason;
    return std::nullopt;
  };
  std::string host(text);
  ClientRule rule;
  if (const auto slash = text.find('/'); slash != std::string_view::npos) {
    host = std::string(text.substr(0, slash));
    const std::string_view length = text.substr(slash + 1);
    if (length.empty() || length.size() > 2 ||
        length.find_first_not_of("0123456789") != std::string_view::npos) {
      return fail("has a bad prefix length");
    }
    rule.prefix_length = std::stoi(std::string(length));
    if (rule.prefix_length > 32) return fail("has a prefix length above 32");
  }
  in_addr address{};
  if (inet_pton(AF_INET, host.c_str(), &address) != 1) return fail("is not an IPv4 address");
  rule.mask = rule.prefix_length == 0 ? 0 : ~std::uint32_t{0} << (32 - rule.prefix_length);
  rule.network = ntohl(address.s_addr) & rule.mask;
  return rule;
}

}  // namespace pickcell::drivers
