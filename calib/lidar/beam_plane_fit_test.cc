// FitPlaneAlongBeams on seeded synthetic walls with range noise along the
// beams: a wall seen at grazing incidence (64-75 deg) over many seeds, the
// fit along the beams against the total-least-squares fit across the plane
// that the extrinsic pipeline's wall refit used before (its bias is
// printed), the covariance's honesty, and the rounds' cuts and failures.
// The comparison needs FitPlaneWeighted, so this test links mmcal_camera
// (the library itself does not).
#include "calib/lidar/beam_plane_fit.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "calib/camera/stereo_planes.h"
#include "calib/core/chi_square.h"

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kExactTolerance = 1e-9;

// The grazing wall: kWallDistanceM from the sensor, seen at ranges
// kMinRangeM..kMaxRangeM, so that its beams meet it at 64-75 deg incidence
// (cos = distance / range = 0.26-0.43), 2 m tall.
constexpr double kWallDistanceM = 0.65;
constexpr double kMinRangeM = 1.5;
constexpr double kMaxRangeM = 2.5;
constexpr double kHalfHeightM = 1.0;
constexpr int kWallPoints = 4000;
// Seeds of the bias study: the per-seed sigmas are up to ~0.018 deg (the
// larger axis) and ~0.10 mm, so the mean errors' standard errors are
// ~0.001 deg and ~0.006 mm, under a third of the acceptance bounds (checked
// below: with 100 seeds the normal's would not be).
constexpr int kSeeds = 300;
// Acceptance of the fit along the beams: the mean errors over kSeeds.
constexpr double kMaxMeanNormalErrorRad = 0.005 * kDeg;
constexpr double kMaxMeanOffsetErrorM = 0.00005;

// The Hokuyo-like range noise, sigma(r) = max(10 mm, 1 % of r).
RangeNoiseModel HokuyoNoise() {
  RangeNoiseModel noise;
  noise.near_sigma_m = 0.010;
  noise.far_relative_sigma = 0.01;
  noise.near_limit_m = 1.0;
  return noise;
}

struct SimulatedWall {
  Plane3d truth;  // unit normal towards the sensor: offset_m > 0
  std::vector<Eigen::Vector3d> points_in_cloud;
  std::vector<double> range_sigmas_m;  // at each return's measured range
  std::vector<int> all;                // 0 .. N-1
};

// The wall y = kWallDistanceM of a wall frame (normal -y towards the sensor
// at the origin), uniform over its part seen at kMinRangeM..kMaxRangeM with
// |z| <= kHalfHeightM, turned into the cloud frame by a fixed rotation so
// that no axis is special; each return's range has Gaussian noise of
// sigma(true range) along its beam.
SimulatedWall SimulateGrazingWall(uint64_t seed, int num_points,
                                  const RangeNoiseModel& noise) {
  const Eigen::Matrix3d cloud_from_wall =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())
          .toRotationMatrix();
  SimulatedWall wall;
  wall.truth.normal = cloud_from_wall * Eigen::Vector3d(0, -1, 0);
  wall.truth.offset_m = kWallDistanceM;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> along(0.0, kMaxRangeM);
  std::uniform_real_distribution<double> up(-kHalfHeightM, kHalfHeightM);
  std::normal_distribution<double> unit(0.0, 1.0);
  while (static_cast<int>(wall.points_in_cloud.size()) < num_points) {
    const Eigen::Vector3d on_wall(along(rng), kWallDistanceM, up(rng));
    const double range_m = on_wall.norm();
    if (range_m < kMinRangeM || range_m > kMaxRangeM) continue;
    const double measured_m = range_m + noise.Sigma(range_m) * unit(rng);
    wall.points_in_cloud.push_back(cloud_from_wall * on_wall *
                                   (measured_m / range_m));
    wall.range_sigmas_m.push_back(noise.Sigma(measured_m));
    wall.all.push_back(static_cast<int>(wall.all.size()));
  }
  return wall;
}

