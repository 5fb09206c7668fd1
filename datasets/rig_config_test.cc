// Tests of the rig file: configs/rig_paper.yaml loads and equals the
// paper's rig (PaperStereoRig, the URG-04LX, the MX-28T, a plausible mount),
// a save/load round trip is exact, and every bad field is an InputError that
// names the file, the key path and what was expected.
#include "datasets/rig_config.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "datasets/synthetic_boards.h"

namespace mmcal {
namespace {

using ::testing::HasSubstr;

const std::string kRigPath =
    std::string(MMCAL_SOURCE_DIR) + "/configs/rig_paper.yaml";
// The same rig with the clean camera: no camera_realism or board_print
// block, the base the edits below add to.
const std::string kCleanRigPath =
    std::string(MMCAL_SOURCE_DIR) + "/configs/rig_paper_clean.yaml";

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in),
                     std::istreambuf_iterator<char>());
}

void ExpectSameCamera(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  for (int i = 0; i < BrownConradyModel::kNumParams; ++i) {
    EXPECT_DOUBLE_EQ(a.params[i], b.params[i]) << "parameter " << i;
  }
}

void ExpectSamePose(const Rigid3d& a, const Rigid3d& b, double tol) {
  EXPECT_LT(RotationAngleBetween(a.rotation, b.rotation), tol);
  EXPECT_LT((a.translation - b.translation).norm(), tol);
}

