// mmcal's stereo solve against OpenCV on the same corners.
//
// Data: MakeSyntheticBoardViews(PaperStereoRig(), ChessboardCorners(11, 15,
// 0.045)) with 30 views, 0.3 px Gaussian corner noise, a fixed seed, and no
// outliers (the main comparison; a 2 % outlier variant is also timed, but
// OpenCV has no outlier rejection, so its accuracy there is not comparable).
//
// Timed (each a Google Benchmark, one solve per iteration, real time):
//   mmcal/solve+cov        CalibrateStereo with default config and options:
//                          init (Zhang, PnP, mono BAs), robust joint solve,
//                          k-sigma rounds, statistics and covariance.
//   mmcal/solve_only       the same with compute_covariance = false.
//   mmcal/solve+cov_1thread  the same as solve+cov with num_threads = 1
//                          (clean set only; shows what the 2nd thread buys).
//   opencv/fix_intrinsic   cv::calibrateCamera left + right (CALIB_FIX_K3),
//                          then cv::stereoCalibrate with CALIB_FIX_INTRINSIC.
//   opencv/joint           calibrateCamera left + right (CALIB_FIX_K3), then
//                          stereoCalibrate with CALIB_USE_INTRINSIC_GUESS |
//                          CALIB_FIX_K3 (joint refinement like mmcal's).
// The conversion of the views to OpenCV's point vectors is done once before
// timing (it is microseconds; its time is printed).
//
// After the benchmarks a custom main prints the median times, the ratio
// mmcal / OpenCV, the accuracy of each against the truth, and mmcal's own
// solve / covariance split. Repetitions default to 10, randomly interleaved
// (override with --benchmark_repetitions=N and
// --benchmark_enable_random_interleaving=false); --benchmark_filter works as
// usual. Then, when both sides of the main comparison ran, --pairs=N (default
// 10; 0 skips) back-to-back rounds of mmcal/solve+cov and
// opencv/fix_intrinsic give a per-pair ratio that a shared machine's load
// swings disturb less. The mmcal "solve" split is CalibrateStereo's
// summary.solve_time_s, which runs from its start (initialisation included) to
// the end of the last solve; "covariance" is summary.covariance_time_s.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "bench/machine_info.h"
#include "calib/camera/stereo_rig.h"
#include "calib/core/rigid.h"
#include "datasets/synthetic_boards.h"
#include "solvers/stereo_calibration.h"

#include <sys/resource.h>

