// Perturbation sweeps (pipeline/perturbation_sweep.h): the analytic pixel
// Jacobian against central differences of the lidar model and the
// projection, and the spec read or refused with the file, the key and what
// was expected.
#include "pipeline/perturbation_sweep.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "calib/lidar/lidar_model.h"
#include "tests/spec_file_test.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// Central differences of a smooth function: the truncation error is
// O(h^2 f''') (~1e-8 px here), rounding ~1e-16 * |uv| / h (~1e-7 px).
constexpr double kStep = 1e-6;
constexpr double kJacobianTolerance = 1e-5;  // px per unit, absolute
constexpr double kValueTolerancePx = 1e-9;

struct ReturnSetup {
  CloudPoint point;
  CameraIntrinsics left;
  std::array<double, kNumAxisParams> axis{0.01, -0.02, 0.009, -0.007};
  AxisGauge gauge;
  Rigid3d left_from_cloud;
};

ReturnSetup MakeReturnSetup() {
  ReturnSetup s;
  s.point.range_m = 2.0;
  s.point.alpha_rad = 0.3;
  s.point.beta_rad = 0.4;
  s.left.width = 1280;
  s.left.height = 720;
  s.left.params = {700, 702, 640, 360, -0.2, 0.05, 0.001, -0.002, 0.01};
  s.gauge.rotation_y_rad = 0.003;
  s.gauge.translation_y_m = 0.002;
  // The cloud's x (forward) into the camera's z, as on the rig.
  s.left_from_cloud = Rigid3d::FromAngleAxis(Eigen::Vector3d(1.21, -1.21, 1.21),
                                             Eigen::Vector3d(0.06, 0.1, -0.03));
  return s;
}

// The pixel with the 19 columns' parameters moved by `delta` (SI), by the
// double-precision path (PointInCloud, Rigid3d, Project).
Eigen::Vector2d PixelMoved(const ReturnSetup& s, int column, double delta) {
  CameraIntrinsics left = s.left;
  std::array<double, kNumAxisParams> axis = s.axis;
  Rigid3d left_from_cloud = s.left_from_cloud;
  if (column < kPixelJacobianAxis) {
    left.params[column] += delta;
  } else if (column < kPixelJacobianExtrinsic) {
    axis[column - kPixelJacobianAxis] += delta;
  } else if (column < kPixelJacobianExtrinsic + 3) {
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    w[column - kPixelJacobianExtrinsic] = delta;
    left_from_cloud.rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(std::abs(delta), w.normalized())) *
        left_from_cloud.rotation;
  } else {
    left_from_cloud.translation[column - kPixelJacobianExtrinsic - 3] += delta;
  }
  const Eigen::Vector3d p_in_cloud =
      PointInCloud(s.point.range_m, s.point.alpha_rad, s.point.beta_rad,
                   ServoFromLidarFromAxisParams(axis, s.gauge));
  const Eigen::Vector3d p_in_left = left_from_cloud * p_in_cloud;
  Eigen::Vector2d uv;
  EXPECT_TRUE(BrownConradyModel::Project(left.params.data(), p_in_left.data(),
                                         uv.data()));
  return uv;
}

TEST(LeftPixelOfReturn, ValueAndJacobianMatchTheModelAndCentralDifferences) {
  const ReturnSetup s = MakeReturnSetup();
  Eigen::Vector2d uv;
  PixelJacobian j;
  ASSERT_TRUE(LeftPixelOfReturn(s.point, s.left, s.axis, s.gauge,
                                s.left_from_cloud, &uv, &j));
  const Eigen::Vector2d direct = PixelMoved(s, 0, 0.0);
  EXPECT_NEAR((uv - direct).norm(), 0.0, kValueTolerancePx);
  for (int c = 0; c < kPixelJacobianColumns; ++c) {
    const Eigen::Vector2d numeric =
        (PixelMoved(s, c, kStep) - PixelMoved(s, c, -kStep)) / (2 * kStep);
    for (int r = 0; r < 2; ++r) {
      EXPECT_NEAR(j(r, c), numeric[r],
                  kJacobianTolerance * std::max(1.0, std::abs(numeric[r])))
          << "column " << c << " row " << r;
    }
  }
  // Every column moves the pixel (k3 and the axis block too, at this point).
  for (int c = 0; c < kPixelJacobianColumns; ++c)
    EXPECT_GT(j.col(c).norm(), 0.0) << c;
}

TEST(LeftPixelOfReturn, BehindTheCameraIsRefused) {
  ReturnSetup s = MakeReturnSetup();
  s.left_from_cloud.translation.z() -= 10.0;
  Eigen::Vector2d uv;
  PixelJacobian j;
  EXPECT_FALSE(LeftPixelOfReturn(s.point, s.left, s.axis, s.gauge,
                                 s.left_from_cloud, &uv, &j));
}