TEST(RigConfig, PaperRigLoads) {
  const RigConfig rig = LoadRig(kRigPath);
  const StereoRig paper = PaperStereoRig();
  ExpectSameCamera(rig.stereo.left, paper.left);
  ExpectSameCamera(rig.stereo.right, paper.right);
  ExpectSamePose(rig.stereo.right_from_left, paper.right_from_left, 1e-12);
  EXPECT_TRUE(CheckMonotonicity(rig.stereo.left).monotonic_over_image);
  EXPECT_TRUE(CheckMonotonicity(rig.stereo.right).monotonic_over_image);

  // URG-04LX: 683 beams 0.3515625 deg apart, symmetric about x.
  EXPECT_EQ(rig.lidar.num_beams, 683);
  EXPECT_NEAR(rig.lidar.angle_increment_rad * 180 / M_PI, 0.3515625, 1e-12);
  EXPECT_NEAR(rig.lidar.BeamAngle(341), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(rig.lidar.range_min_m, 0.02);
  EXPECT_DOUBLE_EQ(rig.lidar.range_max_m, 5.6);
  EXPECT_DOUBLE_EQ(rig.lidar.scan_time_s, 0.1);
  EXPECT_EQ(rig.servo.counts_per_turn, 4096);

  // The scanner's mount: ~12 mm off the servo axis (y), tilts 0.5-1.5 deg,
  // the gauge components (rotation about y, offset along y) zero.
  const Eigen::Vector3d t = rig.servo_from_lidar.translation;
  EXPECT_NEAR(std::hypot(t.x(), t.z()), 0.012, 0.001);
  EXPECT_EQ(t.y(), 0.0);
  const Eigen::Vector3d r =
      QuaternionToRotationVector(rig.servo_from_lidar.rotation);
  EXPECT_EQ(r.y(), 0.0);
  for (double tilt : {r.x(), r.z()}) {
    EXPECT_GE(std::abs(tilt) * 180 / M_PI, 0.5);
    EXPECT_LE(std::abs(tilt) * 180 / M_PI, 1.5);
  }

  // The left camera looks along cloud +x (the scanner's servo-0 forward),
  // its x is cloud -y, its y cloud -z (cloud z up), within half a degree,
  // and it sits ~10 cm above the axis.
  const Eigen::Matrix3d left_from_cloud =
      rig.left_from_cloud.rotation.toRotationMatrix();
  EXPECT_GT(left_from_cloud.row(2).dot(Eigen::Vector3d::UnitX()),
            std::cos(0.5 * M_PI / 180));
  EXPECT_GT(left_from_cloud.row(0).dot(-Eigen::Vector3d::UnitY()),
            std::cos(0.5 * M_PI / 180));
  const Eigen::Vector3d left_in_cloud =
      Inverse(rig.left_from_cloud).translation;
  EXPECT_NEAR(left_in_cloud.z(), 0.10, 1e-9);
  EXPECT_NEAR(left_in_cloud.y(), 0.06, 1e-9);
  // The stereo pair straddles the servo: the right camera at y = -0.06.
  const Eigen::Vector3d right_in_cloud =
      Inverse(rig.RightFromCloud()).translation;
  EXPECT_NEAR(right_in_cloud.y(), -0.06, 0.005);
}

class RigFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ =
        std::filesystem::temp_directory_path() /
        ("mmcal_rig_test_" + std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::create_directories(dir_);
    paper_ = ReadText(kCleanRigPath);
    ASSERT_FALSE(paper_.empty());
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string Write(const std::string& text) {
    const std::string path = (dir_ / "rig.yaml").string();
    std::ofstream(path) << text;
    return path;
  }

  // rig_paper_clean.yaml with the first match of `pattern` replaced.
  std::string Edited(const std::string& pattern, const std::string& with) {
    const std::string out =
        std::regex_replace(paper_, std::regex(pattern), with,
                           std::regex_constants::format_first_only);
    EXPECT_NE(out, paper_) << "pattern not found: " << pattern;
    return out;
  }

  // The InputError for `text`; checks it names the file and the key path.
  std::string ErrorFor(const std::string& text, const std::string& key) {
    const std::string path = Write(text);
    try {
      LoadRig(path);
    } catch (const InputError& e) {
      const std::string message = e.what();
      EXPECT_THAT(message, HasSubstr(path));
      EXPECT_THAT(message, HasSubstr("'" + key + "'"));
      return message;
    }
    ADD_FAILURE() << "no InputError for key " << key;
    return "";
  }

  std::filesystem::path dir_;
  std::string paper_;
};

TEST_F(RigFileTest, SaveThenLoadRoundTrips) {
  const RigConfig rig = LoadRig(kRigPath);
  const std::string path = (dir_ / "saved.yaml").string();
  SaveRig(rig, path);
  const RigConfig back = LoadRig(path);
  ExpectSameCamera(back.stereo.left, rig.stereo.left);
  ExpectSameCamera(back.stereo.right, rig.stereo.right);
  ExpectSamePose(back.stereo.right_from_left, rig.stereo.right_from_left,
                 1e-15);
  ExpectSamePose(back.servo_from_lidar, rig.servo_from_lidar, 1e-15);
  ExpectSamePose(back.left_from_cloud, rig.left_from_cloud, 1e-15);
  EXPECT_EQ(back.lidar.num_beams, rig.lidar.num_beams);
  EXPECT_EQ(back.lidar.angle_min_rad, rig.lidar.angle_min_rad);
  EXPECT_EQ(back.lidar.angle_increment_rad, rig.lidar.angle_increment_rad);
  EXPECT_EQ(back.servo.counts_per_turn, rig.servo.counts_per_turn);
}

TEST_F(RigFileTest, MissingField) {
  ErrorFor(Edited(R"(\n    fy: 749.4)", ""), "stereo.left.fy");
  ErrorFor(Edited(R"(\nleft_from_cloud:)", "\nleft_from_clouds:"),
           "left_from_clouds");
  const std::string missing =
      ErrorFor(Edited(R"(\n  num_beams: 683)", ""), "lidar.num_beams");
  EXPECT_THAT(missing, HasSubstr("missing"));
  EXPECT_THAT(missing, HasSubstr("line"));
  ErrorFor(Edited(R"(\n  counts_per_turn: 4096)", ""), "servo.counts_per_turn");
}

TEST_F(RigFileTest, WrongTypeOrRange) {
  const std::string m =
      ErrorFor(Edited(R"(fx: 755.7)", "fx: big"), "stereo.left.fx");
  EXPECT_THAT(m, HasSubstr("expected a positive focal length"));
  EXPECT_THAT(m, HasSubstr("'big'"));
  EXPECT_THAT(m, HasSubstr("line 20"));  // fx of rig_paper_clean.yaml
  ErrorFor(Edited(R"(num_beams: 683)", "num_beams: 683.5"), "lidar.num_beams");
  ErrorFor(Edited(R"(range_min_m: 0.02)", "range_min_m: -1"),
           "lidar.range_min_m");
  ErrorFor(Edited(R"(range_max_m: 5.6)", "range_max_m: 0.01"),
           "lidar.range_max_m");
  ErrorFor(Edited(R"(image_width: 1280)", "image_width: 0"),
           "stereo.left.image_width");
  ErrorFor(Edited(R"(distortion: \[-0.25, 0.05)", "distortion: [-0.25"),
           "stereo.left.distortion");
  // A translation in millimetres.
  ErrorFor(Edited(R"(translation_m: \[0.0095, 0.0, -0.0073\])",
                  "translation_m: [9.5, 0.0, -7.3]"),
           "servo.servo_from_lidar.translation_m");
  // A rotation matrix that is not one.
  ErrorFor(Edited(R"(- \[-0.005993939031)", "- [0.5"),
           "left_from_cloud.rotation_matrix");
}

TEST_F(RigFileTest, UnknownKey) {
  const std::string m = ErrorFor(
      Edited(R"(scan_time_s: 0.1)", "scan_time_s: 0.1\n  scan_tme_s: 0.1"),
      "lidar.scan_tme_s");
  EXPECT_THAT(m, HasSubstr("unknown field"));
  // Two rotation forms for one pose.
  ErrorFor(Edited(R"(    rotation_vector_rad: \[0.0079)",
                  "    yaw_deg: 1\n    rotation_vector_rad: [0.0079"),
           "stereo.right_from_left.yaw_deg");
}

// The camera_realism and board_print blocks (camera_realism.h) appended
// to the paper's rig.
const char kRealismBlocks[] = R"(
camera_realism:
  lens_blur: {sigma_centre_px: 0.6, sigma_corner_px: 1.1}
  defocus: {focus_distance_m: 1.2, f_number: 2.4, pixel_pitch_um: 3.75}
  sensor: {model: photon, full_well_e: 10000, gain_dn_per_e: 0.05,
           read_noise_e: 4}
  vignetting: {model: polynomial, coefficients: [-0.3, 0.05]}
  tone: {gamma: 2.2}
  jpeg: {quality: 85}
board_print: {warp_x_m: 0.001, warp_y_m: 0.0015, scale_error: -0.002}
)";

