#include "tools/flags.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <iostream>
#include <sstream>

namespace mmcal {

std::string FindConfig(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;  // a path that cannot be examined is kept as given
  if (path.empty() ||
      fs::symlink_status(path, ec).type() != fs::file_type::not_found ||
      fs::path(path).is_absolute()) {
    return path;
  }
#ifdef MMCAL_SOURCE_DIR
  const fs::path in_source = fs::path(MMCAL_SOURCE_DIR) / path;
  if (fs::exists(in_source, ec)) return in_source.string();
#endif
  return path;
}
namespace {

std::string DefaultText(
    const std::variant<std::string*, double*, int*, uint64_t*, bool*,
                       std::vector<std::string>*>& t) {
  std::ostringstream s;
  std::visit(
      [&](auto* p) {
        using T = std::decay_t<decltype(*p)>;
        if constexpr (std::is_same_v<T, std::string>) {
          s << '"' << *p << '"';
        } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
          s << "none; repeatable";
        } else if constexpr (std::is_same_v<T, bool>) {
          s << (*p ? "true" : "false");
        } else {
          s << *p;
        }
      },
      t);
  return s.str();
}

}  // namespace

FlagSet::FlagSet(std::string command, std::string usage,
                 std::string description)
    : command_(std::move(command)),
      usage_(std::move(usage)),
      description_(std::move(description)) {}

void FlagSet::Add(const std::string& n, std::string* v, const std::string& h) {
  flags_.push_back({n, v, h, DefaultText(v), std::nullopt});
}
void FlagSet::Add(const std::string& n, double* v, const std::string& h,
                  std::optional<FlagRange> r) {
  flags_.push_back({n, v, h, DefaultText(v), std::move(r)});
}
void FlagSet::Add(const std::string& n, int* v, const std::string& h,
                  std::optional<FlagRange> r) {
  flags_.push_back({n, v, h, DefaultText(v), std::move(r)});
}
void FlagSet::Add(const std::string& n, uint64_t* v, const std::string& h,
                  std::optional<FlagRange> r) {
  flags_.push_back({n, v, h, DefaultText(v), std::move(r)});
}

std::string FlagRange::Text() const {
  const auto bound = [](double b) {
    if (std::isinf(b)) return std::string(b < 0 ? "-inf" : "inf");
    std::ostringstream s;
    if (b == std::floor(b) && std::abs(b) < 1e15) {
      s << static_cast<long long>(b);
    } else {
      s << b;
    }
    return s.str();
  };
  return (min_open ? "(" : "[") + bound(min) + ", " + bound(max) +
         (std::isinf(max) ? ")" : "]");
}
void FlagSet::Add(const std::string& n, bool* v, const std::string& h) {
  flags_.push_back({n, v, h, DefaultText(v), std::nullopt});
}
void FlagSet::Add(const std::string& n, std::vector<std::string>* v,
                  const std::string& h) {
  flags_.push_back({n, v, h, DefaultText(v), std::nullopt});
}

std::string FlagSet::Help() const {
  std::ostringstream s;
  s << "usage: mmcal " << command_ << " " << usage_ << "\n\n"
    << description_ << "\n\nflags:\n";
  for (const Flag& f : flags_) {
    s << "  --" << f.name << "  (default " << f.default_text;
    if (f.range) s << ", range " << f.range->Text();
    s << ")\n      " << f.help << "\n";
  }
  s << "  --help\n      show this help\n";
  return s.str();
}

