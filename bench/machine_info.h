// What a benchmark ran on, printed first by every program in bench/
// (docs/benchmarks.md: figures are per processor): the processor model,
// the instruction sets the build was compiled for and those the processor
// has, the cores the process may use, and the load average at the start.
// mmcal has no runtime dispatch: the code runs the compiled-for set
// whatever the processor has beyond it.
#pragma once

#include <sched.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace mmcal {
namespace bench {

// /proc/cpuinfo's first value of `key` ("model name", "flags"), or "".
inline std::string CpuInfoField(const std::string& key) {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key, 0) != 0) continue;
    const std::size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::size_t start = line.find_first_not_of(' ', colon + 1);
    return start == std::string::npos ? "" : line.substr(start);
  }
  return "";
}

// The vector instruction sets among `flags` (a cpuinfo flags line).
inline std::string VectorSets(const std::string& flags) {
  std::istringstream words(flags);
  std::string word, out;
  for (; words >> word;) {
    for (const char* set : {"sse4_2", "avx", "avx2", "fma", "avx512f",
                            "avx512bw", "avx512vl", "asimd", "sve"}) {
      if (word == set) out += (out.empty() ? "" : " ") + word;
    }
  }
  return out.empty() ? "(none of sse4_2 avx avx2 fma avx512)" : out;
}

// The sets this translation unit was compiled for (the build's -m flags).
inline std::string CompiledFor() {
  std::string out = "x86-64 baseline (SSE2)";
#if defined(__aarch64__)
  out = "aarch64 (NEON)";
#endif
#if defined(__SSE4_2__)
  out += " sse4_2";
#endif
#if defined(__AVX__)
  out += " avx";
#endif
#if defined(__AVX2__)
  out += " avx2";
#endif
#if defined(__FMA__)
  out += " fma";
#endif
#if defined(__AVX512F__)
  out += " avx512f";
#endif
  return out;
}

inline void PrintMachineInfo(const char* program) {
  cpu_set_t cpus;
  CPU_ZERO(&cpus);
  const int usable =
      sched_getaffinity(0, sizeof(cpus), &cpus) == 0 ? CPU_COUNT(&cpus) : -1;
  double load[3] = {-1, -1, -1};
  if (getloadavg(load, 3) != 3) load[0] = load[1] = load[2] = -1;
  const std::string model = CpuInfoField("model name");
  const std::string family = CpuInfoField("cpu family");
  const std::string model_number = CpuInfoField("model\t");
  std::printf(
      "%s on: %s (family %s, model %s), %d usable cores, load average "
      "%.2f %.2f %.2f (1, 5, 15 min)\n"
      "  compiled for: %s; the processor has: %s\n",
      program, model.empty() ? "(unknown processor)" : model.c_str(),
      family.empty() ? "?" : family.c_str(),
      model_number.empty() ? "?" : model_number.c_str(), usable, load[0],
      load[1], load[2], CompiledFor().c_str(),
      VectorSets(CpuInfoField("flags")).c_str());
}

}  // namespace bench
}  // namespace mmcal
