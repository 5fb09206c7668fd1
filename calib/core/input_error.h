// Bad user input (a file, a field, a value) is reported by throwing
// InputError from the I/O layer; tools/ catch it, print it and exit non-zero.
// Programmer errors use CHECK; expected runtime failures (no board in a view,
// a solve that did not converge) are statuses the caller handles.
#pragma once

#include <stdexcept>
#include <string>

namespace mmcal {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message)
      : std::runtime_error(message) {}
  // "<file>: field '<field>': expected <expected>[, got <got>]"
  InputError(const std::string& file, const std::string& field,
             const std::string& expected, const std::string& got = "")
      : std::runtime_error(Format(file, field, expected, got)) {}

 private:
  static std::string Format(const std::string& file, const std::string& field,
                            const std::string& expected,
                            const std::string& got) {
    std::string s = file + ": field '" + field + "': expected " + expected;
    if (!got.empty()) s += ", got " + got;
    return s;
  }
};

}  // namespace mmcal
