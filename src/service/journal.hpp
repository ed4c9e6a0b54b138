// The systemd journal's native protocol, for when pickcelld's stderr is the journal: entries go
// through sd_journal_sendv with their own fields (PICKCELL_RESULT=..., searchable with
// journalctl) instead of as text lines on the stream.
#pragma once

#include <span>
#include <string>
#include <string_view>

namespace pickcell::service {

/// One journal field. `name`: upper-case letters, digits and '_', not starting with '_'.
struct JournalField {
  std::string_view name;
  std::string value;
};

/// True when `journal_stream`, as systemd sets JOURNAL_STREAM ("DEV:INODE", both decimal),
/// names the file `fd` is open on (systemd.exec(5): then the stream is connected to the journal).
/// False for a null, empty or malformed value, or a closed fd.
bool journalStreamMatches(int fd, const char* journal_stream);

/// True when this process's stderr (fd 2) is the journal (JOURNAL_STREAM matches it).
bool stderrIsJournal();

/// Sends one entry: MESSAGE, PRIORITY (syslog level 0..7), SYSLOG_IDENTIFIER and `fields`.
/// Returns 0, or a negative errno when the journal socket could not take it (no journald).
int sendJournalEntry(int priority, std::string_view message, std::string_view identifier,
                     std::span<const JournalField> fields);

}  // namespace pickcell::service
