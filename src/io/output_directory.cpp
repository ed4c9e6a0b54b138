#include "io/output_directory.hpp"

#include <fcntl.h>
#include <stdlib.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <string>
#include <system_error>

#include "io/atomic_file.hpp"
#include "io/errors.hpp"

namespace pickcell::io {
namespace {

namespace fs = std::filesystem;

// Absolute, normalised and without a trailing '/': the name the temporary directory goes beside.
fs::path cleanPath(const fs::path& directory) {
  const fs::path absolute = fs::absolute(directory).lexically_normal();
  return absolute.has_filename() ? absolute : absolute.parent_path();
}

// A directory opened and locked (flock) while its writer fills it; -1 when the lock is taken.
int lockDirectory(const fs::path& directory) {
  const int fd = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return -1;
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool isRandomPart(std::string_view text) {
  if (text.size() != 6) return false;
  for (char c : text) {
    if (!std::isalnum(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

// Temporary directories beside `target` whose writer died (nobody holds their lock).
void removeAbandonedTemporaries(const fs::path& target) {
  const std::string prefix = io::temporaryNamePrefix(target);
  std::error_code ec;
  for (fs::directory_iterator it(target.parent_path(), ec), end; !ec && it != end;
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind(prefix, 0) != 0 || !isRandomPart(name.substr(prefix.size()))) continue;
    const int fd = lockDirectory(it->path());
    if (fd < 0) continue;
    std::error_code ignored;
    fs::remove_all(it->path(), ignored);
    ::close(fd);
  }
}

// The nearest existing directory at or above `path`, or the file that stands in the way.
fs::path nearestExisting(const fs::path& path) {
  std::error_code ec;
  fs::path p = path;
  while (!fs::exists(p, ec) && p.has_parent_path() && p.parent_path() != p) p = p.parent_path();
  return p;
}

}  // namespace

std::string whyNotADirectory(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return "does not exist";
  return fs::is_regular_file(path, ec) ? "is a file" : "is not a directory";
}

void checkOutputDirectory(const fs::path& out, bool force, std::string_view force_does) {
  std::error_code ec;
  const fs::path target = cleanPath(out);
  if (!fs::exists(target, ec)) {
    const fs::path existing = nearestExisting(target);
    if (fs::exists(existing, ec) && !fs::is_directory(existing, ec)) {
      throw InputError(out.string(), 0, "",
                       "cannot be created: " + existing.string() + " is a file, not a directory");
    }
    return;
  }
  if (!fs::is_directory(target, ec)) {
    throw InputError(out.string(), 0, "", "exists and is not a directory");
  }
  if (!force && !fs::is_empty(target, ec)) {
    throw InputError(out.string(), 0, "",
                     "exists and is not empty; use --force to " + std::string(force_does));
  }
}

void replaceDirectory(const fs::path& out, const std::function<void(const fs::path&)>& fill) {
  const fs::path target = cleanPath(out);
  io::createDirectoriesDurably(target.parent_path());
  removeAbandonedTemporaries(target);
  std::string name = (target.parent_path() / (io::temporaryNamePrefix(target) + "XXXXXX")).string();
  if (::mkdtemp(name.data()) == nullptr) {
    throw InputError(out.string(), 0, "",
                     "cannot be written: no temporary directory beside it (" +
                         std::string(std::strerror(errno)) + ")");
  }
  const fs::path temporary = name;
  const int lock = lockDirectory(temporary);  // -1 on a file system without flock: no lock
  try {
    ::chmod(temporary.c_str(), 0755);  // mkdtemp makes it 0700; a dataset is for reading
    fill(temporary);
    io::exchangeDurably(temporary, target);  // the old set, if any, is now at the temporary name
  } catch (...) {
    std::error_code ignored;
    fs::remove_all(temporary, ignored);
    if (lock >= 0) ::close(lock);
    throw;
  }
  if (lock >= 0) ::close(lock);
  io::removeTree(temporary);
}

}  // namespace pickcell::io
