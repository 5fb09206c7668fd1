// CalibrateExtrinsic on measurements drawn around the lab's true geometry
// (configs/scenes/lab_static.yaml, configs/rig_paper.yaml): the 8 balls on
// the room corner's two walls, the true left_from_cloud and stereo pair.
// Each measurement gets seeded Gaussian noise of the sigma the problem is
// told, so the solver's accuracy and its covariance's honesty are tested
// apart from the detectors (which tests/ covers end to end).

#include "solvers/extrinsic_calibration.h"

#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "calib/camera/stereo_planes.h"
#include "calib/core/chi_square.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kBallRadiusM = 0.02;
constexpr double kImageSigmaPx = 0.2;
constexpr double kLidarSigmaM = 0.004;  // per axis, a ball-with-wall fit
constexpr double kTapeSigmaM = 0.001;
constexpr double kMountSigmaM = 0.0015;  // ball centre off one radius
// A stereo wall plane (calib/camera/stereo_planes.h): normal angle and offset
// sigmas of a fit to thousands of textured-wall points.
constexpr double kPlaneAngleSigmaRad = 0.03 * M_PI / 180.0;
constexpr double kPlaneOffsetSigmaM = 0.001;

struct LabTruth {
  RigConfig rig;
  Rigid3d world_from_cloud;
  std::vector<Eigen::Vector3d> balls_in_cloud;
  std::vector<ExtrinsicWall> walls;  // east, north, in the cloud frame
};

LabTruth LoadLab() {
  const std::string root = MMCAL_SOURCE_DIR;
  LabTruth lab;
  lab.rig = LoadRig(root + "/configs/rig_paper.yaml");
  const SceneConfig scene =
      LoadSceneConfig(root + "/configs/scenes/lab_static.yaml");
  lab.world_from_cloud = scene.world_from_cloud;
  const Rigid3d cloud_from_world = Inverse(scene.world_from_cloud);
  for (const Sphere& s : scene.scene.spheres) {
    lab.balls_in_cloud.push_back(cloud_from_world * s.centre_in_world);
  }
  // The corner walls x = 4 (normal -x) and y = 3 (normal -y), into the room.
  for (const auto& [normal_in_world, point_in_world] :
       {std::pair{Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(4, 0, 0)},
        std::pair{Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, 3, 0)}}) {
    ExtrinsicWall wall;
    wall.normal_in_cloud = cloud_from_world.rotation * normal_in_world;
    wall.offset_m =
        -wall.normal_in_cloud.dot(cloud_from_world * point_in_world);
    lab.walls.push_back(wall);
  }
  return lab;
}