// The extrinsic pipeline's wall refit before the fit along the beams
// (solvers/extrinsic_pipeline.cc, RefitLidarWall): weighted total least
// squares across the plane (FitPlaneWeighted, its covariance inflated by
// the variance factor) with each return's sigma range_sigma x |cos
// incidence|, in the same rounds: the grazing cut, the range sigma at the
// plane's range, 3-sigma rejection from the second round.
PlaneMeasurement FitAcrossPlane(const SimulatedWall& wall,
                                const RangeNoiseModel& noise) {
  Eigen::Vector3d normal = wall.truth.normal;
  double offset = wall.truth.offset_m;
  PlaneMeasurement fit;
  for (int round = 0; round < 3; ++round) {
    std::vector<Eigen::Vector3d> kept;
    std::vector<double> sigmas;
    for (size_t i = 0; i < wall.points_in_cloud.size(); ++i) {
      const Eigen::Vector3d& p = wall.points_in_cloud[i];
      const double range_m = p.norm();
      const Eigen::Vector3d ray = p / range_m;
      const double cosine = std::abs(normal.dot(ray));
      if (cosine < 0.2) continue;
      const double plane_range_m = -offset / normal.dot(ray);
      const double range_sigma_m = plane_range_m > 0
                                       ? wall.range_sigmas_m[i] *
                                             noise.Sigma(plane_range_m) /
                                             noise.Sigma(range_m)
                                       : wall.range_sigmas_m[i];
      const double sigma = range_sigma_m * cosine;
      if (round > 0 && std::abs(normal.dot(p) + offset) > 3.0 * sigma) {
        continue;
      }
      kept.push_back(p);
      sigmas.push_back(sigma);
    }
    fit = FitPlaneWeighted(kept, sigmas, normal, 1.0, true);
    if (!fit.ok) return fit;
    normal = fit.normal_in_left;  // the cloud frame, despite the name
    offset = fit.offset_m;
  }
  return fit;
}

// One estimate against the truth. angles_rad: the estimated normal's
// angles about the truth's tangent basis (the same basis every seed);
// offset_m: the true plane's signed distance of the estimate's centroid,
// positive towards the sensor; sensor_distance_m: the true distance of the
// sensor to the plane minus the estimate's (the offset at the foot of the
// sensor's perpendicular, positive towards the sensor); nees: the error (a1,
// a2, s) that carries the estimate to the truth, in the estimate's tangent
// form, whitened by the estimate's covariance.
struct PlaneError {
  Eigen::Vector2d angles_rad = Eigen::Vector2d::Zero();
  double offset_m = 0.0;
  double sensor_distance_m = 0.0;
  double nees = 0.0;
};

PlaneError ErrorAgainstTruth(const Plane3d& truth, const Eigen::Vector3d& n,
                             const Eigen::Vector3d& centroid,
                             const Eigen::Vector3d& t1,
                             const Eigen::Vector3d& t2,
                             const Eigen::Matrix3d& covariance) {
  Eigen::Vector3d truth_t1, truth_t2;
  PlaneTangentBasis(truth.normal, &truth_t1, &truth_t2);
  PlaneError e;
  e.angles_rad =
      Eigen::Vector2d(truth_t1.dot(n), truth_t2.dot(n)) / truth.normal.dot(n);
  e.offset_m = truth.SignedDistance(centroid);
  e.sensor_distance_m = truth.offset_m - std::abs(n.dot(centroid));
  const double cosine = truth.normal.dot(n);
  const Eigen::Vector3d to_truth(t1.dot(truth.normal) / cosine,
                                 t2.dot(truth.normal) / cosine,
                                 -e.offset_m / cosine);
  e.nees = to_truth.dot(covariance.ldlt().solve(to_truth));
  return e;
}

// Means over seeds and their standard errors.
struct ErrorStudy {
  std::vector<PlaneError> errors;
  double sum_angle_sigma_rad = 0.0, sum_offset_sigma_m = 0.0;

