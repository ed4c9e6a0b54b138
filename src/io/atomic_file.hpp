// Replacing a file so that a reader, a crash or a power loss never leaves a part of it: the content
// goes to a temporary file in the same directory, which is flushed to disk and then renamed over
// the target; the directory is flushed after the rename.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace pickcell::io {

/// Writes `content` to `path` atomically: a reader sees the old file or the new one, never a part.
/// The file keeps the permissions of the file it replaces (a new file gets 0644).
///
/// The temporary file is `.<name>.tmp-XXXXXX` next to `path` (six letters or digits). A writer
/// holds an advisory lock (flock) on it until the rename; a temporary file of that exact name that
/// nobody holds was left by a writer that died, and is removed by the next write to `path`.
///
/// Throws pickcell::InputError naming `path` if it cannot be written; then no file is created and
/// an existing one is left as it was. The one exception: when flushing the directory fails after
/// the rename, the new content is in place but may not survive a power loss, and the message
/// says so.
void writeFileAtomically(const std::filesystem::path& path, std::string_view content);

/// Renames `from` to `to` (a file or a directory; `to` must not exist) and flushes the parent
/// directories, so the rename survives a power loss. Throws pickcell::InputError naming both;
/// then nothing was renamed.
void renameDurably(const std::filesystem::path& from, const std::filesystem::path& to);

/// Exchanges `a` and `b` (files or directories) so that both or neither changed: when both exist
/// in one rename (renameat2 RENAME_EXCHANGE), when only one exists it is renamed to the other
/// name, when neither exists nothing happens. The parent directories are flushed. Throws
/// pickcell::InputError naming both; then nothing was moved.
void exchangeDurably(const std::filesystem::path& a, const std::filesystem::path& b);

/// Removes `path` and, for a directory, everything in it; nothing when it does not exist. Throws
/// pickcell::InputError naming it.
void removeTree(const std::filesystem::path& path);

/// Creates `directory` and its missing parents, flushing each parent so they survive a power
/// loss. Does nothing for an existing directory. Throws pickcell::InputError naming it.
void createDirectoriesDurably(const std::filesystem::path& directory);

/// The name of the temporary files writeFileAtomically uses for `path`, without the six random
/// characters: `.<name>.tmp-`.
std::string temporaryNamePrefix(const std::filesystem::path& path);

}  // namespace pickcell::io
