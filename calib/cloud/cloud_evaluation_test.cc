// Tests of the cloud evaluation against hand-made truth: the statistics of
// a hand-computed set; signed point-to-plane and nearest-neighbour
// distances of points at known heights above a plane (through a
// transform); outliers kept out; the surface density of clouds of known
// density (near the sensor and overall, with range noise); the colour
// error and wrong-colour share of a cloud with a known share of wrong
// colours; a reference in millimetres caught by the scale check; the whole
// register-and-evaluate run on a room corner; the error image's pixels.
#include "calib/cloud/cloud_evaluation.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr double kExactM = 1e-6;  // float32 positions near 1 m

// A regular grid on z = 0 over [x0, x1] x [y0, y1], spacing s.
std::vector<Eigen::Vector3d> Grid(double x0, double x1, double y0, double y1,
                                  double s) {
  std::vector<Eigen::Vector3d> out;
  for (double x = x0; x <= x1 + 1e-9; x += s)
    for (double y = y0; y <= y1 + 1e-9; y += s) out.emplace_back(x, y, 0);
  return out;
}

PointCloud CloudOf(const std::vector<Eigen::Vector3d>& p) {
  PointCloud c;
  for (const auto& q : p) c.xyz.push_back(q.cast<float>());
  return c;
}

TEST(DistanceStatsTest, HandComputed) {
  const DistanceStats s = ComputeDistanceStats({-0.003, 0.001, 0.002, 0.004});
  EXPECT_EQ(s.count, 4);
  EXPECT_NEAR(s.mean_m, 0.001, 1e-15);
  EXPECT_NEAR(s.mae_m, 0.0025, 1e-15);
  EXPECT_NEAR(s.rmse_m, std::sqrt(7.5) * 1e-3, 1e-15);
  EXPECT_NEAR(s.std_m, std::sqrt(6.5) * 1e-3, 1e-15);
  // Nearest rank of |d| = {1, 2, 3, 4} mm: ceil(0.5 * 4) = 2nd, ceil(3.6) =
  // 4th, ceil(3.96) = 4th.
  EXPECT_DOUBLE_EQ(s.p50_m, 0.002);
  EXPECT_DOUBLE_EQ(s.p90_m, 0.004);
  EXPECT_DOUBLE_EQ(s.p99_m, 0.004);
  EXPECT_DOUBLE_EQ(s.max_m, 0.004);
  EXPECT_EQ(ComputeDistanceStats({}).count, 0);
}

