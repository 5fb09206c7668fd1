// axis.yaml: round trip of a hand-made result, one rejected file per check
// of the reader, and the printed report's content.
#include "solvers/axis_report.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
namespace fs = std::filesystem;

constexpr double kDeg = M_PI / 180.0;
constexpr double kRoundTripTolerance = 1e-15;

// A usable result with the paper rig's mount, a covariance and two planes.
AxisCalibrationResult HandResult() {
  AxisCalibrationResult r;
  r.params = {0.8 * kDeg, -1.2 * kDeg, 0.0095, -0.0073};
  r.gauge.rotation_y_rad = 0.001;
  r.gauge.translation_y_m = -0.002;
  r.servo_from_lidar = ServoFromLidarFromAxisParams(r.params, r.gauge);
  AxisCalibrationSummary& s = r.summary;
  s.usable = true;
  s.message = "ok";
  s.termination = "CONVERGENCE";
  s.iterations = 17;
  s.rounds = 3;
  s.variance_factor = 1.01;
  s.degrees_of_freedom = 399000;
  s.num_cloud_points = 700000;
  s.num_points_subsampled = 400000;
  s.num_points_used = 399000;
  s.num_points_rejected = 12;
  s.dropped.no_echo = 5;
  s.dropped.low_intensity = 6;
  s.dropped.averaging_rejected = 7;
  CovarianceReport& c = s.covariance;
  c.ok = true;
  c.message = "ok";
  for (int k = 0; k < 4; ++k) {
    c.names.push_back(kAxisParamNames[k]);
    c.units.push_back(kAxisParamUnits[k]);
  }
  c.values =
      Eigen::Vector4d(r.params[0], r.params[1], r.params[2], r.params[3]);
  Eigen::Matrix4d cov = Eigen::Matrix4d::Zero();
  const Eigen::Vector4d sigma(3.5e-5, 5e-5, 1.1e-4, 7e-5);
  cov.diagonal() = sigma.cwiseAbs2();
  cov(2, 1) = cov(1, 2) = 0.6 * sigma(1) * sigma(2);
  c.covariance = cov;
  c.variance_factor = s.variance_factor;
  s.information = (cov / s.variance_factor).inverse();
  s.information_eigenvalues = Eigen::Vector4d(1e5, 2e5, 3e7, 4e8);
  AxisPlaneStatistics p;
  p.plane.normal = Eigen::Vector3d(-M_SQRT1_2, -M_SQRT1_2, 0);
  p.plane.offset_m = 1.4;
  p.num_points = 150000;
  p.rms_before_m = 0.0198;
  p.rms_after_m = 0.0139;
  p.expected_rms_m = 0.01395;
  p.whitened_rms = 0.998;
  s.planes = {p, p};
  s.rms_before_m = 0.0198;
  s.rms_after_m = 0.0139;
  s.expected_rms_m = 0.01395;
  for (int k = 0; k < 4; ++k) {
    s.parameters.push_back({kAxisParamNames[k], kAxisParamUnits[k], r.params[k],
                            sigma(k), false, true});
  }
  return r;
}

class AxisReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("mmcal_axis_report_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  void ExpectRejected(const std::string& name, const std::string& text,
                      const std::vector<std::string>& parts,
                      bool require_usable = true) {
    const std::string path = Write(name, text);
    try {
      ReadAxisCalibrationYaml(path, require_usable);
      ADD_FAILURE() << name << ": read without error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(path)) << name;
      for (const std::string& p : parts)
        EXPECT_THAT(e.what(), HasSubstr(p)) << name;
    }
  }
  fs::path dir_;
};

TEST_F(AxisReportTest, RoundTrip) {
  const AxisCalibrationResult r = HandResult();
  const std::string path = (dir_ / "axis.yaml").string();
  WriteAxisCalibrationYaml(path, r, {"lab.sweep", "paper eq. 2", true});
  const AxisCalibrationFile f = ReadAxisCalibrationYaml(path);
  EXPECT_TRUE(f.usable);
  EXPECT_EQ(f.message, "ok");
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(f.params[k], r.params[k], kRoundTripTolerance);
    EXPECT_NEAR(f.sigmas[k], std::sqrt(r.summary.covariance.covariance(k, k)),
                kRoundTripTolerance);
  }
  EXPECT_NEAR((f.covariance - r.summary.covariance.covariance).norm(), 0.0,
              1e-20);
  EXPECT_NEAR(f.gauge.rotation_y_rad, 0.001, kRoundTripTolerance);
  EXPECT_NEAR(f.gauge.translation_y_m, -0.002, kRoundTripTolerance);
  EXPECT_NEAR(
      (f.servo_from_lidar.translation - r.servo_from_lidar.translation).norm(),
      0.0, kRoundTripTolerance);
  EXPECT_NEAR(RotationAngleBetween(f.servo_from_lidar.rotation,
                                   r.servo_from_lidar.rotation),
              0.0, 1e-12);
  EXPECT_TRUE(f.unobservable.empty());
  // The file reads as a rig-style pose, with the keys a person looks for.
  const std::string text = AxisCalibrationYaml(r, {"lab.sweep", "", true});
  EXPECT_THAT(text, HasSubstr("format: mmcal-axis"));
  EXPECT_THAT(text, HasSubstr("rotation_vector_rad"));
  EXPECT_THAT(text, HasSubstr("translation_m"));
  EXPECT_THAT(text, HasSubstr("averaging_rejected: 7"));
  EXPECT_THAT(text, HasSubstr("rms_before_m"));
}

