// Per-subcommand command-line flags for the mmcal tool.
//
// Each subcommand declares its flags in a FlagSet bound to the fields of its
// options struct, so `mmcal <command> --help` lists exactly that command's
// flags. Accepted forms: --name=value, --name value, and --name / --noname
// for booleans. Unknown flags and bad values are errors that name the flag.
// Flags live only in tools/; libraries never see them.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace mmcal {

// The values a numeric flag accepts, attached to its definition: a value
// outside is refused before any work, naming the flag and the range (exit
// 2, docs/cli.md). The bounds are inclusive unless marked open.
struct FlagRange {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;  // (min, ...: min itself refused
  std::string why;        // optional: why the limit (printed with it)

  // (0, max]
  static FlagRange Positive(
      double max = std::numeric_limits<double>::infinity()) {
    return {0.0, max, true, ""};
  }
  // (min, max]
  static FlagRange Above(double min,
                         double max = std::numeric_limits<double>::infinity()) {
    return {min, max, true, ""};
  }
  // [min, max]
  static FlagRange Between(double min, double max) {
    return {min, max, false, ""};
  }
  FlagRange& Because(const std::string& reason) {
    why = reason;
    return *this;
  }
  bool Contains(double v) const {
    return (min_open ? v > min : v >= min) && v <= max;
  }
  // "(0, inf)", "[1, 1000]"
  std::string Text() const;
};

// Limits shared by several commands' flags.
inline constexpr int kMaxFlagThreads = 1024;
// The scene files hold at most 1000 board poses (datasets/scene_config.cc).
inline constexpr int kMaxFlagBoardViews = 1000;
inline constexpr const char* kBoardViewsCost =
    "-1: every pose of the scene file; each pair is two rendered PNG images, "
    "about 0.6 s and 0.85 MB a pair (30 pairs: 17.6-21.0 s, 25.5 MB, "
    "docs/benchmarks.md), so 1000 pairs take about 10 min and 850 MB";
// Below this the reference cloud's size explodes: its point count grows as
// 1 / spacing^2 from 1.49 M points, 22.4 MB at the default 0.002 m
// (docs/benchmarks.md).
inline constexpr double kMinReferenceSpacingM = 0.0005;
inline constexpr const char* kReferenceSpacingCost =
    "the reference cloud's point count grows as 1 / spacing^2: 1.49 M points, "
    "22.4 MB at 0.002 m (docs/benchmarks.md), about 24 M points, 360 MB at "
    "0.0005 m";

// A default config path: as given when it exists (relative to the working
// directory) or is absolute, else the same path under the source tree the
// tool was built from, so that `mmcal demo` and `mmcal montecarlo` work from
// any directory of a checkout.
std::string FindConfig(const std::string& path);

class FlagSet {
 public:
  FlagSet(std::string command, std::string usage, std::string description);

  void Add(const std::string& name, std::string* value,
           const std::string& help);
  void Add(const std::string& name, double* value, const std::string& help,
           std::optional<FlagRange> range = std::nullopt);
  void Add(const std::string& name, int* value, const std::string& help,
           std::optional<FlagRange> range = std::nullopt);
  void Add(const std::string& name, uint64_t* value, const std::string& help,
           std::optional<FlagRange> range = std::nullopt);
  void Add(const std::string& name, bool* value, const std::string& help);
  // A repeatable flag: each `--name VALUE` appends VALUE.
  void Add(const std::string& name, std::vector<std::string>* values,
           const std::string& help);

  // Parses argv[first..argc). Returns false after printing the help
  // (--help) or an error to stderr; *exit_code is then 0 or 2.
  bool Parse(int argc, char** argv, int first, int* exit_code);
  std::string Help() const;

 private:
  struct Flag {
    std::string name;
    std::variant<std::string*, double*, int*, uint64_t*, bool*,
                 std::vector<std::string>*>
        target;
    std::string help;
    std::string default_text;
    std::optional<FlagRange> range;
  };
  bool Set(const Flag& flag, const std::string& value, std::string* error);
  std::string command_, usage_, description_;
  std::vector<Flag> flags_;
};

// "I/N" (0 <= I < N) of a --shard flag into *index and *count; false for
// anything else.
bool ParseShard(const std::string& text, int* index, int* count);

// The synthetic lab's flags shared by `mmcal demo` and `mmcal montecarlo`:
// --scene, --rig (the truth), --views and --scans_per_stop.
void AddLabFlags(FlagSet* flags, std::string* scene_path, std::string* rig_path,
                 int* max_board_views, int* scans_per_stop);

}  // namespace mmcal