TEST(EvaluateCloudTest, SignedDistancesAboveAPlaneThroughATransform) {
  // Reference: the plane z = 0 in ref, 5 mm grid (its 1 cm voxel
  // centroids lie on the plane too). Cloud points right
  // above grid nodes, alternately 6 mm in front of it (towards the sensor
  // at z = +1.5 m) and 3 mm behind, plus 10 points 0.5 m away (outliers).
  // The cloud is given in its own frame, ref_from_cloud a few degrees off.
  EvaluationReference reference(CloudOf(Grid(0, 2, 0, 2, 0.005)));
  const Rigid3d ref_from_cloud = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.03, -0.02, 0.5), Eigen::Vector3d(0.1, -0.2, 0.05));
  const Rigid3d cloud_from_ref = Inverse(ref_from_cloud);
  std::vector<Eigen::Vector3d> in_ref;
  for (int i = 0; i < 100; ++i) {
    for (int j = 0; j < 100; ++j) {
      const double h = (i + j) % 2 == 0 ? 0.006 : -0.003;
      in_ref.emplace_back(0.5 + 0.01 * i, 0.5 + 0.01 * j, h);
    }
  }
  for (int k = 0; k < 10; ++k) in_ref.emplace_back(1.0 + 0.01 * k, 1.0, 0.5);
  std::vector<Eigen::Vector3d> in_cloud;
  for (const auto& p : in_ref) in_cloud.push_back(cloud_from_ref * p);
  CloudEvaluationOptions options;
  options.sensor_in_cloud = cloud_from_ref * Eigen::Vector3d(1, 1, 1.5);
  const CloudEvaluation ev =
      EvaluateCloud(CloudOf(in_cloud), &reference, ref_from_cloud, options);
  ASSERT_TRUE(ev.usable) << ev.message;
  EXPECT_EQ(ev.points, 10010);
  EXPECT_EQ(ev.included, 10010);
  EXPECT_EQ(ev.outliers, 10);
  EXPECT_EQ(ev.evaluated, 10000);
  EXPECT_NEAR(ev.outlier_share, 10.0 / 10010, 1e-12);
  // Half at +6 mm, half at -3 mm.
  const DistanceStats& p = ev.point_to_plane;
  EXPECT_NEAR(p.mean_m, 0.0015, kExactM);
  EXPECT_NEAR(p.mae_m, 0.0045, kExactM);
  EXPECT_NEAR(p.rmse_m, std::sqrt((36 + 9) / 2.0) * 1e-3, kExactM);
  EXPECT_NEAR(p.std_m, 0.0045, kExactM);
  EXPECT_NEAR(p.p50_m, 0.003, kExactM);
  EXPECT_NEAR(p.p90_m, 0.006, kExactM);
  const DistanceStats& n = ev.nearest_neighbour;
  EXPECT_NEAR(n.mean_m, 0.0045, kExactM);  // unsigned: mean = MAE
  EXPECT_NEAR(n.mae_m, 0.0045, kExactM);
  EXPECT_NEAR(ev.plane_distance_m[0], 0.006, kExactM);
  EXPECT_NEAR(ev.plane_distance_m[1], -0.003, kExactM);
  EXPECT_NEAR(ev.nn_distance_m[10005], 0.5, kExactM);  // an outlier keeps it
  EXPECT_FALSE(ev.colour.has_value());

  // An include mask: only the points in front.
  std::vector<uint8_t> include(in_cloud.size(), 0);
  for (int k = 0; k < 10000; ++k) include[k] = (k / 100 + k % 100) % 2 == 0;
  const CloudEvaluation front =
      EvaluateCloud(CloudOf(in_cloud), &reference, ref_from_cloud, options,
                    nullptr, &include);
  EXPECT_EQ(front.included, 5000);
  EXPECT_EQ(front.outliers, 0);
  EXPECT_NEAR(front.point_to_plane.mean_m, 0.006, kExactM);
  EXPECT_NEAR(front.point_to_plane.std_m, 0.0, kExactM);
  EXPECT_TRUE(std::isnan(front.plane_distance_m[1]));

  // Nothing near the reference: not usable, and says so.
  const CloudEvaluation none = EvaluateCloud(
      CloudOf({Eigen::Vector3d(9, 9, 9)}), &reference, Rigid3d(), options);
  EXPECT_FALSE(none.usable);
  EXPECT_THAT(none.message, HasSubstr("within 0.1 m"));
}

// Points spread uniformly at `per_m2` over a rectangle of the plane through
// `origin` spanned by u, v (half sizes a, b), with range noise sigma along
// the normal.
void Scatter(const Eigen::Vector3d& origin, const Eigen::Vector3d& u,
             const Eigen::Vector3d& v, double a, double b, double per_m2,
             double sigma, std::mt19937* rng,
             std::vector<Eigen::Vector3d>* out) {
  std::uniform_real_distribution<double> unit(-1, 1);
  std::normal_distribution<double> noise(0, sigma);
  const Eigen::Vector3d n = u.cross(v);
  const int count = static_cast<int>(std::lround(per_m2 * 4 * a * b));
  for (int k = 0; k < count; ++k) {
    out->push_back(origin + unit(*rng) * a * u + unit(*rng) * b * v +
                   noise(*rng) * n);
  }
}

