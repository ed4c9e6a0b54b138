#include "service/journal.hpp"

// No CODE_FILE/CODE_LINE/CODE_FUNC fields: they would name the build machine's source paths.
#define SD_JOURNAL_SUPPRESS_LOCATION
#include <sys/stat.h>
#include <sys/uio.h>
#include <systemd/sd-journal.h>

#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <vector>

namespace pickcell::service {
namespace {

// A whole decimal number, nothing before or after it.
bool parseDecimal(std::string_view text, std::uint64_t& value) {
  if (text.empty()) return false;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  return error == std::errc{} && end == text.data() + text.size();
}

}  // namespace

bool journalStreamMatches(int fd, const char* journal_stream) {
  if (journal_stream == nullptr) return false;
  const std::string_view text(journal_stream);
  const std::size_t colon = text.find(':');
  std::uint64_t device = 0;
  std::uint64_t inode = 0;
  if (colon == std::string_view::npos || !parseDecimal(text.substr(0, colon), device) ||
      !parseDecimal(text.substr(colon + 1), inode)) {
    return false;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) return false;
  return static_cast<std::uint64_t>(st.st_dev) == device &&
         static_cast<std::uint64_t>(st.st_ino) == inode;
}

bool stderrIsJournal() {
  // A child that inherits the variable but has stderr redirected elsewhere does not match.
  return journalStreamMatches(2, std::getenv("JOURNAL_STREAM"));
}

int sendJournalEntry(int priority, std::string_view message, std::string_view identifier,
                     std::span<const JournalField> fields) {
  // "NAME=value" strings kept alive while the iovecs point into them. libsystemd sends a value
  // with a newline in the protocol's binary-safe form itself.
  std::vector<std::string> items;
  items.reserve(fields.size() + 3);
  items.push_back("MESSAGE=" + std::string(message));
  items.push_back("PRIORITY=" + std::to_string(priority));
  if (!identifier.empty()) items.push_back("SYSLOG_IDENTIFIER=" + std::string(identifier));
  for (const JournalField& field : fields) {
    items.push_back(std::string(field.name) + "=" + field.value);
  }
  std::vector<iovec> iov(items.size());
  for (std::size_t i = 0; i < items.size(); ++i) {
    iov[i].iov_base = items[i].data();
    iov[i].iov_len = items[i].size();
  }
  return sd_journal_sendv(iov.data(), static_cast<int>(iov.size()));
}

}  // namespace pickcell::service
