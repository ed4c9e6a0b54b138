// Typed exceptions for setup, configuration and input errors. Each carries where the problem is
// (a file, and a line or a key path when known) so the message says what, where and what was
// expected. The pick cycle and the solvers never throw these: they return a status.
#pragma once

#include <stdexcept>
#include <string>

namespace pickcell {

/// Bad input: a file that is missing, does not parse or holds an impossible value.
class InputError : public std::runtime_error {
 public:
  /// `file` may be empty; `line` 0 means "no line"; `key` may be empty.
  InputError(std::string file, int line, std::string key, const std::string& reason)
      : std::runtime_error(format(file, line, key, reason)),
        file_(std::move(file)),
        line_(line),
        key_(std::move(key)) {}

  const std::string& file() const { return file_; }
  int line() const { return line_; }
  const std::string& key() const { return key_; }

 private:
  static std::string format(const std::string& file, int line, const std::string& key,
                            const std::string& reason) {
    std::string where = file;
    if (line > 0) where += (where.empty() ? "line " : ":") + std::to_string(line);
    if (!key.empty()) where += (where.empty() ? "" : ": ") + std::string("key '") + key + "'";
    return where.empty() ? reason : where + ": " + reason;
  }

  std::string file_;
  int line_;
  std::string key_;
};

}  // namespace pickcell