TEST(SurfaceDensityTest, KnownDensitiesNearTheSensorAndOverall) {
  // Near the sensor: a tilted lattice of 4.5 mm spacing (a scanner's
  // regular pattern, 49,383 points/m^2) 0.6 m away, 10 mm range noise
  // along its normal. Far: randomly placed points on a wall 3 m away at
  // 6,000 points/m^2, the same noise.
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.010);
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Vector3d u = Eigen::Vector3d(1, 1, 0).normalized();
  const Eigen::Vector3d v = Eigen::Vector3d(-1, 1, 2).normalized();
  const Eigen::Vector3d n = u.cross(v);
  constexpr double kSpacingM = 0.0045;
  for (int a = -55; a <= 55; ++a) {
    for (int b = -55; b <= 55; ++b) {
      pts.push_back(Eigen::Vector3d(0.3, 0.3, 0.4) + a * kSpacingM * u +
                    b * kSpacingM * v + noise(rng) * n);
    }
  }
  const size_t near_count = pts.size();
  constexpr double kFarPerM2 = 6000;
  Scatter({3, 0, 0}, Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), 2, 1.5,
          kFarPerM2, 0.010, &rng, &pts);
  const KdTree3d tree(pts);
  CloudEvaluationOptions options;  // R = 25 mm
  const double disc_m2 =
      M_PI * options.density_radius_m * options.density_radius_m;
  std::vector<int> all(pts.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const std::vector<int> near =
      tree.WithinRadius(options.sensor_in_cloud, options.near_sensor_radius_m);
  EXPECT_EQ(near.size(), near_count);
  const SurfaceDensity dn = ComputeSurfaceDensity(tree, near, options);
  const SurfaceDensity df = ComputeSurfaceDensity(
      tree, std::vector<int>(all.begin() + near_count, all.end()), options);
  // A disc of 25 / 4.5 lattice steps around a lattice point holds 97
  // points (counted by hand: the lattice points with a^2 + b^2 <= 30.86,
  // the point itself included; pi 5.56^2 = 96.96), the same at every
  // sample away from the patch's edges. Randomly placed points: the point
  // itself plus a Poisson count of mean 6000 pi R^2 = 11.8.
  const double near_truth = 97 / disc_m2;
  const double far_truth = kFarPerM2 + 1 / disc_m2;
  std::printf(
      "density near %.0f (lattice %.0f, expected %.0f), far %.0f "
      "(%.0f + 1 / (pi R^2) = %.0f) points/m^2\n",
      dn.median_points_per_m2, 1 / (kSpacingM * kSpacingM), near_truth,
      df.median_points_per_m2, kFarPerM2, far_truth);
  // Inside the lattice the count is exact; the ~10 % of samples near the
  // edges (half discs) move the interpolated median by < 1 %.
  constexpr double kLatticeTolerance = 0.01;
  // The interpolated median of 1 + Poisson(11.8) sits ~1/6 count (1.4 %)
  // below the mean, plus the wall's edges and 5000 samples' scatter.
  constexpr double kRandomTolerance = 0.06;
  EXPECT_NEAR(dn.median_points_per_m2, near_truth,
              kLatticeTolerance * near_truth);
  EXPECT_NEAR(df.median_points_per_m2, far_truth, kRandomTolerance * far_truth);
  EXPECT_EQ(dn.samples, options.density_samples);
  EXPECT_EQ(dn.region_points, static_cast<int64_t>(near_count));
  EXPECT_LT(df.p10_points_per_m2, df.median_points_per_m2);
  EXPECT_GT(df.p90_points_per_m2, df.median_points_per_m2);
  EXPECT_FALSE(ComputeSurfaceDensity(tree, {}, options).valid());
}