namespace mmcal {
namespace {

constexpr int kNumViews = 30;
constexpr uint64_t kSeed = 20240611;
constexpr int kMinCorners = 8;  // mmcal's default min_corners_per_view
constexpr double kDeg = M_PI / 180.0;

// ---------------------------------------------------------------- data

struct OpenCvInputs {
  // Per camera: the views that camera saw (>= kMinCorners corners).
  std::vector<std::vector<cv::Point3f>> object_left, object_right;
  std::vector<std::vector<cv::Point2f>> image_left, image_right;
  // Views both cameras saw: the corner ids common to both, in one order.
  std::vector<std::vector<cv::Point3f>> object_stereo;
  std::vector<std::vector<cv::Point2f>> image_stereo_left, image_stereo_right;
  double build_time_ms = 0.0;
};

struct Dataset {
  std::string label;
  double outlier_fraction = 0.0;
  std::vector<Eigen::Vector3d> board;
  SyntheticBoardData data;
  OpenCvInputs cv;
};

OpenCvInputs BuildOpenCvInputs(const std::vector<Eigen::Vector3d>& board,
                               const std::vector<StereoView>& views) {
  const auto start = std::chrono::steady_clock::now();
  OpenCvInputs in;
  auto obj = [&](int id) {
    const Eigen::Vector3d& p = board[id];
    return cv::Point3f(static_cast<float>(p.x()), static_cast<float>(p.y()),
                       static_cast<float>(p.z()));
  };
  auto px = [](const Eigen::Vector2d& uv) {
    return cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
  };
  auto add_mono = [&](const CornerObservations& o,
                      std::vector<std::vector<cv::Point3f>>* objects,
                      std::vector<std::vector<cv::Point2f>>* images) {
    if (static_cast<int>(o.size()) < kMinCorners) return;
    std::vector<cv::Point3f> ob;
    std::vector<cv::Point2f> im;
    for (size_t k = 0; k < o.size(); ++k) {
      ob.push_back(obj(o.corner_ids[k]));
      im.push_back(px(o.pixels[k]));
    }
    objects->push_back(std::move(ob));
    images->push_back(std::move(im));
  };
  for (const StereoView& v : views) {
    add_mono(v.left, &in.object_left, &in.image_left);
    add_mono(v.right, &in.object_right, &in.image_right);
    // Intersection of the corner ids, in the left's order.
    std::map<int, size_t> right_index;
    for (size_t k = 0; k < v.right.size(); ++k)
      right_index[v.right.corner_ids[k]] = k;
    std::vector<cv::Point3f> ob;
    std::vector<cv::Point2f> il, ir;
    for (size_t k = 0; k < v.left.size(); ++k) {
      const auto it = right_index.find(v.left.corner_ids[k]);
      if (it == right_index.end()) continue;
      ob.push_back(obj(v.left.corner_ids[k]));
      il.push_back(px(v.left.pixels[k]));
      ir.push_back(px(v.right.pixels[it->second]));
    }
    if (static_cast<int>(ob.size()) < kMinCorners) continue;
    in.object_stereo.push_back(std::move(ob));
    in.image_stereo_left.push_back(std::move(il));
    in.image_stereo_right.push_back(std::move(ir));
  }
  in.build_time_ms = 1e3 * std::chrono::duration<double>(
                               std::chrono::steady_clock::now() - start)
                               .count();
  return in;
}

Dataset MakeDataset(const std::string& label, double outlier_fraction) {
  Dataset d;
  d.label = label;
  d.outlier_fraction = outlier_fraction;
  d.board = ChessboardCorners(11, 15, 0.045);
  SyntheticBoardOptions options;
  options.num_views = kNumViews;
  options.corner_noise_px = 0.3;
  options.outlier_fraction = outlier_fraction;
  options.seed = kSeed;
  d.data = MakeSyntheticBoardViews(PaperStereoRig(), d.board, options);
  d.cv = BuildOpenCvInputs(d.board, d.data.views);
  return d;
}

const Dataset& Clean() {
  static const Dataset d = MakeDataset("outliers:0", 0.0);
  return d;
}
const Dataset& WithOutliers() {
  static const Dataset d = MakeDataset("outliers:2%", 0.02);
  return d;
}

// ---------------------------------------------------------------- accuracy

struct Accuracy {
  bool valid = false;
  double fx_left_err = 0, fx_right_err = 0;  // px
  double fy_left_err = 0, fy_right_err = 0;  // px
  double rotation_err_deg = 0;               // right_from_left
  double baseline_err_mm = 0;                // |t| - |t_true|
  double translation_err_mm = 0;             // |t - t_true|
  double rms_px = 0;                         // per point, as each reports it
  std::string note;
};

Accuracy Compare(const Eigen::Matrix3d& k_left, const Eigen::Matrix3d& k_right,
                 const Rigid3d& right_from_left, double rms_px) {
  const StereoRig truth = PaperStereoRig();
  Accuracy a;
  a.valid = true;
  a.fx_left_err = k_left(0, 0) - truth.left.fx();
  a.fy_left_err = k_left(1, 1) - truth.left.fy();
  a.fx_right_err = k_right(0, 0) - truth.right.fx();
  a.fy_right_err = k_right(1, 1) - truth.right.fy();
  a.rotation_err_deg = RotationAngleBetween(right_from_left.rotation,
                                            truth.right_from_left.rotation) /
                       kDeg;
  a.baseline_err_mm = 1e3 * (right_from_left.translation.norm() -
                             truth.right_from_left.translation.norm());
  a.translation_err_mm =
      1e3 *
      (right_from_left.translation - truth.right_from_left.translation).norm();
  a.rms_px = rms_px;
  return a;
}

// Results kept for the summary printed after the benchmarks.
std::map<std::string, Accuracy>& Accuracies() {
  static std::map<std::string, Accuracy> m;
  return m;
}
// Per-iteration internal splits (seconds), keyed by benchmark name.
std::map<std::string, std::map<std::string, std::vector<double>>>& Splits() {
  static std::map<std::string, std::map<std::string, std::vector<double>>> m;
  return m;
}

double Median(std::vector<double> x) {
  if (x.empty()) return std::nan("");
  std::sort(x.begin(), x.end());
  const size_t n = x.size();
  return n % 2 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

double Seconds(std::chrono::steady_clock::time_point a,
               std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Process CPU time (all threads), seconds.
double ProcessCpuSeconds() {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec +
         1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// ---------------------------------------------------------------- mmcal

StereoCalibrationResult SolveMmcal(const Dataset& d, bool covariance,
                                   int num_threads) {
  StereoCalibrationOptions options;  // defaults: huber, 4 sigma, 2 threads
  options.compute_covariance = covariance;
  if (num_threads > 0) options.num_threads = num_threads;
  const StereoCalibrationConfig config;  // defaults: k3 fixed, p1 p2 free
  return CalibrateStereo(d.board, d.data.views, 1280, 720, 1280, 720, config,
                         options);
}

// Empty when the result is usable (and has its covariance when asked for).
std::string MmcalProblem(const StereoCalibrationResult& result,
                         bool covariance) {
  if (!result.summary.usable) return "mmcal: " + result.summary.message;
  if (covariance && !result.summary.covariance.ok)
    return "mmcal: no covariance";
  return "";
}

void BM_Mmcal(benchmark::State& state, const std::string& name,
              const Dataset* d, bool covariance, int num_threads) {
  for (auto _ : state) {
    const StereoCalibrationResult result =
        SolveMmcal(*d, covariance, num_threads);
    const std::string problem = MmcalProblem(result, covariance);
    if (!problem.empty()) {
      state.SkipWithError(problem.c_str());
      break;
    }
    const StereoCalibrationSummary& s = result.summary;
    auto& split = Splits()[name];
    split["solve_s"].push_back(s.solve_time_s);
    split["covariance_s"].push_back(s.covariance_time_s);
    split["iterations"].push_back(s.iterations);
    split["outlier_rounds"].push_back(s.outlier_rounds);
    split["rejected"].push_back(s.num_corners_rejected);
    state.counters["solve_ms"] = 1e3 * s.solve_time_s;
    state.counters["cov_ms"] = 1e3 * s.covariance_time_s;
    state.counters["ceres_iters"] = s.iterations;
    state.counters["rounds"] = s.outlier_rounds;
    Accuracy a = Compare(result.rig.left.K(), result.rig.right.K(),
                         result.rig.right_from_left, s.rms_reproj_px_per_point);
    a.note = std::to_string(s.num_corners_rejected) + " rejected";
    Accuracies()[name] = a;
  }
}

// ---------------------------------------------------------------- OpenCV

struct OpenCvResult {
  bool ok = false;
  double left_s = 0, right_s = 0, stereo_s = 0;  // wall time of each call
  double rms_left = 0, rms_right = 0, rms_stereo = 0;
  Accuracy accuracy;
};

// calibrateCamera left and right, then stereoCalibrate on the common views.
OpenCvResult SolveOpenCv(const Dataset& d, bool joint) {
  const OpenCvInputs& in = d.cv;
  const cv::Size size(1280, 720);
  OpenCvResult out;
  const auto t0 = std::chrono::steady_clock::now();
  cv::Mat k_left, dist_left, k_right, dist_right;
  std::vector<cv::Mat> rvecs, tvecs;
  // Distortion model k1 k2 p1 p2 (k3 = 0), as mmcal's default config.
  out.rms_left =
      cv::calibrateCamera(in.object_left, in.image_left, size, k_left,
                          dist_left, rvecs, tvecs, cv::CALIB_FIX_K3);
  const auto t1 = std::chrono::steady_clock::now();
  out.rms_right =
      cv::calibrateCamera(in.object_right, in.image_right, size, k_right,
                          dist_right, rvecs, tvecs, cv::CALIB_FIX_K3);
  const auto t2 = std::chrono::steady_clock::now();
  cv::Mat r, t, e, f;
  const int flags = joint ? (cv::CALIB_USE_INTRINSIC_GUESS | cv::CALIB_FIX_K3)
                          : cv::CALIB_FIX_INTRINSIC;
  out.rms_stereo = cv::stereoCalibrate(
      in.object_stereo, in.image_stereo_left, in.image_stereo_right, k_left,
      dist_left, k_right, dist_right, size, r, t, e, f, flags);
  const auto t3 = std::chrono::steady_clock::now();
  out.left_s = Seconds(t0, t1);
  out.right_s = Seconds(t1, t2);
  out.stereo_s = Seconds(t2, t3);
  out.ok = std::isfinite(out.rms_left) && std::isfinite(out.rms_right) &&
           std::isfinite(out.rms_stereo);
  if (!out.ok) return out;
  Eigen::Matrix3d kl, kr, rot;
  Eigen::Vector3d tr;
  cv::cv2eigen(k_left, kl);
  cv::cv2eigen(k_right, kr);
  cv::cv2eigen(r, rot);
  cv::cv2eigen(t, tr);
  // OpenCV's R, T map left-camera points into the right camera, as
  // right_from_left does; the object points are in metres.
  out.accuracy =
      Compare(kl, kr, Rigid3d(Eigen::Quaterniond(rot), tr), out.rms_stereo);
  char note[160];
  std::snprintf(note, sizeof(note), "mono rms %.3f / %.3f px", out.rms_left,
                out.rms_right);
  out.accuracy.note = note;
  return out;
}

void BM_OpenCv(benchmark::State& state, const std::string& name,
               const Dataset* d, bool joint) {
  if (d->cv.object_stereo.empty()) {
    state.SkipWithError("no view seen by both cameras");
    return;
  }
  for (auto _ : state) {
    const OpenCvResult r = SolveOpenCv(*d, joint);
    if (!r.ok) {
      state.SkipWithError("OpenCV returned a non-finite RMS");
      break;
    }
    auto& split = Splits()[name];
    split["calib_left_s"].push_back(r.left_s);
    split["calib_right_s"].push_back(r.right_s);
    split["stereo_s"].push_back(r.stereo_s);
    state.counters["left_ms"] = 1e3 * r.left_s;
    state.counters["right_ms"] = 1e3 * r.right_s;
    state.counters["stereo_ms"] = 1e3 * r.stereo_s;
    Accuracies()[name] = r.accuracy;
  }
}

// ---------------------------------------------------------------- paired

// The main comparison once more, as back-to-back pairs (mmcal solve+cov, then
// OpenCV fix_intrinsic, order alternating), so that a change of the machine's
// load hits both sides of a pair alike; the ratio is taken per pair.
struct PairedResult {
  int pairs = 0;
  std::vector<double> mmcal_ms, opencv_ms, ratio, mmcal_cpu_ms, opencv_cpu_ms,
      cpu_ratio;
  std::string error;
};

PairedResult RunPairs(const Dataset& d, int pairs) {
  PairedResult p;
  for (int i = 0; i < pairs; ++i) {
    double mm_ms = 0, cv_ms = 0, mm_cpu = 0, cv_cpu = 0;
    for (int side = 0; side < 2; ++side) {
      const bool do_mmcal = (side == 0) == (i % 2 == 0);
      const double c0 = ProcessCpuSeconds();
      const auto t0 = std::chrono::steady_clock::now();
      if (do_mmcal) {
        const StereoCalibrationResult r = SolveMmcal(d, true, 0);
        const std::string problem = MmcalProblem(r, true);
        if (!problem.empty()) {
          p.error = problem;
          return p;
        }
      } else if (!SolveOpenCv(d, false).ok) {
        p.error = "OpenCV returned a non-finite RMS";
        return p;
      }
      const double ms = 1e3 * Seconds(t0, std::chrono::steady_clock::now());
      const double cpu = 1e3 * (ProcessCpuSeconds() - c0);
      (do_mmcal ? mm_ms : cv_ms) = ms;
      (do_mmcal ? mm_cpu : cv_cpu) = cpu;
    }
    p.mmcal_ms.push_back(mm_ms);
    p.opencv_ms.push_back(cv_ms);
    p.ratio.push_back(mm_ms / cv_ms);
    p.mmcal_cpu_ms.push_back(mm_cpu);
    p.opencv_cpu_ms.push_back(cv_cpu);
    p.cpu_ratio.push_back(mm_cpu / cv_cpu);
    ++p.pairs;
  }
  return p;
}

// ---------------------------------------------------------------- main

struct Entry {
  std::string name;
  std::string what;
};
std::vector<Entry>& Entries() {
  static std::vector<Entry> e;
  return e;
}

void Register(const std::string& name, const std::string& what,
              std::function<void(benchmark::State&)> fn) {
  Entries().push_back({name, what});
  benchmark::RegisterBenchmark(name.c_str(), fn)
      ->Iterations(1)
      ->UseRealTime()
      ->MeasureProcessCPUTime()
      ->Unit(benchmark::kMillisecond);
}

void RegisterAll() {
  for (const Dataset* d : {&Clean(), &WithOutliers()}) {
    const std::string suffix = "/" + d->label;
    const std::string mm = "mmcal/solve+cov" + suffix;
    const std::string mm_nocov = "mmcal/solve_only" + suffix;
    const std::string cv_fix = "opencv/fix_intrinsic" + suffix;
    const std::string cv_joint = "opencv/joint" + suffix;
    Register(mm, "mmcal CalibrateStereo, covariance included",
             [=](benchmark::State& s) { BM_Mmcal(s, mm, d, true, 0); });
    Register(mm_nocov, "mmcal CalibrateStereo, compute_covariance=false",
             [=](benchmark::State& s) { BM_Mmcal(s, mm_nocov, d, false, 0); });
    if (d == &Clean()) {
      const std::string mm_1t = "mmcal/solve+cov_1thread" + suffix;
      Register(mm_1t,
               "mmcal CalibrateStereo, covariance included, num_threads=1",
               [=](benchmark::State& s) { BM_Mmcal(s, mm_1t, d, true, 1); });
    }
    Register(cv_fix,
             "OpenCV calibrateCamera x2 + stereoCalibrate(FIX_INTRINSIC)",
             [=](benchmark::State& s) { BM_OpenCv(s, cv_fix, d, false); });
    Register(cv_joint,
             "OpenCV calibrateCamera x2 + "
             "stereoCalibrate(USE_INTRINSIC_GUESS|FIX_K3)",
             [=](benchmark::State& s) { BM_OpenCv(s, cv_joint, d, true); });
  }
}

// Console output as usual, and the real time of every iteration run kept.
class CapturingReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.run_type != Run::RT_Iteration || run.error_occurred) continue;
      if (run.iterations <= 0) continue;
      times_[run.run_name.function_name].push_back(
          run.real_accumulated_time / static_cast<double>(run.iterations));
      cpu_[run.run_name.function_name].push_back(
          run.cpu_accumulated_time / static_cast<double>(run.iterations));
    }
  }
  // Median real time in ms, NaN when the benchmark did not run.
  double MedianMs(const std::string& name) const {
    const auto it = times_.find(name);
    return it == times_.end() ? std::nan("") : 1e3 * Median(it->second);
  }
  double MedianCpuMs(const std::string& name) const {
    const auto it = cpu_.find(name);
    return it == cpu_.end() ? std::nan("") : 1e3 * Median(it->second);
  }
  double MinMs(const std::string& name) const {
    const auto it = times_.find(name);
    if (it == times_.end() || it->second.empty()) return std::nan("");
    return 1e3 * *std::min_element(it->second.begin(), it->second.end());
  }
  int Count(const std::string& name) const {
    const auto it = times_.find(name);
    return it == times_.end() ? 0 : static_cast<int>(it->second.size());
  }