// A problem with noisy measurements; the true balls are moved off their
// walls by the mounting noise first (so the wall residual's sigma is real).
ExtrinsicProblem MakeProblem(const LabTruth& lab, uint32_t seed,
                             std::vector<Eigen::Vector3d>* true_balls) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  auto noise3 = [&](double sigma) -> Eigen::Vector3d {
    return Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) * sigma;
  };
  ExtrinsicProblem problem;
  problem.stereo = lab.rig.stereo;
  problem.ball_radius_m = kBallRadiusM;
  problem.walls = lab.walls;
  *true_balls = lab.balls_in_cloud;
  for (size_t j = 0; j < true_balls->size(); ++j) {
    // Balls 0-3 rest on the east wall, 4-7 on the north wall.
    const ExtrinsicWall& wall = lab.walls[j < 4 ? 0 : 1];
    (*true_balls)[j] += wall.normal_in_cloud * kMountSigmaM * normal(rng);
  }
  for (size_t j = 0; j < true_balls->size(); ++j) {
    const Eigen::Vector3d& truth = (*true_balls)[j];
    ExtrinsicBall ball;
    ball.name = "ball " + std::to_string(j);
    const Eigen::Vector3d in_left = lab.rig.left_from_cloud * truth;
    const auto left = lab.rig.stereo.left.Project(in_left);
    const auto right =
        lab.rig.stereo.right.Project(lab.rig.stereo.right_from_left * in_left);
    EXPECT_TRUE(left && right);
    ball.centre_left_px =
        *left + Eigen::Vector2d(normal(rng), normal(rng)) * kImageSigmaPx;
    ball.centre_right_px =
        *right + Eigen::Vector2d(normal(rng), normal(rng)) * kImageSigmaPx;
    ball.centre_left_sigma_px = kImageSigmaPx;
    ball.centre_right_sigma_px = kImageSigmaPx;
    ball.centre_in_cloud = truth + noise3(kLidarSigmaM);
    ball.centre_covariance_m2 =
        Eigen::Matrix3d::Identity() * kLidarSigmaM * kLidarSigmaM;
    problem.balls.push_back(ball);
  }
  for (int a = 0; a < static_cast<int>(true_balls->size()); ++a) {
    for (int b = a + 1; b < static_cast<int>(true_balls->size()); ++b) {
      TapeDistance tape;
      tape.ball_i = a;
      tape.ball_j = b;
      tape.distance_m = ((*true_balls)[a] - (*true_balls)[b]).norm() +
                        kTapeSigmaM * normal(rng);
      tape.sigma_m = kTapeSigmaM;
      problem.tapes.push_back(tape);
    }
  }
  // The corner walls as the stereo pair measures them in the left frame.
  for (int w = 0; w < 2; ++w) {
    const ExtrinsicWall& wall = lab.walls[w];
    ExtrinsicCameraPlane plane;
    plane.wall = w;
    const Eigen::Vector3d n_true =
        lab.rig.left_from_cloud.rotation * wall.normal_in_cloud;
    // A point of the wall: the foot of its balls' centroid.
    Eigen::Vector3d foot_in_cloud = Eigen::Vector3d::Zero();
    for (int j = 4 * w; j < 4 * w + 4; ++j)
      foot_in_cloud += lab.balls_in_cloud[j];
    foot_in_cloud /= 4.0;
    foot_in_cloud -= wall.normal_in_cloud *
                     (wall.normal_in_cloud.dot(foot_in_cloud) + wall.offset_m);
    const Eigen::Vector3d centroid_true =
        lab.rig.left_from_cloud * foot_in_cloud;
    Eigen::Vector3d t1, t2;
    PlaneTangentBasis(n_true, &t1, &t2);
    plane.normal_in_left =
        (n_true + kPlaneAngleSigmaRad * (normal(rng) * t1 + normal(rng) * t2))
            .normalized();
    plane.centroid_in_left =
        centroid_true + n_true * kPlaneOffsetSigmaM * normal(rng);
    plane.covariance =
        Eigen::Vector3d(kPlaneAngleSigmaRad * kPlaneAngleSigmaRad,
                        kPlaneAngleSigmaRad * kPlaneAngleSigmaRad,
                        kPlaneOffsetSigmaM * kPlaneOffsetSigmaM)
            .asDiagonal();
    problem.camera_planes.push_back(plane);
  }
  // Horn's result stands in: a few cm and a degree off the truth.
  problem.left_from_cloud_initial =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.01, -0.015, 0.012),
                             Eigen::Vector3d(0.03, -0.02, 0.025)) *
      lab.rig.left_from_cloud;
  return problem;
}

ExtrinsicCalibrationOptions TestOptions() {
  ExtrinsicCalibrationOptions options;
  options.wall_sigma_m = kMountSigmaM;
  return options;
}

constexpr double kChi2_6dof_9973 = 20.06;  // 99.73 % quantile

// left_from_cloud's 6 x 6 block of the solve's covariance (NaN when the
// report lacks it, which fails the NEES comparisons).
Eigen::Matrix<double, 6, 6> LeftFromCloudCovariance(
    const ExtrinsicCalibrationSummary& s) {
  const int i0 = s.covariance.IndexOf("left_from_cloud_rx");
  if (i0 < 0) return Eigen::Matrix<double, 6, 6>::Constant(NAN);
  return s.covariance.covariance.block<6, 6>(i0, i0);
}