class PerturbationSpecTest : public SpecFileTest {
 protected:
  void Load(const std::string& path) override {
    LoadPerturbationSweepSpec(path);
  }
};

constexpr const char* kHead =
    "kind: perturbation\ndataset: ../out/demo/dataset\ncalibration: "
    "../out/demo/calib\n";

TEST_F(PerturbationSpecTest, GoodSpecIsRead) {
  const std::string path = Write(
      std::string(kHead) +
      "parameters:\n  - {name: extrinsic.yaw, range: [-1, 1], steps: 41}\n"
      "  - {name: stereo.left_fx, range_sigmas: [-3, 3]}\n"
      "  - {name: axis.offset_x, range: [-2, 2], steps: 5}\n"
      "joint_draws: 20\nfixed_points: 500\nseed: 7\n");
  EXPECT_EQ(SweepSpecKind(path), "perturbation");
  const PerturbationSweepSpec s = LoadPerturbationSweepSpec(path);
  ASSERT_EQ(s.parameters.size(), 3u);
  EXPECT_EQ(s.parameters[0].file, "extrinsic");
  EXPECT_EQ(s.parameters[0].coordinate, "left_from_cloud_ry");  // yaw
  EXPECT_EQ(s.parameters[0].steps, 41);
  EXPECT_EQ(s.parameters[0].lo, -1.0);
  EXPECT_FALSE(s.parameters[0].in_sigmas);
  EXPECT_EQ(s.parameters[1].coordinate, "left_fx");
  EXPECT_TRUE(s.parameters[1].in_sigmas);
  EXPECT_EQ(s.parameters[1].steps, 21);  // the default
  EXPECT_EQ(s.parameters[2].file, "axis");
  EXPECT_EQ(s.joint_draws, 20);
  EXPECT_EQ(s.fixed_points, 500);
  EXPECT_EQ(s.rmse_points, 20000);
  EXPECT_EQ(s.seed, 7u);
  EXPECT_EQ(fs::path(s.dataset), dir_ / "../out/demo/dataset");
}

TEST_F(PerturbationSpecTest, BadSpecsNameTheFileTheKeyAndWhatWasExpected) {
  struct Case {
    std::string body, key, expected;
  };
  const std::vector<Case> cases = {
      {"parameters:\n  - {name: extrinsic.yawn, range: [-1, 1]}\n",
       "parameters[0].name", "one of stereo."},
      {"parameters:\n  - {name: stereo.left_fz, range: [-1, 1]}\n",
       "parameters[0].name", "one of stereo."},
      {"parameters:\n  - {name: axis.offset_y, range: [-1, 1]}\n",
       "parameters[0].name", "axis.{tilt_x,tilt_z,offset_x,offset_z}"},
      {"parameters: []\n", "parameters", "at least one parameter"},
      {"parameters:\n  - {name: extrinsic.yaw, range: [1, -1]}\n",
       "parameters[0].range", "lo < hi"},
      {"parameters:\n  - {name: extrinsic.yaw, range: [-1, 1], steps: 2}\n",
       "parameters[0].steps", "an integer in [3, 2001]"},
      {"parameters:\n  - {name: extrinsic.yaw, range: [-1, 1], "
       "range_sigmas: [-1, 1]}\n",
       "parameters[0]", "exactly one of range and range_sigmas"},
      {"parameters:\n  - {name: extrinsic.yaw}\n", "parameters[0]",
       "exactly one of range and range_sigmas"},
      {"parameters:\n  - {name: extrinsic.yaw, range: [-1, 1]}\n"
       "  - {name: extrinsic.ry, range: [-2, 2]}\n",
       "parameters[1].name", "not already in the list"},
      {"parameters:\n  - {name: extrinsic.yaw, range: [-1, 1], size: 3}\n",
       "parameters[0].size", "one of"},
      {"parameters:\n  - {name: extrinsic.yaw, range: [-1, 1]}\n"
       "rmse_points: 5\n",
       "rmse_points", "an integer in [100, 10000000]"},
  };
  for (const Case& c : cases) {
    ExpectRefusal(std::string(kHead) + c.body, c.key, c.expected);
  }
  const std::string no_dataset =
      Refusal("kind: perturbation\ncalibration: c\nparameters: []\n");
  EXPECT_NE(no_dataset.find("'dataset'"), std::string::npos) << no_dataset;
  const std::string kind = Refusal("kind: sensitivity\n");
  EXPECT_NE(kind.find("'kind'"), std::string::npos) << kind;
}

}  // namespace
}  // namespace mmcal
