#include "io/atomic_file.hpp"

#include <fcntl.h>
#include <stdio.h>  // renameat2 (glibc >= 2.28)
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <system_error>

#include "io/errors.hpp"

namespace pickcell::io {
namespace {

namespace fs = std::filesystem;

// mkstemp replaces these six characters with letters and digits.
constexpr std::string_view kRandomPart = "XXXXXX";

std::string errorText() {
  return std::strerror(errno);
}

[[noreturn]] void cannotWrite(const std::string& where, const std::string& reason) {
  throw InputError(where, 0, "", "cannot be written: " + reason);
}

bool isLetterOrDigit(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
}

// Exactly `.<name>.tmp-` and six letters or digits: nothing else is ever removed.
bool isTemporaryName(const std::string& name, const std::string& prefix) {
  if (name.size() != prefix.size() + kRandomPart.size()) return false;
  if (name.compare(0, prefix.size(), prefix) != 0) return false;
  for (std::size_t i = prefix.size(); i < name.size(); ++i) {
    if (!isLetterOrDigit(name[i])) return false;
  }
  return true;
}

bool sameFile(const struct stat& a, const struct stat& b) {
  return a.st_dev == b.st_dev && a.st_ino == b.st_ino;
}

// Removes `temp` if it is a regular file that no writer holds locked. If the lock cannot be taken
// (another writer, or a file system without flock), the file stays.
void removeIfAbandoned(const fs::path& temp) {
  const int fd = ::open(temp.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return;
  struct stat opened {};
  struct stat named {};
  if (::fstat(fd, &opened) == 0 && S_ISREG(opened.st_mode) && ::flock(fd, LOCK_EX | LOCK_NB) == 0 &&
      ::lstat(temp.c_str(), &named) == 0 && sameFile(opened, named)) {
    ::unlink(temp.c_str());
  }
  ::close(fd);
}

void removeStaleTemporaries(const fs::path& dir, const fs::path& path) {
  const std::string prefix = temporaryNamePrefix(path);
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (isTemporaryName(it->path().filename().string(), prefix)) removeIfAbandoned(it->path());
  }
}

// The temporary file, open and locked; removed again unless it was renamed into place.
class TemporaryFile {
 public:
  TemporaryFile(const fs::path& dir, const fs::path& path, const std::string& where);
  ~TemporaryFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!renamed_) ::unlink(name_.c_str());
  }
  TemporaryFile(const TemporaryFile&) = delete;
  TemporaryFile& operator=(const TemporaryFile&) = delete;

  int fd() const { return fd_; }
  const std::string& name() const { return name_; }
  void markRenamed() { renamed_ = true; }

 private:
  int fd_ = -1;
  std::string name_;
  bool renamed_ = false;
};

// A concurrent removeStaleTemporaries may open the new file before it is locked and remove it;
// then the lock is taken after that removal and the name no longer leads to the file: try again.
TemporaryFile::TemporaryFile(const fs::path& dir, const fs::path& path, const std::string& where) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    name_ = (dir / (temporaryNamePrefix(path) + std::string(kRandomPart))).string();
    fd_ = ::mkostemp(name_.data(), O_CLOEXEC);
    if (fd_ < 0) cannotWrite(where, errorText());
    int locked = 0;
    do {
      locked = ::flock(fd_, LOCK_EX);
    } while (locked != 0 && errno == EINTR);
    struct stat opened {};
    struct stat named {};
    // Without flock support (some network file systems) nothing is ever removed: go on unlocked.
    if (locked != 0 || (::fstat(fd_, &opened) == 0 && ::lstat(name_.c_str(), &named) == 0 &&
                        sameFile(opened, named))) {
      return;
    }
    ::close(fd_);
    fd_ = -1;
  }
  cannotWrite(where, "its temporary file was removed while it was being created");
}

void writeAll(const TemporaryFile& temp, std::string_view content, const std::string& where) {
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(temp.fd(), content.data() + done, content.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      cannotWrite(where, "write failed: " + errorText());
    }
    done += static_cast<std::size_t>(n);
  }
}