  Eigen::Vector2d MeanAnglesRad() const {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    for (const PlaneError& e : errors) sum += e.angles_rad;
    return sum / static_cast<double>(errors.size());
  }
  Eigen::Vector2d AnglesStandardErrorRad() const {
    const Eigen::Vector2d mean = MeanAnglesRad();
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    for (const PlaneError& e : errors) {
      sum += (e.angles_rad - mean).cwiseAbs2();
    }
    const double n = static_cast<double>(errors.size());
    return (sum / (n - 1) / n).cwiseSqrt();
  }
  double MeanOffsetM() const {
    double sum = 0.0;
    for (const PlaneError& e : errors) sum += e.offset_m;
    return sum / static_cast<double>(errors.size());
  }
  double MeanSensorDistanceM() const {
    double sum = 0.0;
    for (const PlaneError& e : errors) sum += e.sensor_distance_m;
    return sum / static_cast<double>(errors.size());
  }
  double OffsetStandardErrorM() const {
    const double mean = MeanOffsetM();
    double sum = 0.0;
    for (const PlaneError& e : errors) sum += std::pow(e.offset_m - mean, 2);
    const double n = static_cast<double>(errors.size());
    return std::sqrt(sum / (n - 1) / n);
  }
  double MeanNees() const {
    double sum = 0.0;
    for (const PlaneError& e : errors) sum += e.nees;
    return sum / static_cast<double>(errors.size());
  }
  void Print(const char* label) const {
    const Eigen::Vector2d mean = MeanAnglesRad() / kDeg;
    const Eigen::Vector2d se = AnglesStandardErrorRad() / kDeg;
    const auto [lo, hi] = MeanNeesBand95(static_cast<int>(errors.size()), 3);
    std::printf(
        "%s over %zu seeds:\n"
        "  mean normal error (%+.4f, %+.4f) deg, |mean| %.4f deg, standard "
        "error (%.4f, %.4f) deg\n"
        "  mean offset error %+.4f mm (+: towards the sensor), standard "
        "error %.4f mm; at the sensor's foot %+.4f mm\n"
        "  mean reported sigma: normal %.4f deg, offset %.4f mm; mean NEES "
        "(3 dof) %.2f, 95 %% band %.2f..%.2f\n",
        label, errors.size(), mean.x(), mean.y(), mean.norm(), se.x(), se.y(),
        1e3 * MeanOffsetM(), 1e3 * OffsetStandardErrorM(),
        1e3 * MeanSensorDistanceM(), sum_angle_sigma_rad / errors.size() / kDeg,
        1e3 * sum_offset_sigma_m / errors.size(), MeanNees(), lo, hi);
  }
};

// The acceptance of the fit along the beams: on a wall seen at 64-75 deg
// incidence with Hokuyo range noise, its mean errors over kSeeds seeds are
// within kMaxMeanNormalErrorRad and kMaxMeanOffsetErrorM, and its
// covariance is honest (mean NEES in the chi-square 95 % band). The
// total-least-squares fit across the plane on the same returns is printed
// beside it: it is biased (its normal tilts and the plane moves).
TEST(FitPlaneAlongBeams, UnbiasedAndHonestOnAWallSeenAtGrazingIncidence) {
  const RangeNoiseModel noise = HokuyoNoise();
  ErrorStudy along, across;
  for (int k = 0; k < kSeeds; ++k) {
    const SimulatedWall wall =
        SimulateGrazingWall(1000 + k, kWallPoints, noise);
    const BeamPlaneFit fit = FitPlaneAlongBeams(
        wall.points_in_cloud, wall.range_sigmas_m, noise, wall.all, wall.truth);
    ASSERT_TRUE(fit.ok) << fit.message;
    EXPECT_GT(fit.normal_in_cloud.dot(wall.truth.normal), 0.0);  // oriented
    along.errors.push_back(ErrorAgainstTruth(
        wall.truth, fit.normal_in_cloud, fit.centroid_in_cloud,
        fit.tangent_1_in_cloud, fit.tangent_2_in_cloud, fit.covariance));
    along.sum_angle_sigma_rad += fit.angle_sigma_rad;
    along.sum_offset_sigma_m += fit.offset_sigma_m;

    const PlaneMeasurement old = FitAcrossPlane(wall, noise);
    ASSERT_TRUE(old.ok) << old.message;
    across.errors.push_back(
        ErrorAgainstTruth(wall.truth, old.normal_in_left, old.centroid_in_left,
                          old.tangent_1, old.tangent_2, old.covariance));
    across.sum_angle_sigma_rad += old.angle_sigma_rad;
    across.sum_offset_sigma_m += old.offset_sigma_m;
  }
  along.Print("fit along the beams (FitPlaneAlongBeams)");
  across.Print(
      "total least squares across the plane (FitPlaneWeighted, sigma "
      "range_sigma x |cos|)");

  // The study resolves the bounds: standard errors a third of them or less.
  EXPECT_LT(along.AnglesStandardErrorRad().norm(),
            kMaxMeanNormalErrorRad / 3.0);
  EXPECT_LT(along.OffsetStandardErrorM(), kMaxMeanOffsetErrorM / 3.0);
  EXPECT_LT(along.MeanAnglesRad().norm(), kMaxMeanNormalErrorRad);
  EXPECT_LT(std::abs(along.MeanOffsetM()), kMaxMeanOffsetErrorM);
  const auto [lo, hi] = MeanNeesBand95(kSeeds, 3);
  EXPECT_GT(along.MeanNees(), lo);
  EXPECT_LT(along.MeanNees(), hi);
}