TEST(ExtrinsicCalibration, RecoversTheLabExtrinsicWithinItsSigmas) {
  const LabTruth lab = LoadLab();
  std::vector<Eigen::Vector3d> true_balls;
  const ExtrinsicProblem problem = MakeProblem(lab, 7, &true_balls);
  const ExtrinsicCalibrationResult result =
      CalibrateExtrinsic(problem, ExtrinsicCalibrationConfig(), TestOptions());
  const ExtrinsicCalibrationSummary& s = result.summary;
  ASSERT_TRUE(s.usable) << s.message;
  EXPECT_EQ(s.num_wall_contacts, 8);
  EXPECT_EQ(s.num_tapes, 28);
  const Eigen::Matrix<double, 6, 1> error =
      LeftTangentError(result.left_from_cloud, lab.rig.left_from_cloud);
  const Eigen::Matrix<double, 6, 6> cov = LeftFromCloudCovariance(s);
  EXPECT_LT(error.dot(cov.ldlt().solve(error)), kChi2_6dof_9973);
  // The extrinsic's targets (3 mm, 0.1 deg; docs/method.md, "Targets") hold
  // for these measurement sigmas.
  constexpr double kRotationToleranceDeg = 0.1;
  constexpr double kTranslationToleranceM = 0.003;
  EXPECT_LT(error.head<3>().norm() / kDeg, kRotationToleranceDeg);
  EXPECT_LT(error.tail<3>().norm(), kTranslationToleranceM);
  // Whitened residuals with the right sigmas: sigma0^2 near 1.
  constexpr double kVarianceFactorTolerance = 0.5;
  EXPECT_NEAR(s.variance_factor, 1.0, kVarianceFactorTolerance);
  std::printf(
      "extrinsic error %.4f deg, %.2f mm (1-sigma %.4f deg, %.2f mm); "
      "image RMS %.3f/%.3f px, tape RMS %.2f mm, variance factor %.3f\n",
      error.head<3>().norm() / kDeg, 1e3 * error.tail<3>().norm(),
      std::sqrt(cov.topLeftCorner<3, 3>().trace()) / kDeg,
      1e3 * std::sqrt(cov.bottomRightCorner<3, 3>().trace()),
      s.rms_image_left_px, s.rms_image_right_px, 1e3 * s.rms_tape_m,
      s.variance_factor);
}

// A single wall is not degenerate for the extrinsic (docs/cli.md,
// "Degenerate data"): the four balls of the lab's east wall alone (not
// collinear), that wall and its stereo plane, the tapes among those balls.
// The solve is usable and the truth inside the 99.73 % ellipsoid of its
// covariance.
TEST(ExtrinsicCalibration, OneWallIsEnough) {
  const LabTruth lab = LoadLab();
  std::vector<Eigen::Vector3d> true_balls;
  ExtrinsicProblem problem = MakeProblem(lab, 7, &true_balls);
  problem.balls.resize(4);  // balls 0-3 rest on the east wall
  problem.walls.resize(1);
  problem.camera_planes.resize(1);  // the east wall's (wall 0)
  std::vector<TapeDistance> tapes;
  for (const TapeDistance& t : problem.tapes) {
    if (t.ball_i < 4 && t.ball_j < 4) tapes.push_back(t);
  }
  problem.tapes = tapes;
  const BallLayoutConditioning layout = BallLayoutOf(problem);
  EXPECT_LT(layout.roll_sigma_rad, layout.max_roll_sigma_rad);
  const ExtrinsicCalibrationResult result =
      CalibrateExtrinsic(problem, ExtrinsicCalibrationConfig(), TestOptions());
  const ExtrinsicCalibrationSummary& s = result.summary;
  ASSERT_TRUE(s.usable) << s.message;
  EXPECT_EQ(s.num_wall_contacts, 4);
  EXPECT_EQ(s.num_tapes, 6);
  const Eigen::Matrix<double, 6, 1> error =
      LeftTangentError(result.left_from_cloud, lab.rig.left_from_cloud);
  const Eigen::Matrix<double, 6, 6> cov = LeftFromCloudCovariance(s);
  EXPECT_LT(error.dot(cov.ldlt().solve(error)), kChi2_6dof_9973);
}

