// Process-wide counts of the expensive reads and builds: sweeps read, lidar
// clouds built, point-cloud files read, dataset layouts and stereo files
// parsed. The chain (pipeline/chain.h) promises to do each once per run;
// its test reads these counters before and after a run to hold it to that.
// Relaxed atomics: a count, not a synchronisation.
#pragma once

#include <atomic>
#include <cstdint>

namespace mmcal {

struct IoCounters {
  std::atomic<int64_t> sweep_reads{0};           // ReadSweep / ParseSweep
  std::atomic<int64_t> lidar_cloud_builds{0};    // BuildLidarCloud
  std::atomic<int64_t> point_cloud_reads{0};     // ReadPointCloud
  std::atomic<int64_t> dataset_layout_reads{0};  // ReadDatasetLayout
  std::atomic<int64_t> stereo_file_reads{0};     // ReadStereoRigFile
};

inline IoCounters& GlobalIoCounters() {
  static IoCounters counters;
  return counters;
}

inline void Count(std::atomic<int64_t>* counter) {
  counter->fetch_add(1, std::memory_order_relaxed);
}

}  // namespace mmcal