// Noise-free returns: the plane exactly, from an initial plane 2 deg and
// 3 cm off; the result carries PlaneMeasurement's tangent basis and its
// offset is uncorrelated with the normal at the centroid, which lies on
// the plane.
TEST(FitPlaneAlongBeams, ExactOnNoiseFreeReturns) {
  const RangeNoiseModel noise = HokuyoNoise();
  RangeNoiseModel silent = noise;
  silent.near_sigma_m = 0.0;
  silent.far_relative_sigma = 0.0;
  SimulatedWall wall = SimulateGrazingWall(5, 500, silent);
  for (size_t i = 0; i < wall.range_sigmas_m.size(); ++i) {
    wall.range_sigmas_m[i] = noise.Sigma(wall.points_in_cloud[i].norm());
  }
  Eigen::Vector3d t1, t2;
  PlaneTangentBasis(wall.truth.normal, &t1, &t2);
  Plane3d initial;
  initial.normal = (wall.truth.normal + 2 * kDeg * t1).normalized();
  initial.offset_m = wall.truth.offset_m + 0.03;
  const BeamPlaneFit fit = FitPlaneAlongBeams(
      wall.points_in_cloud, wall.range_sigmas_m, noise, wall.all, initial);
  ASSERT_TRUE(fit.ok) << fit.message;
  EXPECT_NEAR((fit.normal_in_cloud - wall.truth.normal).norm(), 0.0,
              kExactTolerance);
  EXPECT_NEAR(fit.offset_m, wall.truth.offset_m, kExactTolerance);
  EXPECT_NEAR(wall.truth.SignedDistance(fit.centroid_in_cloud), 0.0,
              kExactTolerance);
  EXPECT_NEAR(fit.rms_range_residual_m, 0.0, kExactTolerance);
  EXPECT_EQ(fit.num_points, 500);
  EXPECT_EQ(fit.num_candidates, 500);
  Eigen::Vector3d n1, n2;
  PlaneTangentBasis(fit.normal_in_cloud, &n1, &n2);
  EXPECT_NEAR((fit.tangent_1_in_cloud - n1).norm(), 0.0, kExactTolerance);
  EXPECT_NEAR((fit.tangent_2_in_cloud - n2).norm(), 0.0, kExactTolerance);
  const double scale = std::sqrt(fit.covariance(0, 0) * fit.covariance(2, 2));
  EXPECT_NEAR(fit.covariance(0, 2) / scale, 0.0, 1e-9);
  EXPECT_NEAR(fit.covariance(1, 2) / scale, 0.0, 1e-9);
  EXPECT_GT(fit.angle_sigma_rad, 0.0);
  EXPECT_NEAR(fit.offset_sigma_m, std::sqrt(fit.covariance(2, 2)), 1e-15);
}

// The normal keeps the initial plane's orientation (here away from the
// sensor: offset < 0).
TEST(FitPlaneAlongBeams, KeepsTheInitialOrientation) {
  const RangeNoiseModel noise = HokuyoNoise();
  const SimulatedWall wall = SimulateGrazingWall(6, 500, noise);
  Plane3d flipped;
  flipped.normal = -2.0 * wall.truth.normal;  // need not be unit
  flipped.offset_m = -2.0 * wall.truth.offset_m;
  const BeamPlaneFit fit = FitPlaneAlongBeams(
      wall.points_in_cloud, wall.range_sigmas_m, noise, wall.all, flipped);
  ASSERT_TRUE(fit.ok) << fit.message;
  EXPECT_LT(fit.normal_in_cloud.dot(wall.truth.normal), -0.999);
  EXPECT_LT(fit.offset_m, 0.0);
}