 private:
  std::map<std::string, std::vector<double>> times_;
  std::map<std::string, std::vector<double>> cpu_;  // process CPU time
};

void PrintRatio(const CapturingReporter& rep, const std::string& a,
                const std::string& b, const char* label) {
  const double ta = rep.MedianMs(a), tb = rep.MedianMs(b);
  if (std::isnan(ta) || std::isnan(tb)) return;
  std::printf("  ratio %-42s median %.3f, best-of-n %.3f  (%s)\n", label,
              ta / tb, rep.MinMs(a) / rep.MinMs(b),
              ta / tb <= 1.0 ? "target <= 1.0 met" : "target <= 1.0 NOT met");
}

void PrintPaired(const PairedResult& p) {
  std::printf(
      "\n[outliers:0] paired rounds (mmcal solve+cov vs OpenCV fix_intrinsic, "
      "back to back, order alternating), %d pairs:\n",
      p.pairs);
  if (!p.error.empty()) {
    std::printf("  error: %s\n", p.error.c_str());
    return;
  }
  if (p.pairs == 0) return;
  auto mn = [](const std::vector<double>& x) {
    return *std::min_element(x.begin(), x.end());
  };
  auto mx = [](const std::vector<double>& x) {
    return *std::max_element(x.begin(), x.end());
  };
  std::printf(
      "  real: mmcal median %.1f ms, OpenCV median %.1f ms; per-pair ratio "
      "median %.3f (min %.3f, max %.3f)\n",
      Median(p.mmcal_ms), Median(p.opencv_ms), Median(p.ratio), mn(p.ratio),
      mx(p.ratio));
  std::printf(
      "  cpu (process, all threads): mmcal median %.1f ms, OpenCV median %.1f "
      "ms; "
      "per-pair ratio median %.3f\n",
      Median(p.mmcal_cpu_ms), Median(p.opencv_cpu_ms), Median(p.cpu_ratio));
  std::printf(
      "  => paired ratio mmcal/OpenCV = %.3f (%s)\n", Median(p.ratio),
      Median(p.ratio) <= 1.0 ? "target <= 1.0 met" : "target <= 1.0 NOT met");
}

void PrintSummary(const CapturingReporter& rep, int pairs) {
  std::printf(
      "\n==== stereo solve vs OpenCV: %d synthetic views, 11x15 chessboard, "
      "0.3 px noise, seed %llu ====\n",
      kNumViews, static_cast<unsigned long long>(kSeed));
  std::printf(
      "threads: Ceres num_threads=2 (mmcal default), cv::setNumThreads(2) "
      "(OpenCV's calib3d solver itself is single-threaded)\n");
  for (const Dataset* d : {&Clean(), &WithOutliers()}) {
    bool any = false;
    for (const Entry& e : Entries()) {
      if (e.name.find(d->label) != std::string::npos && rep.Count(e.name) > 0)
        any = true;
    }
    if (!any) continue;
    std::printf(
        "\n[%s] views: left %zu, right %zu, both %zu (OpenCV inputs built "
        "in %.3f ms, not timed)\n",
        d->label.c_str(), d->cv.object_left.size(), d->cv.object_right.size(),
        d->cv.object_stereo.size(), d->cv.build_time_ms);
    std::printf("  %-34s %9s %9s %9s %4s  %s\n", "benchmark", "real ms",
                "min ms", "cpu ms", "n",
                "what (real, cpu: medians over n runs)");
    for (const Entry& e : Entries()) {
      if (e.name.find(d->label) == std::string::npos || rep.Count(e.name) == 0)
        continue;
      std::printf("  %-34s %9.1f %9.1f %9.1f %4d  %s\n", e.name.c_str(),
                  rep.MedianMs(e.name), rep.MinMs(e.name),
                  rep.MedianCpuMs(e.name), rep.Count(e.name), e.what.c_str());
    }
    const std::string s = "/" + d->label;
    const double mm = rep.MedianMs("mmcal/solve+cov" + s);
    const double cvf = rep.MedianMs("opencv/fix_intrinsic" + s);
    if (!std::isnan(mm) && !std::isnan(cvf)) {
      std::printf(
          "  mmcal solve+covariance: %.1f ms, OpenCV calibrateCamera x2 + "
          "stereoCalibrate: %.1f ms, ratio mmcal/OpenCV = %.3f\n",
          mm, cvf, mm / cvf);
    }
    PrintRatio(rep, "mmcal/solve+cov" + s, "opencv/fix_intrinsic" + s,
               "mmcal solve+cov / opencv fix_intrinsic");
    PrintRatio(rep, "mmcal/solve+cov" + s, "opencv/joint" + s,
               "mmcal solve+cov / opencv joint");
    PrintRatio(rep, "mmcal/solve_only" + s, "opencv/fix_intrinsic" + s,
               "mmcal solve_only / opencv fix_intrinsic");

    // Where the time goes (medians of the per-iteration splits).
    for (const Entry& e : Entries()) {
      if (e.name.find(d->label) == std::string::npos) continue;
      const auto it = Splits().find(e.name);
      if (it == Splits().end()) continue;
      std::printf("  split %-28s", e.name.c_str());
      for (const auto& [key, values] : it->second) {
        const bool is_time =
            key.size() > 2 && key.compare(key.size() - 2, 2, "_s") == 0;
        if (is_time) {
          std::printf("  %s %.1f ms", key.substr(0, key.size() - 2).c_str(),
                      1e3 * Median(values));
        } else {
          std::printf("  %s %.0f", key.c_str(), Median(values));
        }
      }
      std::printf("\n");
    }

    std::printf("  accuracy vs truth (last iteration):\n");
    std::printf("  %-34s %8s %8s %8s %8s %9s %9s %9s %7s  %s\n", "", "dfx_L",
                "dfy_L", "dfx_R", "dfy_R", "rot_deg", "base_mm", "|dt|_mm",
                "rms_px", "note");
    for (const Entry& e : Entries()) {
      if (e.name.find(d->label) == std::string::npos) continue;
      const auto it = Accuracies().find(e.name);
      if (it == Accuracies().end() || !it->second.valid) continue;
      const Accuracy& a = it->second;
      std::printf(
          "  %-34s %8.3f %8.3f %8.3f %8.3f %9.5f %9.4f %9.4f %7.4f  %s\n",
          e.name.c_str(), a.fx_left_err, a.fy_left_err, a.fx_right_err,
          a.fy_right_err, a.rotation_err_deg, a.baseline_err_mm,
          a.translation_err_mm, a.rms_px, a.note.c_str());
    }
  }
  if (pairs > 0 && rep.Count("mmcal/solve+cov/" + Clean().label) > 0 &&
      rep.Count("opencv/fix_intrinsic/" + Clean().label) > 0) {
    PrintPaired(RunPairs(Clean(), pairs));
  }
  std::printf(
      "\n(cpu ms: process CPU time of all threads. rms_px: per point; mmcal "
      "over its inliers of both cameras, OpenCV "
      "the stereoCalibrate RMS over the common views. On the outlier set "
      "OpenCV fits the outliers too.)\n");
}

}  // namespace
}  // namespace mmcal

