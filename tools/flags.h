// Per-subcommand command-line flags for the mmcal tool.
//
// Each subcommand declares its flags in a FlagSet bound to the fields of its
// options struct, so `mmcal <command> --help` lists exactly that command's
// flags. Accepted forms: --name=value, --name value, and --name / --noname
// for booleans. Unknown flags and bad values are errors that name the flag.
// Flags live only in tools/; libraries never see them.
#pragma once

#include <cstdint>
#include <string>
#include <variant>
#include <vector>

namespace mmcal {

class FlagSet {
 public:
  FlagSet(std::string command, std::string usage, std::string description);

  void Add(const std::string& name, std::string* value,
           const std::string& help);
  void Add(const std::string& name, double* value, const std::string& help);
  void Add(const std::string& name, int* value, const std::string& help);
  void Add(const std::string& name, uint64_t* value, const std::string& help);
  void Add(const std::string& name, bool* value, const std::string& help);

  // Parses argv[first..argc). Returns false after printing the help
  // (--help) or an error to stderr; *exit_code is then 0 or 2.
  bool Parse(int argc, char** argv, int first, int* exit_code);
  std::string Help() const;

 private:
  struct Flag {
    std::string name;
    std::variant<std::string*, double*, int*, uint64_t*, bool*> target;
    std::string help;
    std::string default_text;
  };
  bool Set(const Flag& flag, const std::string& value, std::string* error);
  std::string command_, usage_, description_;
  std::vector<Flag> flags_;
};

}  // namespace mmcal