// Returns in front of the wall (a ball's, 4 cm off) are rejected from the
// second round on; returns beyond grazing incidence are never used.
TEST(FitPlaneAlongBeams, RejectsOutliersAndGrazingReturns) {
  const RangeNoiseModel noise = HokuyoNoise();
  SimulatedWall wall = SimulateGrazingWall(7, 2000, noise);
  const Eigen::Vector3d& n = wall.truth.normal;
  for (int k = 0; k < 40; ++k) {  // 4 cm in front, along the beam
    const Eigen::Vector3d p = wall.points_in_cloud[k];
    const double cosine = -n.dot(p.normalized());
    wall.points_in_cloud[k] = p - 0.04 / cosine * p.normalized();
  }
  // A return of the wall far out, at 80 deg incidence (cos 0.17 < 0.2).
  Eigen::Vector3d t1, t2;
  PlaneTangentBasis(n, &t1, &t2);
  const Eigen::Vector3d foot = -wall.truth.offset_m * n;
  wall.points_in_cloud.push_back(foot + wall.truth.offset_m *
                                            std::tan(80 * kDeg) * t1);
  wall.range_sigmas_m.push_back(
      noise.Sigma(wall.points_in_cloud.back().norm()));
  wall.all.push_back(static_cast<int>(wall.all.size()));

  const BeamPlaneFit fit = FitPlaneAlongBeams(
      wall.points_in_cloud, wall.range_sigmas_m, noise, wall.all, wall.truth);
  ASSERT_TRUE(fit.ok) << fit.message;
  EXPECT_EQ(fit.num_candidates, 2001);
  EXPECT_LE(fit.num_points, 2000 - 40);
  EXPECT_GE(fit.num_points, 2000 - 40 - 20);  // ~0.3 % of the good ones
  // Within 4 sigmas of the truth.
  const PlaneError e = ErrorAgainstTruth(
      wall.truth, fit.normal_in_cloud, fit.centroid_in_cloud,
      fit.tangent_1_in_cloud, fit.tangent_2_in_cloud, fit.covariance);
  EXPECT_LT(e.nees, 16.0);
  EXPECT_LT(std::abs(e.offset_m), 4 * fit.offset_sigma_m);
}

TEST(FitPlaneAlongBeams, TooFewOrCollinearReturnsAreNotAPlane) {
  const RangeNoiseModel noise = HokuyoNoise();
  Plane3d wall;
  wall.normal = Eigen::Vector3d(0, 0, -1);
  wall.offset_m = 2.0;  // z = 2
  std::vector<Eigen::Vector3d> points = {
      {0.1, 0.0, 2.0}, {0.0, 0.1, 2.0}, {-0.1, 0.0, 2.0}};
  std::vector<double> sigmas(points.size(), 0.02);
  std::vector<int> all = {0, 1, 2};
  const BeamPlaneFit few = FitPlaneAlongBeams(points, sigmas, noise, all, wall);
  EXPECT_FALSE(few.ok);
  EXPECT_NE(few.message.find("at least 4"), std::string::npos) << few.message;

  points.clear();
  all.clear();
  for (int i = 0; i < 10; ++i) {
    points.emplace_back(0.1 * i, 0.05 * i, 2.0);
    all.push_back(i);
  }
  sigmas.assign(points.size(), 0.02);
  const BeamPlaneFit line =
      FitPlaneAlongBeams(points, sigmas, noise, all, wall);
  EXPECT_FALSE(line.ok);
  EXPECT_NE(line.message.find("collinear"), std::string::npos) << line.message;
}

// A concave corner of two walls (x = 2 and y = 2, normals towards the
// sensor at the origin) and a panel 4 cm in front of the first wall (x =
// 1.96, y in [0.5, 0.9], z in [-0.2, 0.2]: within the range window of the
// wall's beams, so only the occlusion test keeps it out), seen through
// beams with Hokuyo range noise. Assigned by the nearer plane within a 6 cm
// band (what a segmentation does), the first wall keeps its short returns near
// the edge and loses its long ones to the other wall; selected by the first
// plane each noise-free beam meets (SelectFirstHitReturns), its returns' mean
// range error is that of all the wall's returns (the same noise draw)
// within kMaxStandardErrors standard errors of leaving out as many returns
// at random, while the nearest-plane selection's is beyond them (measured
// -0.28 mm); the panel's returns are not taken, and at least kMinKeptShare
// of the wall's are (the beams within the patch radius of the panel's
// outline are left out).
constexpr double kMaxStandardErrors = 3.0;
constexpr double kMinKeptShare = 0.95;