int main(int argc, char** argv) {
  mmcal::bench::PrintMachineInfo("stereo_bench");
  cv::setNumThreads(2);
  // Default to 10 repetitions, randomly interleaved across the benchmarks
  // (the machine is shared: interleaving spreads load changes over all of
  // them), unless the command line says otherwise. --pairs=N (ours, default
  // 10, 0 to skip): paired rounds of the main comparison after the benchmarks.
  std::vector<char*> args;
  int pairs = 10;
  for (int i = 0; i < argc; ++i) {
    if (i > 0 && std::strncmp(argv[i], "--pairs=", 8) == 0) {
      pairs = std::max(0, std::atoi(argv[i] + 8));
    } else {
      args.push_back(argv[i]);
    }
  }
  bool has_reps = false, has_interleave = false, list_only = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--benchmark_list_tests", 22) == 0 &&
        std::strstr(argv[i], "=false") == nullptr &&
        std::strstr(argv[i], "=0") == nullptr)
      list_only = true;
    if (std::strncmp(argv[i], "--benchmark_repetitions", 23) == 0)
      has_reps = true;
    if (std::strncmp(argv[i], "--benchmark_enable_random_interleaving", 38) ==
        0)
      has_interleave = true;
  }
  static char kReps[] = "--benchmark_repetitions=10";
  static char kInterleave[] = "--benchmark_enable_random_interleaving=true";
  if (!has_reps) args.insert(args.begin() + 1, kReps);
  if (!has_interleave) args.insert(args.begin() + 1, kInterleave);
  int n = static_cast<int>(args.size());
  args.push_back(nullptr);
  benchmark::Initialize(&n, args.data());
  if (benchmark::ReportUnrecognizedArguments(n, args.data())) return 1;
  mmcal::RegisterAll();
  mmcal::CapturingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  if (!list_only) mmcal::PrintSummary(reporter, pairs);
  benchmark::Shutdown();
  return 0;
}