TEST_F(RigFileTest, RealismBlocksReadAndRoundTrip) {
  // Without the blocks: every effect off, and a save writes neither.
  const RigConfig paper = LoadRig(kCleanRigPath);
  EXPECT_TRUE(paper.camera_realism.IsDefault());
  EXPECT_TRUE(paper.board_print.IsDefault());
  const std::string saved = (dir_ / "saved.yaml").string();
  SaveRig(paper, saved);
  EXPECT_THAT(ReadText(saved), ::testing::Not(HasSubstr("camera_realism")));
  EXPECT_THAT(ReadText(saved), ::testing::Not(HasSubstr("board_print")));

  const RigConfig rig = LoadRig(Write(paper_ + kRealismBlocks));
  const CameraRealism& r = rig.camera_realism;
  EXPECT_EQ(r.blur_sigma_centre_px, 0.6);
  EXPECT_EQ(r.blur_sigma_corner_px, 1.1);
  EXPECT_TRUE(r.defocus);  // the block's presence switches it on
  EXPECT_EQ(r.focus_distance_m, 1.2);
  EXPECT_EQ(r.f_number, 2.4);
  EXPECT_EQ(r.pixel_pitch_um, 3.75);
  EXPECT_EQ(r.sensor_noise, SensorNoiseModel::kPhoton);
  EXPECT_EQ(r.full_well_e, 10000);
  EXPECT_EQ(r.gain_dn_per_e, 0.05);
  EXPECT_EQ(r.read_noise_e, 4);
  EXPECT_EQ(r.vignetting, VignettingModel::kPolynomial);
  EXPECT_EQ(r.vignetting_coefficients, (std::array<double, 3>{-0.3, 0.05, 0}));
  EXPECT_EQ(r.gamma, 2.2);
  EXPECT_EQ(r.jpeg_quality, 85);
  EXPECT_EQ(rig.board_print.warp_x_m, 0.001);
  EXPECT_EQ(rig.board_print.warp_y_m, 0.0015);
  EXPECT_EQ(rig.board_print.scale_error, -0.002);

  SaveRig(rig, saved);
  const RigConfig back = LoadRig(saved);
  EXPECT_EQ(back.camera_realism.blur_sigma_corner_px, r.blur_sigma_corner_px);
  EXPECT_EQ(back.camera_realism.defocus, r.defocus);
  EXPECT_EQ(back.camera_realism.gain_dn_per_e, r.gain_dn_per_e);
  EXPECT_EQ(back.camera_realism.vignetting_coefficients,
            r.vignetting_coefficients);
  EXPECT_EQ(back.camera_realism.jpeg_quality, r.jpeg_quality);
  EXPECT_EQ(back.board_print.scale_error, rig.board_print.scale_error);
  EXPECT_TRUE(back.camera_realism.Active());
}