TEST(SelectFirstHitReturns, KeepsBothTailsNearAConcaveEdge) {
  const RangeNoiseModel noise = HokuyoNoise();
  std::vector<SegmentedPlane> planes(3);
  planes[0].plane = {Eigen::Vector3d(-1, 0, 0), 2.0};   // x = 2
  planes[1].plane = {Eigen::Vector3d(0, -1, 0), 2.0};   // y = 2
  planes[2].plane = {Eigen::Vector3d(-1, 0, 0), 1.96};  // x = 1.96
  const auto on_panel = [](const Eigen::Vector3d& p) {
    return p.y() >= 0.5 && p.y() <= 0.9 && p.z() >= -0.2 && p.z() <= 0.2;
  };
  std::mt19937_64 rng(17);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  std::vector<double> sigmas, errors;
  std::vector<int> true_plane;
  // Beams over azimuths 10-80 deg and elevations -30..+30 deg.
  for (int a = 0; a < 700; ++a) {
    for (int e = 0; e < 120; ++e) {
      const double az = (10.0 + 0.1 * a) * kDeg;
      const double el = (-30.0 + 0.5 * e) * kDeg;
      const Eigen::Vector3d u(std::cos(el) * std::cos(az),
                              std::cos(el) * std::sin(az), std::sin(el));
      // The first surface the beam meets.
      double best = 1e9;
      int hit = -1;
      for (int q = 0; q < 3; ++q) {
        const double nu = planes[q].plane.normal.dot(u);
        if (nu >= 0.0) continue;
        const double t = -planes[q].plane.offset_m / nu;
        if (q == 2 && !on_panel(t * u)) continue;
        if (t < best) best = t, hit = q;
      }
      if (hit < 0) continue;
      const double err = noise.Sigma(best) * unit(rng);
      points.push_back((best + err) * u);
      sigmas.push_back(noise.Sigma(best + err));
      errors.push_back(err);
      true_plane.push_back(hit);
    }
  }
  // The segmentation's assignment: the nearer plane within 6 cm (the
  // panel only over its extent).
  for (size_t i = 0; i < points.size(); ++i) {
    int nearest = -1;
    double d_min = 0.06;
    for (int q = 0; q < 3; ++q) {
      const double d = std::abs(planes[q].plane.SignedDistance(points[i]));
      if (q == 2 && !on_panel(points[i])) continue;
      if (d <= d_min) d_min = d, nearest = q;
    }
    if (nearest >= 0) planes[nearest].inliers.push_back(static_cast<int>(i));
  }
  const auto mean_error = [&](const std::vector<int>& idx) {
    double sum = 0;
    for (const int i : idx) sum += errors[i];
    return sum / static_cast<double>(idx.size());
  };
  std::vector<int> all_first_wall, nearest_first_wall;
  double sum2 = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if (true_plane[i] != 0) continue;
    all_first_wall.push_back(static_cast<int>(i));
    sum2 += errors[i] * errors[i];
  }
  for (const int i : planes[0].inliers) {
    if (true_plane[i] == 0) nearest_first_wall.push_back(i);
  }
  const double n_all = static_cast<double>(all_first_wall.size());
  const double rms = std::sqrt(sum2 / n_all);
  // The standard error of a subset's mean against the whole set's when
  // `kept` of the returns are kept regardless of their noise.
  const auto standard_error = [&](size_t kept) {
    return rms * std::sqrt((n_all - kept) / (kept * n_all));
  };
  const double all_mean = mean_error(all_first_wall);
  const double nearest_bias = mean_error(nearest_first_wall) - all_mean;
  FirstHitOptions first_hit;
  first_hit.exclude_junctions = false;  // the patches alone decide
  const std::vector<int> selected =
      SelectFirstHitReturns(points, sigmas, noise, planes, 0, first_hit);
  int wrong = 0;
  for (const int i : selected) wrong += true_plane[i] != 0;
  const double selected_bias = mean_error(selected) - all_mean;
  std::printf(
      "first wall: %zu returns; mean range error against all of them: "
      "nearest-plane inliers (%zu) %+.4f mm (s.e. %.4f), first-hit returns "
      "(%zu) %+.4f mm (s.e. %.4f), %d of another surface\n",
      all_first_wall.size(), nearest_first_wall.size(), 1e3 * nearest_bias,
      1e3 * standard_error(nearest_first_wall.size()), selected.size(),
      1e3 * selected_bias, 1e3 * standard_error(selected.size()), wrong);
  // The effect is there to remove ...
  EXPECT_LT(nearest_bias,
            -kMaxStandardErrors * standard_error(nearest_first_wall.size()));
  // ... and the selection removes it, takes nothing of the other wall or
  // of the panel, and keeps nearly every return of the wall.
  EXPECT_LE(std::abs(selected_bias),
            kMaxStandardErrors * standard_error(selected.size()));
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(static_cast<double>(selected.size()), kMinKeptShare * n_all);

  // With the junctions left out (the default): still unbiased and nothing
  // of another surface, and it keeps at least kMinKeptShare of the returns
  // that are not at a junction: those whose beam meets no other plane
  // within 2 k_sigma range sigmas at a point within the wide patch's
  // largest reach (2 sqrt(3) junction_patch_radius_m) of its extent.
  const FirstHitOptions defaults;
  const double reach = 2.0 * std::sqrt(3.0) * defaults.junction_patch_radius_m;
  int at_junction = 0;
  for (const int i : all_first_wall) {
    const Eigen::Vector3d u = points[i].normalized();
    const double rhat =
        -planes[0].plane.offset_m / planes[0].plane.normal.dot(u);
    const double window = 2.0 * defaults.k_sigma * noise.Sigma(rhat);
    bool junction = false;
    for (int q = 1; q < 3; ++q) {
      const double nq = planes[q].plane.normal.dot(u);
      if (nq == 0.0) continue;
      const double rq = -planes[q].plane.offset_m / nq;
      const Eigen::Vector3d hit = rq * u;
      // The panel's extent grown by the reach (the wall y = 2 is seen over
      // the whole beam range).
      const bool near =
          q == 1 || (hit.y() >= 0.5 - reach && hit.y() <= 0.9 + reach &&
                     std::abs(hit.z()) <= 0.2 + reach);
      junction |= rq > 0.0 && std::abs(rq - rhat) <= window && near;
    }
    at_junction += junction;
  }
  const std::vector<int> without_junctions =
      SelectFirstHitReturns(points, sigmas, noise, planes, 0);
  int wrong_j = 0;
  for (const int i : without_junctions) wrong_j += true_plane[i] != 0;
  const double junction_bias = mean_error(without_junctions) - all_mean;
  std::printf(
      "without the junctions: %zu returns, %+.4f mm (s.e. %.4f), %d of "
      "another surface; %d of the wall's returns at a junction at most\n",
      without_junctions.size(), 1e3 * junction_bias,
      1e3 * standard_error(without_junctions.size()), wrong_j, at_junction);
  EXPECT_LE(std::abs(junction_bias),
            kMaxStandardErrors * standard_error(without_junctions.size()));
  EXPECT_EQ(wrong_j, 0);
  EXPECT_GE(static_cast<double>(without_junctions.size()),
            kMinKeptShare * (n_all - at_junction));
}

