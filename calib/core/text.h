// Numbers as text for messages, reports and files: one spelling of each
// formatting need, shared across mmcal (files kept their own copies before,
// which also clash when a unity build joins them, docs/testing.md).
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

namespace mmcal {

// printf-style formatting into a string of whatever length it needs.
template <typename... Args>
std::string Sprintf(const char* fmt, Args... args) {
  const int n = std::snprintf(nullptr, 0, fmt, args...);
  if (n <= 0) return std::string();
  std::vector<char> buf(static_cast<size_t>(n) + 1);
  std::snprintf(buf.data(), buf.size(), fmt, args...);
  return std::string(buf.data(), static_cast<size_t>(n));
}

// `v` as operator<< writes it, with `precision` significant digits (the
// stream's default 6, or 17 for a double that must read back exactly).
template <typename T>
std::string StreamText(const T& v, int precision = 6) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

// The shortest text (15 to 17 significant digits) that reads back as the
// same double; non-finite values as printf spells them.
inline std::string RoundTripText(double v) {
  char buf[32];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof(buf), "%.*g", precision, v);
    if (!std::isfinite(v) || std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

// A length in metres written in millimetres with `decimals` decimals, no
// unit ("3.2" for 0.0032 m, 1 decimal).
inline std::string MillimetreText(double metres, int decimals) {
  return Sprintf("%.*f", decimals, metres * 1e3);
}

}  // namespace mmcal