TEST_F(AxisReportTest, UnusableCalibration) {
  AxisCalibrationResult r = HandResult();
  r.summary.usable = false;
  r.summary.message = "the scene cannot determine offset_x";
  r.summary.unobservable = {"offset_x", "tilt_z"};
  r.summary.covariance.ok = false;
  r.summary.covariance.covariance = Eigen::Matrix4d::Constant(NAN);
  const std::string text = AxisCalibrationYaml(r, {});
  ExpectRejected("unusable.yaml", text,
                 {"usable", "the scene cannot determine offset_x"});
  const AxisCalibrationFile f =
      ReadAxisCalibrationYaml(Write("unusable2.yaml", text), false);
  EXPECT_FALSE(f.usable);
  EXPECT_EQ(f.unobservable, (std::vector<std::string>{"offset_x", "tilt_z"}));
  EXPECT_TRUE(std::isnan(f.sigmas[0]));
  EXPECT_TRUE(std::isnan(f.covariance(0, 0)));
  const std::string report = FormatAxisReport(r);
  EXPECT_THAT(report, HasSubstr("NOT USABLE"));
  EXPECT_THAT(report, HasSubstr("the scene cannot determine: offset_x tilt_z"));
  EXPECT_THAT(report, HasSubstr("UNOBSERVABLE"));
}

TEST_F(AxisReportTest, RejectsBadFiles) {
  const std::string good = AxisCalibrationYaml(HandResult(), {});
  auto replace = [&](const std::string& from, const std::string& to) {
    return std::regex_replace(good, std::regex(from), to,
                              std::regex_constants::format_first_only);
  };
  ExpectRejected("format.yaml", replace("format: mmcal-axis", "format: other"),
                 {"format", "mmcal-axis"});
  ExpectRejected("version.yaml",
                 replace("format_version: 1", "format_version: 2"),
                 {"format_version", "1"});
  ExpectRejected("nopose.yaml",
                 replace("servo_from_lidar:", "servo_from_lidar_x:"),
                 {"servo_from_lidar"});
  ExpectRejected("name.yaml", replace("name: tilt_z", "name: tilt_y"),
                 {"estimated[1].name", "tilt_z"});
  // A value that disagrees with the pose.
  ExpectRejected("value.yaml",
                 replace("value: 0.0094999999999999998", "value: 0.0096"),
                 {"estimated[2].value"});
  ExpectRejected("badvalue.yaml",
                 replace("value: 0.0094999999999999998", "value: big"),
                 {"estimated[2].value"});
  ExpectRejected("missing.yaml", "format: mmcal-axis\n", {"format_version"});
  ExpectRejected("notyaml.yaml", "format: [mmcal", {"YAML"});
  try {
    ReadAxisCalibrationYaml((dir_ / "absent.yaml").string());
    ADD_FAILURE() << "a missing file was read";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("absent.yaml"));
  }
}

TEST(FormatAxisReport, ShowsParametersGaugeAndPlanarity) {
  const std::string report = FormatAxisReport(HandResult());
  EXPECT_THAT(report, HasSubstr("usable (ok)"));
  EXPECT_THAT(report, HasSubstr("tilt_x"));
  EXPECT_THAT(report, HasSubstr("0.8000 +- 0.0020"));  // deg
  EXPECT_THAT(report, HasSubstr("9.5000 +- 0.1100"));  // mm
  EXPECT_THAT(report, HasSubstr("(fixed: gauge)"));
  EXPECT_THAT(report, HasSubstr("tilt_z~offset_x +0.600"));
  EXPECT_THAT(report, HasSubstr("before 19.80 mm"));
  EXPECT_THAT(report, HasSubstr("averaging rejected 7"));
  EXPECT_THAT(report, Not(HasSubstr("UNOBSERVABLE")));
}

}  // namespace
}  // namespace mmcal