TEST(EvaluateCloudTest, ColourErrorAndWrongShare) {
  // Reference plane; truth: red for x < 1, blue beyond, unknown for y > 1.9.
  EvaluationReference reference(CloudOf(Grid(0, 2, 0, 2, 0.01)));
  const TruthColourFn truth =
      [](const Eigen::Vector3d& p) -> std::optional<Eigen::Vector3d> {
    if (p.y() > 1.9) return std::nullopt;
    return p.x() < 1 ? Eigen::Vector3d(1, 0, 0) : Eigen::Vector3d(0, 0, 1);
  };
  PointCloud cloud;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0, 2);
  std::uniform_int_distribution<int> jitter(-6, 6);
  constexpr int kPoints = 20000;
  int wrong = 0, known = 0;
  double sum_error = 0;
  for (int k = 0; k < kPoints; ++k) {
    const Eigen::Vector3d p(unit(rng), unit(rng), 0.002);
    cloud.xyz.push_back(p.cast<float>());
    const bool red = p.x() < 1;
    std::array<uint8_t, 3> c = red ? std::array<uint8_t, 3>{255, 0, 0}
                                   : std::array<uint8_t, 3>{0, 0, 255};
    if (k % 50 == 0) {
      std::swap(c[0], c[2]);  // wrong surface: error (255 + 255) / 3
    } else {
      // Noise of up to 6 levels on the green channel only.
      c[1] = static_cast<uint8_t>(std::abs(jitter(rng)));
    }
    cloud.rgb.push_back(c);
    if (p.y() > 1.9) continue;
    ++known;
    const double e = k % 50 == 0 ? 510.0 / 3 : c[1] / 3.0;
    sum_error += e;
    wrong += k % 50 == 0;
  }
  const CloudEvaluation ev = EvaluateCloud(cloud, &reference, Rigid3d(),
                                           CloudEvaluationOptions(), truth);
  ASSERT_TRUE(ev.colour.has_value());
  const ColourStats& cs = *ev.colour;
  EXPECT_EQ(cs.compared, known);
  EXPECT_EQ(cs.no_truth, kPoints - known);
  EXPECT_EQ(cs.wrong, wrong);
  EXPECT_NEAR(cs.wrong_share, static_cast<double>(wrong) / known, 1e-12);
  EXPECT_NEAR(cs.mae_levels, sum_error / known, 1e-9);
  EXPECT_DOUBLE_EQ(cs.threshold_levels, 25.5);
}

// A room corner (floor and two walls, 4 x 3 x 2.5 m) sampled at `n` points
// with noise sigma along the normals, scaled by `scale` (1000: millimetres).
std::vector<Eigen::Vector3d> Room(int n, double sigma, uint32_t seed,
                                  double scale = 1.0) {
  std::mt19937 rng(seed);
  std::vector<Eigen::Vector3d> out;
  const double per_m2 = n / (12.0 + 7.5 + 10.0);
  Scatter({2, 1.5, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), 2,
          1.5, per_m2, sigma, &rng, &out);
  Scatter({0, 1.5, 1.25}, Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
          1.5, 1.25, per_m2, sigma, &rng, &out);
  Scatter({2, 0, 1.25}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), 2,
          1.25, per_m2, sigma, &rng, &out);
  // A box, so that nothing slides.
  Scatter({1.5, 1.2, 0.5}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
          0.3, 0.2, per_m2, sigma, &rng, &out);
  Scatter({1.8, 1.2, 0.25}, Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
          0.2, 0.25, per_m2, sigma, &rng, &out);
  for (auto& p : out) p *= scale;
  return out;
}

