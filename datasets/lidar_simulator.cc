// The rotating-lidar simulator: scan schedule (stop-and-go or continuous),
// per-beam footprint ray casting with mixed pixels, error codes, noise and
// quantisation, run over scans on a few threads.
#include "datasets/lidar_simulator.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <thread>

#include <glog/logging.h>

#include "calib/core/parallel.h"
#include "calib/core/stats.h"

namespace mmcal {
namespace {

// One ray of a beam's footprint: offsets from the beam's direction in the
// scan plane (d_alpha) and across it (d_gamma), and its share of the power.
struct SubRay {
  double d_alpha_rad;
  double d_gamma_rad;
  double weight;
};

// Centre (weight 2) and four rays at the footprint's edge (weight 1 each): a
// coarse Gaussian spot, in and across the scan plane.
std::vector<SubRay> Footprint(double divergence_rad) {
  if (divergence_rad <= 0) return {{0.0, 0.0, 1.0}};
  const double h = 0.5 * divergence_rad;
  return {{0.0, 0.0, 2.0},
          {-h, 0.0, 1.0},
          {h, 0.0, 1.0},
          {0.0, -h, 1.0},
          {0.0, h, 1.0}};
}

// Where scan k is taken: its recorded header and its servo angle over time.
struct ScanSchedule {
  double timestamp_s;
  int counts_start, counts_end;   // encoder readings, first and last beam
  double beta_start_rad;          // true beta at beam 0
  double beta_rate_rad_per_beam;  // true beta change from one beam to the next
};

class Simulator {
 public:
  Simulator(const Scene& scene, const Rigid3d& world_from_cloud,
            const Rigid3d& servo_from_lidar, const LidarSimOptions& options)
      : scene_(scene),
        world_from_cloud_(world_from_cloud),
        servo_from_lidar_(servo_from_lidar),
        options_(options),
        footprint_(Footprint(options.beam_divergence_rad)) {
    const ServoSpec& servo = options.servo;
    const int c_start = servo.RadToCounts(options.sweep_start_rad);
    const int c_end = servo.RadToCounts(options.sweep_end_rad);
    const int num_stops = (c_end - c_start) / options.step_counts + 1;
    const double scan_time = options.lidar.scan_time_s;
    const int n = options.lidar.num_beams;
    if (options.continuous) {
      // beta(t) = beta(c_start) + rate * t, step_counts per scan period; scan
      // k starts (beam 0) at t = k * scan_time, beam i follows after
      // i * BeamTime().
      const double rate_rad_per_s =
          servo.CountsToRad(options.step_counts) / scan_time;
      const double beam_dt = options.lidar.BeamTime();
      for (int k = 0; k < num_stops; ++k) {
        ScanSchedule s;
        s.timestamp_s = k * scan_time;
        s.beta_start_rad =
            servo.CountsToRad(c_start) + rate_rad_per_s * s.timestamp_s;
        s.beta_rate_rad_per_beam = rate_rad_per_s * beam_dt;
        s.counts_start = servo.RadToCounts(s.beta_start_rad);
        s.counts_end = servo.RadToCounts(s.beta_start_rad +
                                         (n - 1) * s.beta_rate_rad_per_beam);
        schedule_.push_back(s);
      }
    } else {
      const double stop_period_s =
          options.settle_time_s + options.scans_per_stop * scan_time;
      for (int j = 0; j < num_stops; ++j) {
        const int counts = c_start + j * options.step_counts;
        for (int r = 0; r < options.scans_per_stop; ++r) {
          ScanSchedule s;
          s.timestamp_s = j * stop_period_s + r * scan_time;
          s.counts_start = s.counts_end = counts;
          s.beta_start_rad = servo.CountsToRad(counts);
          s.beta_rate_rad_per_beam = 0.0;
          schedule_.push_back(s);
        }
      }
    }
  }

  int NumScans() const { return static_cast<int>(schedule_.size()); }

