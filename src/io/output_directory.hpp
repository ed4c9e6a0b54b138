// An output directory that a program fills with a whole set of files (pickcell-synth's datasets,
// pickcell import-visp's dataset): whether it may be written, and replacing it as a whole so that
// a reader or a crash sees the old set or the new one, never a mix of both.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace pickcell::io {

/// Throws pickcell::InputError naming `out` unless it may take a new set of files: it does not
/// exist (missing parents are fine, but the nearest existing one must be a directory), or it is
/// an empty directory, or a directory and `force` is set. The message for a non-empty directory
/// ends "use --force to <force_does>".
/// Why `path` is not a directory, for a message: "does not exist", "is a file" or "is not a
/// directory" (a device, a socket, a broken link).
std::string whyNotADirectory(const std::filesystem::path& path);

void checkOutputDirectory(const std::filesystem::path& out, bool force,
                          std::string_view force_does);

/// Creates a temporary directory beside `out` (`.<name>.tmp-XXXXXX`, mode 0755), lets `fill`
/// write the new set into it, then exchanges it with `out` in one rename and removes the old set.
/// Temporary directories of writers that died are removed first (a writer holds a lock on its
/// own). When `fill` throws, the temporary directory is removed and `out` is as it was. Throws
/// pickcell::InputError naming the directory when it cannot be created, exchanged or removed.
void replaceDirectory(const std::filesystem::path& out,
                      const std::function<void(const std::filesystem::path&)>& fill);

}  // namespace pickcell::io