TEST(ScaleCheckTest, AReferenceInMillimetresIsCaught) {
  const KdTree3d cloud(Room(20000, 0.01, 1));
  const KdTree3d same(Room(80000, 0.001, 2));
  const KdTree3d mm(Room(80000, 0.001, 2, 1000.0));
  const KdTree3d cm(Room(80000, 0.001, 2, 100.0));
  const ScaleCheck ok = CompareCloudScales(cloud, same, ScaleCheckOptions());
  EXPECT_TRUE(ok.ok) << ok.message;
  EXPECT_NEAR(ok.extent_ratio, 1.0, 0.1);
  EXPECT_LT(ok.spacing_ratio, 1.0);  // the reference is denser
  const ScaleCheck bad = CompareCloudScales(cloud, mm, ScaleCheckOptions());
  EXPECT_FALSE(bad.ok);
  EXPECT_NEAR(bad.extent_ratio, 1000.0, 100.0);
  EXPECT_THAT(bad.message,
              HasSubstr("reference looks like it is in millimetres"));
  EXPECT_THAT(CompareCloudScales(cloud, cm, ScaleCheckOptions()).message,
              HasSubstr("centimetres"));
  EXPECT_THAT(CompareCloudScales(mm, cloud, ScaleCheckOptions()).message,
              HasSubstr("cloud looks like it is in millimetres"));
  try {
    RequireSameScale(bad, "reference/reference.ply");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(),
                AllOf(HasSubstr("reference/reference.ply"),
                      HasSubstr("'units'"), HasSubstr("millimetres")));
  }
  RequireSameScale(ok, "x.ply");  // no throw
  const KdTree3d empty(std::vector<Eigen::Vector3d>{});
  EXPECT_FALSE(CompareCloudScales(empty, same, ScaleCheckOptions()).ok);
}

TEST(RegisterAndEvaluateTest, RoomCornerFromAFewCentimetresOff) {
  // Reference 1 mm noise; cloud 8 mm noise along the normals, in its own
  // frame; the start 3 cm and 2 deg off the truth.
  constexpr double kCloudNoiseM = 0.008;
  const Rigid3d ref_from_cloud =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.035, -0.052, 0.070),
                             Eigen::Vector3d(0.045, -0.030, 0.025));
  const Rigid3d start =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.02, -0.015, 0.018),
                             Eigen::Vector3d(0.02, -0.015, 0.015)) *
      ref_from_cloud;
  const PointCloud reference = CloudOf(Room(200000, 0.001, 1));
  std::vector<Eigen::Vector3d> cloud_pts;
  for (const auto& p : Room(50000, kCloudNoiseM, 2))
    cloud_pts.push_back(Inverse(ref_from_cloud) * p);
  CloudEvaluationOptions options;
  options.sensor_in_cloud =
      Inverse(ref_from_cloud) * Eigen::Vector3d(2, 1.5, 1.2);
  const CloudEvaluation ev = RegisterAndEvaluate(CloudOf(cloud_pts), reference,
                                                 start, IcpOptions(), options);
  ASSERT_TRUE(ev.usable) << ev.message;
  ASSERT_TRUE(ev.registration.has_value());
  EXPECT_LT(
      RotationAngleBetween(ev.ref_from_cloud.rotation, ref_from_cloud.rotation),
      0.02 * M_PI / 180);
  EXPECT_LT((ev.ref_from_cloud.translation - ref_from_cloud.translation).norm(),
            0.001);
  std::printf(
      "point-to-plane RMSE %.2f mm STD %.2f bias %.3f, NN RMSE %.2f mm; "
      "total %.2f s\n",
      ev.point_to_plane.rmse_m * 1e3, ev.point_to_plane.std_m * 1e3,
      ev.point_to_plane.mean_m * 1e3, ev.nearest_neighbour.rmse_m * 1e3,
      ev.timings.total.wall_s);
  // The noise is what is measured, plus the reference's 1 mm averaged
  // over the 12 points of each plane; 50,000 samples of it scatter by
  // 0.3 %.
  const double expected = std::hypot(kCloudNoiseM, 0.001 / std::sqrt(12.0));
  constexpr double kRmseTolerance = 0.02;
  EXPECT_NEAR(ev.point_to_plane.rmse_m, expected, kRmseTolerance * expected);
  EXPECT_NEAR(ev.point_to_plane.std_m, expected, kRmseTolerance * expected);
  EXPECT_LT(std::abs(ev.point_to_plane.mean_m), 0.0005);
  EXPECT_LT(ev.outlier_share, 0.001);
  EXPECT_TRUE(ev.scale.ok);

  // The same reference in millimetres: stopped with the reason.
  PointCloud mm = reference;
  for (auto& p : mm.xyz) p *= 1000.0f;
  const CloudEvaluation bad =
      RegisterAndEvaluate(CloudOf(cloud_pts), mm, start, IcpOptions(), options);
  EXPECT_FALSE(bad.usable);
  EXPECT_FALSE(bad.registration.has_value());
  EXPECT_THAT(bad.message, HasSubstr("millimetres"));

  // An empty cloud, or an include mask that keeps nothing: said so.
  const CloudEvaluation empty = RegisterAndEvaluate(
      PointCloud(), reference, start, IcpOptions(), options);
  EXPECT_FALSE(empty.usable);
  EXPECT_THAT(empty.message, HasSubstr("the cloud has no point"));
  const std::vector<uint8_t> none(cloud_pts.size(), 0);
  const CloudEvaluation masked =
      RegisterAndEvaluate(CloudOf(cloud_pts), reference, start, IcpOptions(),
                          options, nullptr, &none);
  EXPECT_FALSE(masked.usable);
  EXPECT_EQ(masked.included, 0);
}