// After the rename the new file is in place; this makes the rename itself durable.
void syncDirectory(const fs::path& dir, const std::string& where) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  int failed = fd < 0 ? errno : 0;
  if (fd >= 0) {
    if (::fsync(fd) != 0 && errno != EINVAL) failed = errno;  // EINVAL: cannot be synced at all
    ::close(fd);
  }
  if (failed != 0) {
    throw InputError(where, 0, "",
                     "was replaced, but flushing directory '" + dir.string() + "' failed: " +
                         std::strerror(failed) + "; the new content may not survive a power loss");
  }
}

}  // namespace

std::string temporaryNamePrefix(const fs::path& path) {
  return "." + path.filename().string() + ".tmp-";
}

void writeFileAtomically(const fs::path& path, std::string_view content) {
  const std::string where = path.string();
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    cannotWrite(where, "directory '" + dir.string() + "' does not exist");
  }
  if (fs::is_directory(path, ec)) cannotWrite(where, "it is a directory");
  removeStaleTemporaries(dir, path);

  TemporaryFile temp(dir, path, where);
  writeAll(temp, content, where);
  // mkstemp creates 0600; keep the mode of the file being replaced, else make it world-readable
  // like any data file (querying umask would briefly change it for every thread).
  struct stat existing {};
  const mode_t mode = ::stat(path.c_str(), &existing) == 0 ? (existing.st_mode & 07777) : 0644;
  ::fchmod(temp.fd(), mode);
  if (::fsync(temp.fd()) != 0) cannotWrite(where, "fsync failed: " + errorText());
  // Renamed while still open, so the lock is held until the file has its final name.
  if (::rename(temp.name().c_str(), path.c_str()) != 0) {
    cannotWrite(where, "rename failed: " + errorText());
  }
  temp.markRenamed();
  syncDirectory(dir, where);
}

void renameDurably(const fs::path& from, const fs::path& to) {
  const std::string where = from.string() + " -> " + to.string();
  std::error_code ec;
  if (fs::exists(to, ec)) cannotWrite(where, "the destination exists");
  if (::rename(from.c_str(), to.c_str()) != 0) cannotWrite(where, "rename failed: " + errorText());
  const fs::path from_dir = from.has_parent_path() ? from.parent_path() : fs::path(".");
  const fs::path to_dir = to.has_parent_path() ? to.parent_path() : fs::path(".");
  syncDirectory(to_dir, where);
  if (from_dir != to_dir) syncDirectory(from_dir, where);
}

void exchangeDurably(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  const bool has_a = fs::exists(a, ec);
  const bool has_b = fs::exists(b, ec);
  if (!has_a && !has_b) return;
  if (!has_a || !has_b) {
    has_a ? renameDurably(a, b) : renameDurably(b, a);
    return;
  }
  const std::string where = a.string() + " <-> " + b.string();
  if (::renameat2(AT_FDCWD, a.c_str(), AT_FDCWD, b.c_str(), RENAME_EXCHANGE) != 0) {
    cannotWrite(where, "exchange failed: " + errorText());
  }
  const fs::path a_dir = a.has_parent_path() ? a.parent_path() : fs::path(".");
  const fs::path b_dir = b.has_parent_path() ? b.parent_path() : fs::path(".");
  syncDirectory(b_dir, where);
  if (a_dir != b_dir) syncDirectory(a_dir, where);
}

void removeTree(const fs::path& path) {
  std::error_code ec;
  fs::remove_all(path, ec);
  if (ec) throw InputError(path.string(), 0, "", "cannot be removed: " + ec.message());
}

void createDirectoriesDurably(const fs::path& directory) {
  std::error_code ec;
  if (fs::is_directory(directory, ec)) return;
  const fs::path parent = directory.has_parent_path() ? directory.parent_path() : fs::path(".");
  if (parent != directory) createDirectoriesDurably(parent);
  if (!fs::create_directory(directory, ec) && !fs::is_directory(directory)) {
    cannotWrite(directory.string(), "cannot create the directory: " + ec.message());
  }
  syncDirectory(parent, directory.string());
}

}  // namespace pickcell::io