bool FlagSet::Set(const Flag& flag, const std::string& value,
                  std::string* error) {
  bool ok = std::visit(
      [&](auto* p) -> bool {
        using T = std::decay_t<decltype(*p)>;
        char* end = nullptr;
        errno = 0;
        if constexpr (std::is_same_v<T, std::string>) {
          *p = value;
          return true;
        } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
          p->push_back(value);
          return true;
        } else if constexpr (std::is_same_v<T, bool>) {
          if (value == "true" || value == "1" || value == "yes")
            *p = true;
          else if (value == "false" || value == "0" || value == "no")
            *p = false;
          else
            return false;
          return true;
        } else if constexpr (std::is_same_v<T, double>) {
          const double d = std::strtod(value.c_str(), &end);
          if (value.empty() || *end != '\0' || errno || !std::isfinite(d))
            return false;
          *p = d;
          return true;
        } else if constexpr (std::is_same_v<T, int>) {
          const long l = std::strtol(value.c_str(), &end, 10);
          if (value.empty() || *end != '\0' || errno || l < INT32_MIN ||
              l > INT32_MAX)
            return false;
          *p = static_cast<int>(l);
          return true;
        } else {
          if (!value.empty() && value[0] == '-') return false;
          const unsigned long long u = std::strtoull(value.c_str(), &end, 10);
          if (value.empty() || *end != '\0' || errno) return false;
          *p = u;
          return true;
        }
      },
      flag.target);
  if (ok && flag.range) {
    double v = 0.0;
    std::visit(
        [&](auto* p) {
          using T = std::decay_t<decltype(*p)>;
          if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>)
            v = static_cast<double>(*p);
        },
        flag.target);
    if (!flag.range->Contains(v)) {
      *error = "flag --" + flag.name + ": expected a value in " +
               flag.range->Text() +
               (flag.range->why.empty() ? "" : " (" + flag.range->why + ")") +
               ", got '" + value + "'";
      return false;
    }
  }
  if (!ok) {
    const char* kinds[] = {"a string",      "a finite number",
                           "an integer",    "a non-negative integer",
                           "true or false", "a string"};
    *error = "flag --" + flag.name + ": expected " +
             kinds[flag.target.index()] + ", got '" + value + "'";
  }
  return ok;
}

bool FlagSet::Parse(int argc, char** argv, int first, int* exit_code) {
  for (int i = first; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h" || arg == "--helpfull") {
      std::cout << Help();
      *exit_code = 0;
      return false;
    }
    if (arg.rfind("--", 0) != 0) {
      std::cerr << "mmcal " << command_ << ": unexpected argument '" << arg
                << "' (flags start with --; see --help)\n";
      *exit_code = 2;
      return false;
    }
    std::string name = arg.substr(2), value;
    bool has_value = false;
    const size_t eq = name.find('=');
    if (eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    const Flag* flag = nullptr;
    bool negated = false;
    for (const Flag& f : flags_) {
      if (f.name == name) flag = &f;
      if (!has_value && "no" + f.name == name &&
          std::holds_alternative<bool*>(f.target)) {
        flag = &f;
        negated = true;
      }
    }
    if (!flag) {
      std::cerr << "mmcal " << command_ << ": unknown flag --" << name
                << " (see --help)\n";
      *exit_code = 2;
      return false;
    }
    if (!has_value) {
      if (std::holds_alternative<bool*>(flag->target)) {
        value = negated ? "false" : "true";
      } else if (i + 1 < argc) {
        value = argv[++i];
      } else {
        std::cerr << "mmcal " << command_ << ": flag --" << name
                  << " needs a value\n";
        *exit_code = 2;
        return false;
      }
    }
    std::string error;
    if (!Set(*flag, value, &error)) {
      std::cerr << "mmcal " << command_ << ": " << error << "\n";
      *exit_code = 2;
      return false;
    }
  }
  return true;
}

bool ParseShard(const std::string& text, int* index, int* count) {
  const size_t slash = text.find('/');
  if (slash == std::string::npos) return false;
  try {
    size_t used = 0;
    const int i = std::stoi(text.substr(0, slash), &used);
    if (used != slash) return false;
    const std::string n_text = text.substr(slash + 1);
    const int n = std::stoi(n_text, &used);
    if (used != n_text.size() || !(n >= 1 && i >= 0 && i < n)) return false;
    *index = i;
    *count = n;
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

void AddLabFlags(FlagSet* flags, std::string* scene_path, std::string* rig_path,
                 int* max_board_views, int* scans_per_stop) {
  flags->Add("scene", scene_path, "scene file");
  flags->Add("rig", rig_path, "rig file (the truth)");
  flags->Add(
      "views", max_board_views,
      "board pairs to render (-1: every pose of the scene file)",
      FlagRange::Between(-1, kMaxFlagBoardViews).Because(kBoardViewsCost));
  flags->Add("scans_per_stop", scans_per_stop,
             "lidar scans at each servo stop (static mode)",
             FlagRange::Between(1, 100));
}

}  // namespace mmcal