// The default rig (configs/rig_paper.yaml) is the clean rig
// (configs/rig_paper_clean.yaml) with the camera realism and the print on:
// the same sensors and calibrations.
TEST(RigConfig, DefaultRigIsTheCleanRigWithTheRealismOn) {
  const RigConfig realistic = LoadRig(kRigPath);
  const RigConfig clean = LoadRig(kCleanRigPath);
  ExpectSameCamera(realistic.stereo.left, clean.stereo.left);
  ExpectSameCamera(realistic.stereo.right, clean.stereo.right);
  ExpectSamePose(realistic.left_from_cloud, clean.left_from_cloud, 1e-15);
  ExpectSamePose(realistic.servo_from_lidar, clean.servo_from_lidar, 1e-15);
  EXPECT_FALSE(clean.camera_realism.Active());
  EXPECT_TRUE(clean.board_print.IsDefault());
  EXPECT_TRUE(realistic.camera_realism.Active());
  EXPECT_EQ(realistic.camera_realism.pixel_pitch_um, 3.75);  // datasheet
  EXPECT_EQ(realistic.camera_realism.full_well_e, 24500);
  EXPECT_EQ(realistic.board_print.warp_x_m + realistic.board_print.warp_y_m,
            0.0015);
  EXPECT_EQ(realistic.board_print.flex_sigma_m, 0.0006);
  EXPECT_EQ(realistic.board_print.position_jitter_m, 0.00005);
}

TEST_F(RigFileTest, RealismFieldsOutOfRange) {
  const auto with = [&](const std::string& from, const std::string& to) {
    const std::string blocks =
        std::regex_replace(std::string(kRealismBlocks), std::regex(from), to,
                           std::regex_constants::format_first_only);
    EXPECT_NE(blocks, kRealismBlocks) << from;
    return paper_ + blocks;
  };
  const std::string m =
      ErrorFor(with("sigma_centre_px: 0.6", "sigma_centre_px: 9"),
               "camera_realism.lens_blur.sigma_centre_px");
  EXPECT_THAT(m, HasSubstr("[0, 8]"));
  ErrorFor(with("f_number: 2.4", "f_number: 0"),
           "camera_realism.defocus.f_number");
  ErrorFor(with("focus_distance_m: 1.2", "focus_distance_m: -1"),
           "camera_realism.defocus.focus_distance_m");
  ErrorFor(with("model: photon", "model: poisson"),
           "camera_realism.sensor.model");
  ErrorFor(with("gain_dn_per_e: 0.05", "gain_dn_per_e: 0"),
           "camera_realism.sensor.gain_dn_per_e");
  ErrorFor(with("read_noise_e: 4", "read_noise_e: -4"),
           "camera_realism.sensor.read_noise_e");
  ErrorFor(with("coefficients: \\[-0.3, 0.05\\]", "coefficients: [-1.5]"),
           "camera_realism.vignetting.coefficients");
  ErrorFor(with("model: polynomial", "model: cos3"),
           "camera_realism.vignetting.model");
  ErrorFor(with("gamma: 2.2", "gamma: 0"), "camera_realism.tone.gamma");
  ErrorFor(with("quality: 85", "quality: 101"), "camera_realism.jpeg.quality");
  // A sag in millimetres.
  ErrorFor(with("warp_x_m: 0.001", "warp_x_m: 3"), "board_print.warp_x_m");
  ErrorFor(with("scale_error: -0.002", "scale_error: 0.5"),
           "board_print.scale_error");
  ErrorFor(with("jpeg:", "jpg:"), "camera_realism.jpg");
}

TEST_F(RigFileTest, PaperLensIsRejected) {
  // The paper's own k1, k2 fold back inside the image (docs/method.md).
  const std::string m = ErrorFor(Edited(R"(distortion: \[-0.25, 0.05)",
                                        "distortion: [-0.4739, "
                                        "0.0894"),
                                 "stereo.left.distortion");
  EXPECT_THAT(m, HasSubstr("invertible over the whole image"));
}

TEST(RigConfig, SensorCentres) {
  const RigConfig rig = LoadRig(kRigPath);
  const Rigid3d world_from_cloud = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0, 0, 0.3), Eigen::Vector3d(1, 2, 1));
  const std::vector<SensorCentre> centres =
      SensorCentresInWorld(rig, world_from_cloud);
  ASSERT_EQ(centres.size(), 11u);
  EXPECT_EQ(centres[0].name, "left camera");
  // Left and right camera 120 mm apart; the scanner 12 mm from the axis.
  EXPECT_NEAR((centres[0].p_in_world - centres[1].p_in_world).norm(), 0.12,
              0.001);
  for (size_t i = 3; i < centres.size(); ++i) {
    const Eigen::Vector3d p_in_cloud =
        Inverse(world_from_cloud) * centres[i].p_in_world;
    EXPECT_NEAR(std::hypot(p_in_cloud.x(), p_in_cloud.z()), 0.012, 0.001);
  }
}

}  // namespace
}  // namespace mmcal