TEST(ErrorImageTest, PixelsCarryTheErrorColourAndTheNearestPointWins) {
  CameraIntrinsics camera;
  camera.width = 64;
  camera.height = 48;
  camera.params = {50, 50, 31.5, 23.5, 0, 0, 0, 0, 0};
  // Three points on the optical axis's pixel neighbourhood: (32, 24) gets
  // a far point of error 0 and a near point of error >= max; (10, 10) a
  // point without error; one point behind the camera.
  const std::vector<Eigen::Vector3f> pts = {{0.01f, 0.01f, 2.0f},
                                            {0.005f, 0.005f, 1.0f},
                                            {-0.43f, -0.27f, 2.0f},
                                            {0, 0, -1.0f}};
  const std::vector<float> err = {
      0.0f, 0.08f, std::numeric_limits<float>::quiet_NaN(), 0.0f};
  ErrorImageOptions options;
  options.point_radius_px = 0;
  const cv::Mat img = RenderErrorImage(pts, err, camera, Rigid3d(), options);
  ASSERT_EQ(img.cols, 64 + 110);
  ASSERT_EQ(img.rows, 48);
  cv::Mat ramp(1, 256, CV_8UC1);
  for (int k = 0; k < 256; ++k)
    ramp.at<uint8_t>(0, k) = static_cast<uint8_t>(k);
  cv::Mat lut;
  cv::applyColorMap(ramp, lut, cv::COLORMAP_VIRIDIS);
  // Point 0 projects to (31.5 + 0.25, 23.5 + 0.25) -> (32, 24); point 1 to
  // the same pixel, nearer, saturated.
  EXPECT_EQ(img.at<cv::Vec3b>(24, 32), lut.at<cv::Vec3b>(0, 255));
  // Point 2: u = 50 (-0.215) + 31.5 = 20.75, v = 50 (-0.135) + 23.5 = 16.75.
  EXPECT_EQ(img.at<cv::Vec3b>(17, 21), options.no_error);
  EXPECT_EQ(img.at<cv::Vec3b>(0, 0), options.background);
  // Without the near point, the far one shows error 0.
  const cv::Mat far =
      RenderErrorImage({pts[0]}, {0.0f}, camera, Rigid3d(), options);
  EXPECT_EQ(far.at<cv::Vec3b>(24, 32), lut.at<cv::Vec3b>(0, 0));

  // The PNG decodes to the same pixels.
  const std::string path = ::testing::TempDir() + "/mmcal_error_image.png";
  WritePngImage(path, img);
  const cv::Mat back = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace mmcal