TEST(ExtrinsicCalibration, CovarianceIsHonestOverThirtySeeds) {
  const LabTruth lab = LoadLab();
  constexpr int kDraws = 30;
  double nees = 0.0;
  for (int draw = 0; draw < kDraws; ++draw) {
    std::vector<Eigen::Vector3d> true_balls;
    const ExtrinsicProblem problem = MakeProblem(lab, 100 + draw, &true_balls);
    ExtrinsicCalibrationOptions options = TestOptions();
    options.loss = "trivial";
    const ExtrinsicCalibrationResult result =
        CalibrateExtrinsic(problem, ExtrinsicCalibrationConfig(), options);
    ASSERT_TRUE(result.summary.usable) << result.summary.message;
    const auto& cov = result.summary.covariance;
    const int i0 = cov.IndexOf("left_from_cloud_rx");
    const Eigen::Matrix<double, 6, 1> error =
        LeftTangentError(result.left_from_cloud, lab.rig.left_from_cloud);
    nees += error.dot(cov.covariance.block<6, 6>(i0, i0).ldlt().solve(error));
  }
  nees /= kDraws;
  const auto [lo, hi] = MeanNeesBand95(kDraws, 6);
  std::printf("mean NEES (6 dof, %d draws) %.3f, 95 %% band [%.3f, %.3f]\n",
              kDraws, nees, lo, hi);
  EXPECT_GT(nees, lo);
  EXPECT_LT(nees, hi);
}

TEST(ExtrinsicCalibration, DegenerateInputIsReported) {
  const LabTruth lab = LoadLab();
  std::vector<Eigen::Vector3d> true_balls;
  ExtrinsicProblem problem = MakeProblem(lab, 3, &true_balls);

  ExtrinsicProblem two = problem;
  two.balls.resize(2);
  two.tapes.clear();
  const auto r2 =
      CalibrateExtrinsic(two, ExtrinsicCalibrationConfig(), TestOptions());
  EXPECT_FALSE(r2.summary.usable);
  EXPECT_NE(r2.summary.message.find("at least 3"), std::string::npos)
      << r2.summary.message;

  // Three balls on one line.
  ExtrinsicProblem line = problem;
  line.balls.resize(3);
  line.tapes.clear();
  for (int j = 0; j < 3; ++j) {
    line.balls[j].centre_in_cloud = Eigen::Vector3d(1.5, 0.1 * j, 0.05 * j);
  }
  const auto r3 =
      CalibrateExtrinsic(line, ExtrinsicCalibrationConfig(), TestOptions());
  EXPECT_FALSE(r3.summary.usable);
  EXPECT_NE(r3.summary.message.find("collinear"), std::string::npos)
      << r3.summary.message;
}

// The layout statistic of BallLayoutOf on a known construction: four balls
// 1.5 m ahead along a 0.3 m line (cloud y), offset across it (cloud z) by
// +h, -h, -h, +h (centroid on the line, no tilt of the principal axis),
// lidar centres of sigma 1 mm: the rotation about the line has the 1-sigma
// sigma / (h sqrt(4)) exactly; the bound is radius / farthest distance.
ExtrinsicProblem FourBallsAcrossALine(double h_m) {
  constexpr double kSigmaM = 0.001;
  ExtrinsicProblem problem;
  problem.ball_radius_m = kBallRadiusM;
  const double sign[4] = {1, -1, -1, 1};
  for (int j = 0; j < 4; ++j) {
    ExtrinsicBall ball;
    ball.name = "ball " + std::to_string(j);
    ball.centre_left_px = Eigen::Vector2d(100.0 * j, 50.0);
    ball.centre_in_cloud = Eigen::Vector3d(1.5, 0.1 * j, sign[j] * h_m);
    ball.centre_covariance_m2 = Eigen::Matrix3d::Identity() * kSigmaM * kSigmaM;
    problem.balls.push_back(ball);
  }
  return problem;
}

