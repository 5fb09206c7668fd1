// Small shared tools for parallel and reproducible work: parallel loops
// over indices and over fixed chunks, the SplitMix64 mixer that derives
// independent, reproducible seeds (per scan, per row, per image) from one
// master seed, and a seeded subset, so that results depend neither on the
// number of threads nor on the platform's random library.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <thread>
#include <vector>

namespace mmcal {

// SplitMix64 (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// 0 means every core.
inline int ResolveThreadCount(int num_threads) {
  return num_threads > 0
             ? num_threads
             : std::max(1,
                        static_cast<int>(std::thread::hardware_concurrency()));
}

// Runs body(i) for i in [0, n) on `threads` threads (indices handed out one
// at a time); rethrows the first exception once all threads have joined.
template <typename Body>
void ParallelFor(int n, int threads, const Body& body) {
  threads = std::max(1, std::min(threads, n));
  if (threads == 1) {
    for (int i = 0; i < n; ++i) body(i);
    return;
  }
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  auto work = [&]() {
    for (int i = next++; i < n && !failed; i = next++) {
      try {
        body(i);
      } catch (...) {
        if (!failed.exchange(true)) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(work);
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

// Runs body(begin, end) over the chunks [c * 2048, (c + 1) * 2048) of
// [0, n) on `threads` threads (chunks handed out one at a time); the
// chunking does not depend on the thread count. Rethrows the first
// exception once all threads have joined.
template <typename Body>
void ParallelChunks(int64_t n, int threads, const Body& body) {
  constexpr int64_t kChunk = 2048;
  const int64_t chunks = (n + kChunk - 1) / kChunk;  // < 2^31 for n < 4e12
  ParallelFor(static_cast<int>(chunks), threads,
              [&](int c) { body(c * kChunk, std::min(n, (c + 1) * kChunk)); });
}

// The indices 0, 1, ..., n - 1 (the `from` of SeededSubset over a whole
// array).
inline std::vector<int> Iota(int n) {
  std::vector<int> v(n);
  for (int i = 0; i < n; ++i) v[i] = i;
  return v;
}

// A seeded subset of `wanted` entries of `from`, in increasing order of
// their position in `from` (all of `from` when wanted <= 0 or it has no
// more): a partial Fisher-Yates shuffle driven by SplitMix64, the same on
// every platform.
inline std::vector<int> SeededSubset(std::vector<int> from, int wanted,
                                     uint64_t seed) {
  if (wanted <= 0 || static_cast<size_t>(wanted) >= from.size()) return from;
  uint64_t state = seed;
  for (int i = 0; i < wanted; ++i) {
    state = SplitMix64(state);
    const size_t j =
        i + static_cast<size_t>(state % static_cast<uint64_t>(from.size() - i));
    std::swap(from[i], from[j]);
  }
  from.resize(wanted);
  std::sort(from.begin(), from.end());
  return from;
}

}  // namespace mmcal
