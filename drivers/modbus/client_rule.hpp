// One entry of the Modbus server's `allowed_clients` list: an IPv4 address ("a.b.c.d", a single
// host) or network ("a.b.c.d/n", n 0..32). The one parser of that form, used by the server and by
// the daemon's configuration check.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace pickcell::drivers {

struct ClientRule {
  std::uint32_t network = 0;  ///< host byte order, already masked
  std::uint32_t mask = 0;     ///< host byte order; 0 for /0 (any address)
  int prefix_length = 32;

  /// Whether `address` (IPv4, host byte order) lies in this network.
  bool matches(std::uint32_t address) const { return (address & mask) == network; }
};

/// Parses "a.b.c.d" or "a.b.c.d/n" with n 0..32 (one or two digits). Returns nullopt for anything
/// else and, when `why` is given, says what is wrong ("is not an IPv4 address", "has a bad prefix
/// length", "has a prefix length above 32").
std::optional<ClientRule> parseClientRule(std::string_view text, std::string* why = nullptr);

}  // namespace pickcell::drivers