TEST(ExtrinsicCalibration, BallLayoutConditioningOfAKnownLayout) {
  constexpr double kRelativeTolerance = 1e-9;
  const double farthest_m = Eigen::Vector3d(1.5, 0.3, 0.05).norm();
  for (const double h_m : {0.02, 0.05}) {
    const BallLayoutConditioning layout =
        BallLayoutOf(FourBallsAcrossALine(h_m));
    EXPECT_EQ(layout.num_balls, 4);
    const double expected_rad = 0.001 / (h_m * 2.0);
    EXPECT_NEAR(layout.roll_sigma_rad, expected_rad,
                kRelativeTolerance * expected_rad);
    EXPECT_NEAR(layout.spread_across_m, h_m, kRelativeTolerance * h_m);
    const double bound_rad =
        kBallRadiusM / Eigen::Vector3d(1.5, 0.3, h_m).norm();
    EXPECT_NEAR(layout.max_roll_sigma_rad, bound_rad,
                kRelativeTolerance * bound_rad);
    EXPECT_LE(layout.max_roll_sigma_rad, kBallRadiusM / 1.5);
    EXPECT_GE(layout.max_roll_sigma_rad, kBallRadiusM / farthest_m);
  }
  // 2 cm across: 0.025 rad > 0.013 rad, refused although the spread is
  // above the 1 cm floor; 5 cm: 0.010 rad, accepted.
  EXPECT_GT(BallLayoutOf(FourBallsAcrossALine(0.02)).roll_sigma_rad,
            BallLayoutOf(FourBallsAcrossALine(0.02)).max_roll_sigma_rad);
  EXPECT_LT(BallLayoutOf(FourBallsAcrossALine(0.05)).roll_sigma_rad,
            BallLayoutOf(FourBallsAcrossALine(0.05)).max_roll_sigma_rad);
  const auto r = CalibrateExtrinsic(
      FourBallsAcrossALine(0.02), ExtrinsicCalibrationConfig(), TestOptions());
  EXPECT_FALSE(r.summary.usable);
  EXPECT_NE(r.summary.message.find("degenerate: the 4 balls seen by both "
                                   "sensors are collinear"),
            std::string::npos)
      << r.summary.message;
  // Exactly on the line: no information about the rotation at all.
  EXPECT_TRUE(
      std::isinf(BallLayoutOf(FourBallsAcrossALine(0.0)).roll_sigma_rad));
  // The lab's layout (8 balls on two walls, sum d^2 = 0.71 m^2, the
  // farthest 1.88 m away) with this file's 4 mm lidar sigma: 0.27 deg
  // against the bound's 0.61 deg.
  const LabTruth lab = LoadLab();
  std::vector<Eigen::Vector3d> true_balls;
  const BallLayoutConditioning lab_layout =
      BallLayoutOf(MakeProblem(lab, 3, &true_balls));
  EXPECT_LT(lab_layout.roll_sigma_rad, 0.5 * lab_layout.max_roll_sigma_rad);
}

// Without walls, camera planes and tapes (the balls-only refinement) the
// rotation is weaker: the reported sigma grows.
TEST(ExtrinsicCalibration, WallsAndTapesTightenTheRotation) {
  const LabTruth lab = LoadLab();
  std::vector<Eigen::Vector3d> true_balls;
  const ExtrinsicProblem problem = MakeProblem(lab, 11, &true_balls);
  ExtrinsicCalibrationConfig balls_only;
  balls_only.use_walls = false;
  balls_only.use_tapes = false;
  balls_only.use_camera_planes = false;
  const auto full =
      CalibrateExtrinsic(problem, ExtrinsicCalibrationConfig(), TestOptions());
  const auto weak = CalibrateExtrinsic(problem, balls_only, TestOptions());
  ASSERT_TRUE(full.summary.usable && weak.summary.usable);
  auto rotation_sigma = [](const CovarianceReport& c) {
    const int i0 = c.IndexOf("left_from_cloud_rx");
    return std::sqrt(c.covariance.block<3, 3>(i0, i0).trace());
  };
  const double full_deg = rotation_sigma(full.summary.covariance) / kDeg;
  const double weak_deg = rotation_sigma(weak.summary.covariance) / kDeg;
  std::printf("rotation 1-sigma: full %.4f deg, balls only %.4f deg\n",
              full_deg, weak_deg);
  constexpr double kMinImprovement = 1.5;
  EXPECT_GT(weak_deg, kMinImprovement * full_deg);
}

}  // namespace
}  // namespace mmcal