  void SimulateScan(int k, SweepScan* scan, std::vector<BeamTruth>* truth) {
    const ScanSchedule& sched = schedule_[k];
    const LidarSpec& lidar = options_.lidar;
    const ServoSpec& servo = options_.servo;
    scan->timestamp_s = sched.timestamp_s;
    scan->servo_counts_start = sched.counts_start;
    scan->servo_counts_end = sched.counts_end;
    scan->servo_angle_start_rad = servo.CountsToRad(sched.counts_start);
    scan->servo_angle_end_rad = servo.CountsToRad(sched.counts_end);
    scan->angle_min_rad = lidar.angle_min_rad;
    scan->angle_increment_rad = lidar.angle_increment_rad;
    scan->ranges_m.assign(lidar.num_beams, 0.0f);
    if (truth) truth->assign(lidar.num_beams, BeamTruth());

    std::mt19937_64 rng(SplitMix64(options_.seed ^ SplitMix64(k)));
    std::normal_distribution<double> normal(0.0, 1.0);

    Eigen::Matrix3d world_from_lidar_r = Eigen::Matrix3d::Identity();
    Eigen::Vector3d origin_in_world = Eigen::Vector3d::Zero();
    double pose_beta = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < lidar.num_beams; ++i) {
      const double beta =
          sched.beta_start_rad + i * sched.beta_rate_rad_per_beam;
      if (!(beta == pose_beta)) {  // once a scan in stop-and-go
        const Rigid3d world_from_lidar =
            world_from_cloud_ * CloudFromLidar(beta, servo_from_lidar_);
        world_from_lidar_r = world_from_lidar.rotation.toRotationMatrix();
        origin_in_world = world_from_lidar.translation;
        pose_beta = beta;
      }
      const double alpha = lidar.BeamAngle(i);
      BeamTruth bt;
      bt.servo_angle_rad = beta;
      const float range = SimulateBeam(alpha, world_from_lidar_r,
                                       origin_in_world, &rng, &normal, &bt);
      scan->ranges_m[i] = range;
      if (truth) (*truth)[i] = bt;
    }
  }

 private:
  // One beam: casts its footprint, combines the returns, adds bias, noise
  // and quantisation, and maps failures to error codes.
  float SimulateBeam(double alpha, const Eigen::Matrix3d& world_from_lidar_r,
                     const Eigen::Vector3d& origin_in_world,
                     std::mt19937_64* rng,
                     std::normal_distribution<double>* normal,
                     BeamTruth* truth) const {
    const LidarSpec& lidar = options_.lidar;
    double total_w = 0.0, returned_w = 0.0;
    double sum_wp = 0.0, sum_wpr = 0.0;  // power-weighted range sums
    double t_lo = kInf, t_hi = -kInf;
    bool centre_returns = false, centre_dark = false;
    // Whether the returns come from more than one primitive.
    int first_kind = -1, first_index = -1;
    bool several_surfaces = false;
    double centre_range = 0.0;  // t + bias of the centre ray
    for (size_t k = 0; k < footprint_.size(); ++k) {
      const SubRay& sub = footprint_[k];
      const double a = alpha + sub.d_alpha_rad;
      const double cg = std::cos(sub.d_gamma_rad);
      const Eigen::Vector3d dir_in_lidar(std::cos(a) * cg, std::sin(a) * cg,
                                         std::sin(sub.d_gamma_rad));
      const Eigen::Vector3d dir_in_world = world_from_lidar_r * dir_in_lidar;
      const std::optional<Hit> hit =
          Intersect(scene_, origin_in_world, dir_in_world);
      total_w += sub.weight;
      const Material* m = hit ? &scene_.materials.at(hit->material) : nullptr;
      if (k == 0) {
        truth->range_m = hit ? hit->t : kInf;
        truth->material = hit ? hit->material : -1;
      }
      if (!hit || hit->t > lidar.range_max_m) continue;
      if (m->lidar_dark) {
        if (k == 0) centre_dark = true;
        continue;
      }
      const double r = hit->t + m->range_bias_m;
      // Received power ~ footprint share / range^2 (same reflectivity).
      const double wp = sub.weight / (hit->t * hit->t);
      returned_w += sub.weight;
      sum_wp += wp;
      sum_wpr += wp * r;
      t_lo = std::min(t_lo, hit->t);
      t_hi = std::max(t_hi, hit->t);
      if (first_kind < 0) {
        first_kind = static_cast<int>(hit->kind);
        first_index = hit->index;
      } else if (static_cast<int>(hit->kind) != first_kind ||
                 hit->index != first_index) {
        several_surfaces = true;
      }
      if (k == 0) {
        centre_returns = true;
        centre_range = r;
      }
    }
    if (returned_w == 0.0) {
      truth->outcome =
          centre_dark ? BeamOutcome::kLowIntensity : BeamOutcome::kNoEcho;
      return ErrorCodeRange(centre_dark ? kErrorLowIntensityMm
                                        : kErrorNoEchoMm);
    }
    if (returned_w < 0.5 * total_w) {
      truth->outcome = BeamOutcome::kLowIntensity;
      return ErrorCodeRange(kErrorLowIntensityMm);
    }
    double range;
    // One surface (however oblique) or several at nearly one range (a
    // concave corner): the centre ray's range. Otherwise a depth edge.
    if (centre_returns && (!several_surfaces ||
                           t_hi - t_lo <= options_.mixed_pixel_threshold_m)) {
      range = centre_range;
      truth->outcome = BeamOutcome::kValid;
    } else {
      range = sum_wpr / sum_wp;
      truth->outcome = BeamOutcome::kMixed;
    }
    if (options_.add_noise)
      range += options_.noise.Sigma(range) * (*normal)(*rng);
    if (options_.quantise_mm) range = std::round(range * 1000.0) / 1000.0;
    if (range < lidar.range_min_m) {
      truth->outcome = BeamOutcome::kTooNear;
      return ErrorCodeRange(kErrorTooNearMm);
    }
    if (range > lidar.range_max_m) {
      truth->outcome = BeamOutcome::kNoEcho;
      return ErrorCodeRange(kErrorNoEchoMm);
    }
    return static_cast<float>(range);
  }