// A wall x = 2 seen from the origin beside a wall y = 1.5 that no
// segmentation found: the candidates within 4 sigmas of the first wall's
// range along each beam take the second wall's returns near the corner
// (up to 4 sigmas proud). LeaveOutUnevenDiscs must leave out nearly all of
// them (at most kMaxOtherShare of those there were), keep the first
// wall's mean range error within kMaxStandardErrors standard errors of the
// whole wall's, and on the wall alone leave out at most kMaxFlatLoss of the
// returns (a disc with |z| > 5 on a flat wall is a 6e-7 event).
constexpr double kMaxOtherShare = 0.05;
constexpr double kMaxFlatLoss = 0.01;

TEST(LeaveOutUnevenDiscs, RemovesAnUnsegmentedCornerAndKeepsAFlatWall) {
  const RangeNoiseModel noise = HokuyoNoise();
  const Plane3d wall{Eigen::Vector3d(-1, 0, 0), 2.0};   // x = 2
  const Plane3d other{Eigen::Vector3d(0, -1, 0), 1.5};  // y = 1.5
  for (const bool with_other : {true, false}) {
    std::mt19937_64 rng(23);
    std::normal_distribution<double> unit(0.0, 1.0);
    std::vector<Eigen::Vector3d> points;
    std::vector<double> sigmas, errors;
    std::vector<int> on_wall, candidates;
    for (int a = 0; a < 500; ++a) {
      for (int e = 0; e < 160; ++e) {
        const double az = (5.0 + 0.1 * a) * kDeg;
        const double el = (-20.0 + 0.25 * e) * kDeg;
        const Eigen::Vector3d u(std::cos(el) * std::cos(az),
                                std::cos(el) * std::sin(az), std::sin(el));
        const double t_wall = -wall.offset_m / wall.normal.dot(u);
        const double nu = other.normal.dot(u);
        const double t_other = nu < 0 ? -other.offset_m / nu : 1e9;
        const bool hits_wall = !with_other || t_wall < t_other;
        const double t = hits_wall ? t_wall : t_other;
        const double err = noise.Sigma(t) * unit(rng);
        const int i = static_cast<int>(points.size());
        points.push_back((t + err) * u);
        sigmas.push_back(noise.Sigma(t + err));
        errors.push_back(err);
        if (hits_wall) on_wall.push_back(i);
        // The candidates: within 4 sigmas of the wall's range.
        if (std::abs(t + err - t_wall) <= 4.0 * noise.Sigma(t_wall))
          candidates.push_back(i);
      }
    }
    std::vector<char> is_wall(points.size(), 0);
    for (const int i : on_wall) is_wall[i] = 1;
    int others_before = 0;
    for (const int i : candidates) others_before += !is_wall[i];
    int left_out = 0;
    const std::vector<int> kept = LeaveOutUnevenDiscs(
        points, sigmas, noise, wall, candidates, FlatnessOptions(), &left_out);
    int others_after = 0, n_kept_wall = 0;
    double sum_kept = 0.0, sum_all = 0.0, sum2 = 0.0;
    for (const int i : kept) {
      if (!is_wall[i]) {
        ++others_after;
        continue;
      }
      sum_kept += errors[i];
      ++n_kept_wall;
    }
    for (const int i : on_wall)
      sum_all += errors[i], sum2 += errors[i] * errors[i];
    const double n_all = static_cast<double>(on_wall.size());
    const double bias = sum_kept / n_kept_wall - sum_all / n_all;
    const double se = std::sqrt(sum2 / n_all) *
                      std::sqrt((n_all - n_kept_wall) / (n_kept_wall * n_all));
    std::printf(
        "%s: %zu candidates, %d of the other wall; left out %d, kept %d of "
        "the other wall; mean range error %+.4f mm against the whole wall's "
        "(s.e. %.4f)\n",
        with_other ? "with the unsegmented wall" : "the wall alone",
        candidates.size(), others_before, left_out, others_after, 1e3 * bias,
        1e3 * se);
    EXPECT_EQ(kept.size() + left_out, candidates.size());
    if (with_other) {
      EXPECT_GT(others_before, 500);  // the effect is there
      EXPECT_LE(others_after, kMaxOtherShare * others_before);
      EXPECT_LE(std::abs(bias), kMaxStandardErrors * std::max(se, 1e-6));
    } else {
      EXPECT_LE(left_out, kMaxFlatLoss * candidates.size());
    }
  }
}

TEST(BeamPlaneFitOptions, Check) {
  std::string why;
  EXPECT_TRUE(BeamPlaneFitOptions().Check(&why)) << why;
  BeamPlaneFitOptions o;
  o.rounds = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("rounds"), std::string::npos);
  o = BeamPlaneFitOptions();
  o.reject_k_sigma = 0;
  EXPECT_FALSE(o.Check(&why));
  o = BeamPlaneFitOptions();
  o.min_abs_cosine = 1.0;
  EXPECT_FALSE(o.Check(&why));
  o = BeamPlaneFitOptions();
  o.max_iterations = 0;
  EXPECT_FALSE(o.Check(&why));
  o = BeamPlaneFitOptions();
  o.convergence_m = 0;
  EXPECT_FALSE(o.Check(&why));
  o = BeamPlaneFitOptions();
  o.min_points = 3;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("min_points"), std::string::npos);
}

}  // namespace
}  // namespace mmcal