  const Scene& scene_;
  const Rigid3d world_from_cloud_;
  const Rigid3d servo_from_lidar_;
  const LidarSimOptions options_;
  const std::vector<SubRay> footprint_;
  std::vector<ScanSchedule> schedule_;
};

}  // namespace

bool LidarSimOptions::Check(std::string* why) const {
  std::ostringstream s;
  std::string sub;
  if (!lidar.Check(&sub)) {
    s << "lidar: " << sub;
  } else if (!noise.Check(&sub)) {
    s << "noise: " << sub;
  } else if (!servo.Check(&sub)) {
    s << "servo: " << sub;
  } else if (!(std::isfinite(sweep_start_rad) && std::isfinite(sweep_end_rad) &&
               sweep_end_rad >= sweep_start_rad)) {
    s << "need finite sweep_start_rad <= sweep_end_rad";
  } else if (!(sweep_end_rad - sweep_start_rad <= 2 * M_PI)) {
    s << "the sweep must not exceed a full turn";
  } else if (step_counts < 1) {
    s << "step_counts must be >= 1";
  } else if (scans_per_stop < 1) {
    s << "scans_per_stop must be >= 1";
  } else if (continuous && scans_per_stop != 1) {
    s << "scans_per_stop must be 1 in a continuous sweep";
  } else if (!(settle_time_s >= 0 && std::isfinite(settle_time_s))) {
    s << "settle_time_s must be >= 0";
  } else if (!(beam_divergence_rad >= 0 && beam_divergence_rad < 0.2)) {
    s << "beam_divergence_rad must be in [0, 0.2)";
  } else if (!(mixed_pixel_threshold_m > 0 &&
               std::isfinite(mixed_pixel_threshold_m))) {
    s << "mixed_pixel_threshold_m must be > 0";
  } else if (num_threads < 0) {
    s << "num_threads must be >= 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

Sweep SimulateSweep(const Scene& scene, const Rigid3d& world_from_cloud,
                    const Rigid3d& servo_from_lidar,
                    const LidarSimOptions& options, SweepTruth* truth) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  for (const Material& m : scene.materials)
    CHECK(std::isfinite(m.range_bias_m)) << "material " << m.name;
  Simulator sim(scene, world_from_cloud, servo_from_lidar, options);
  const int num_scans = sim.NumScans();
  Sweep sweep;
  sweep.servo_counts_per_turn = options.servo.counts_per_turn;
  sweep.scan_time_s = options.lidar.scan_time_s;
  sweep.range_min_m = options.lidar.range_min_m;
  sweep.range_max_m = options.lidar.range_max_m;
  sweep.scans.resize(num_scans);
  if (truth) truth->scans.assign(num_scans, {});

  int threads = options.num_threads > 0
                    ? options.num_threads
                    : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::max(1, std::min(threads, num_scans));
  std::atomic<int> next{0};
  auto work = [&]() {
    for (int k = next++; k < num_scans; k = next++) {
      sim.SimulateScan(k, &sweep.scans[k], truth ? &truth->scans[k] : nullptr);
    }
  };
  if (threads == 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(work);
    for (std::thread& t : pool) t.join();
  }
  return sweep;
}

}  // namespace mmcal
