// The ROS forms of a calibrated rig (calib/io/ros_export.h), read back the
// way ROS reads them: the script is run with stand-ins for `rosrun` and
// `ros2` that record their arguments, which are parsed as tf2_ros's
// static_transform_publisher parses them (ROS 1: x y z qx qy qz qw frame_id
// child_frame_id; ROS 2: --x .. --child-frame-id ..), and the URDF is parsed
// by a minimal reader of <link>, <joint>, <origin xyz rpy> and <axis>, with
// this file's own rpy -> rotation. The transforms so read are composed
// through their trees and compared with the calibration's to 1e-9.
#include "calib/io/ros_export.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/core/rigid.h"
#include "calib/lidar/lidar_model.h"

#include <sys/wait.h>

namespace mmcal {
namespace {

namespace fs = std::filesystem;

constexpr double kTolerance = 1e-9;  // metres, and per rotation entry
constexpr double kHalfPi = 1.5707963267948966;

// ---- This file's own conventions (not the library's) -------------------

Eigen::Matrix3d Rx(double a) {
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return r;
}
Eigen::Matrix3d Ry(double a) {
  Eigen::Matrix3d r;
  r << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return r;
}
Eigen::Matrix3d Rz(double a) {
  Eigen::Matrix3d r;
  r << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return r;
}
// URDF's rpy: fixed axes, roll about x, then pitch about y, then yaw about z.
Eigen::Matrix3d RotationOfRpy(const Eigen::Vector3d& rpy) {
  return Rz(rpy.z()) * Ry(rpy.y()) * Rx(rpy.x());
}

Rigid3d FromMatrix(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(r), t);
}

// A number as the whole of `text` (strtod, as atof and std::stod read it).
double Number(const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  EXPECT_TRUE(!text.empty() && *end == '\0')
      << "not a number: '" << text << "'";
  return v;
}

std::vector<double> Numbers(const std::string& text) {
  std::istringstream in(text);
  std::vector<double> out;
  for (std::string word; in >> word;) out.push_back(Number(word));
  return out;
}

void ExpectSame(const Rigid3d& got, const Rigid3d& want,
                const std::string& what) {
  const double rotation =
      (got.rotation.toRotationMatrix() - want.rotation.toRotationMatrix())
          .cwiseAbs()
          .maxCoeff();
  const double translation = (got.translation - want.translation).norm();
  EXPECT_LT(rotation, kTolerance) << what;
  EXPECT_LT(translation, kTolerance) << what;
}

// ---- TF: the arguments as tf2_ros reads them ---------------------------

// A transform of a tree: p_in_parent = parent_from_child * p_in_child.
struct Edge {
  std::string parent, child;
  Rigid3d parent_from_child;
  double qw = 1.0;  // as written (TF only)
};

Rigid3d FromTranslationAndQuaternion(const std::vector<double>& v) {
  const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // w, x, y, z
  EXPECT_NEAR(q.norm(), 1.0, 1e-15);
  return Rigid3d(q, Eigen::Vector3d(v[0], v[1], v[2]));
}

// ROS 1, tf2_ros's static_transform_publisher with argc == 10
// (docs/conventions.md, "ROS: tf2 and URDF"): argv[1..7] = x y z qx qy qz
// qw, argv[8] frame_id, argv[9] child_frame_id. `args` follow `rosrun`.
Edge ParseRos1(const std::vector<std::string>& args) {
  EXPECT_EQ(args.size(), 11u);
  if (args.size() != 11u) return {};
  EXPECT_EQ(args[0], "tf2_ros");
  EXPECT_EQ(args[1], "static_transform_publisher");
  std::vector<double> v;
  for (int i = 2; i < 9; ++i) v.push_back(Number(args[i]));
  return {args[9], args[10], FromTranslationAndQuaternion(v), v[6]};
}

// ROS 2 (Humble and later): each value follows its flag, in any order, and
// nothing else is given.
Edge ParseRos2(const std::vector<std::string>& args) {
  EXPECT_GE(args.size(), 3u);
  if (args.size() < 3u) return {};
  EXPECT_EQ(args[0], "run");
  EXPECT_EQ(args[1], "tf2_ros");
  EXPECT_EQ(args[2], "static_transform_publisher");
  std::map<std::string, std::string> flags;
  for (size_t i = 3; i + 1 < args.size(); i += 2) {
    EXPECT_TRUE(flags.emplace(args[i], args[i + 1]).second) << args[i];
  }
  EXPECT_EQ((args.size() - 3) % 2, 0u) << "a flag without its value";
  const std::vector<std::string> numeric = {"--x",  "--y",  "--z", "--qx",
                                            "--qy", "--qz", "--qw"};
  EXPECT_EQ(flags.size(), numeric.size() + 2);
  std::vector<double> v;
  for (const std::string& flag : numeric) {
    EXPECT_EQ(flags.count(flag), 1u) << flag;
    v.push_back(Number(flags[flag]));
  }
  return {flags["--frame-id"], flags["--child-frame-id"],
          FromTranslationAndQuaternion(v), v[6]};
}

// The pose of `frame` in the tree's root: its parents' transforms composed.
Rigid3d PoseInRoot(const std::vector<Edge>& edges, const std::string& frame,
                   std::string* root) {
  Rigid3d root_from_frame;
  std::string at = frame;
  for (int depth = 0; depth < 100; ++depth) {
    const Edge* up = nullptr;
    for (const Edge& e : edges) {
      if (e.child == at) {
        EXPECT_EQ(up, nullptr) << at << " has two parents";
        up = &e;
      }
    }
    if (up == nullptr) break;
    root_from_frame = up->parent_from_child * root_from_frame;
    at = up->parent;
  }
  *root = at;
  return root_from_frame;
}

// b_from_a through the tree (both in one tree).
Rigid3d Between(const std::vector<Edge>& edges, const std::string& b,
                const std::string& a) {
  std::string root_a, root_b;
  const Rigid3d root_from_a = PoseInRoot(edges, a, &root_a);
  const Rigid3d root_from_b = PoseInRoot(edges, b, &root_b);
  EXPECT_EQ(root_a, root_b) << a << " and " << b << " in one tree";
  return Inverse(root_from_b) * root_from_a;
}

// The files of a scratch folder.
class RosExportTest : public ::testing::Test {
 public:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("mmcal_ros_export_" + std::string(info->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "bin");
    fs::create_directories(dir_ / "log");
    // Stand-ins for rosrun and ros2: each records its arguments, one a line,
    // in a file of its own (the publishers run in parallel).
    for (const char* program : {"rosrun", "ros2"}) {
      const fs::path path = dir_ / "bin" / program;
      std::ofstream(path) << "#!/bin/sh\nprintf '%s\\n' \"" << program
                          << "\" \"$@\" > \"$FAKE_LOG_DIR/$$\"\n";
      fs::permissions(path, fs::perms::owner_all);
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs `script` as a user would (sh FILE) with ROS_VERSION and
  // SERVO_AT_ZERO set, and returns the publishers' transforms and the exit
  // code.
  std::vector<Edge> RunScript(const std::string& script,
                              const std::string& ros_version,
                              bool servo_at_zero, int* exit_code) {
    fs::remove_all(dir_ / "log");
    fs::create_directories(dir_ / "log");
    const fs::path file = dir_ / "static_transforms.sh";
    std::ofstream(file) << script;
    const std::string command =
        "cd '" + dir_.string() + "' && env -i PATH='" +
        (dir_ / "bin").string() + ":/usr/bin:/bin' FAKE_LOG_DIR='" +
        (dir_ / "log").string() + "'" +
        (ros_version.empty() ? "" : " ROS_VERSION=" + ros_version) +
        (servo_at_zero ? " SERVO_AT_ZERO=1" : "") +
        " sh static_transforms.sh > out.txt 2>&1";
    const int status = std::system(command.c_str());
    *exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    std::vector<Edge> edges;
    for (const auto& entry : fs::directory_iterator(dir_ / "log")) {
      std::ifstream in(entry.path());
      std::vector<std::string> args;
      std::string program;
      std::getline(in, program);
      for (std::string line; std::getline(in, line);) args.push_back(line);
      if (program == "rosrun") {
        EXPECT_EQ(ros_version, "1");
        edges.push_back(ParseRos1(args));
      } else {
        EXPECT_EQ(program, "ros2");
        EXPECT_EQ(ros_version, "2");
        edges.push_back(ParseRos2(args));
      }
    }
    return edges;
  }
  std::string Output() const {
    std::ifstream in(dir_ / "out.txt");
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  fs::path dir_;
};

// ---- The URDF, read back ----------------------------------------------

struct UrdfJoint {
  std::string name, type;
  Edge origin;  // parent, child and the <origin>
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
};

struct Urdf {
  std::vector<std::string> links;
  std::vector<UrdfJoint> joints;
};

std::string Capture(const std::string& text, const std::string& pattern) {
  std::smatch m;
  EXPECT_TRUE(std::regex_search(text, m, std::regex(pattern))) << pattern;
  return m.size() > 1 ? m[1].str() : "";
}

Urdf ParseUrdf(const std::string& text) {
  Urdf urdf;
  const std::regex link("<link name=\"([^\"]+)\"/>");
  for (std::sregex_iterator it(text.begin(), text.end(), link), end; it != end;
       ++it) {
    urdf.links.push_back((*it)[1]);
  }
  const std::regex joint(
      "<joint name=\"([^\"]+)\" type=\"([^\"]+)\">([\\s\\S]*?)</joint>");
  for (std::sregex_iterator it(text.begin(), text.end(), joint), end; it != end;
       ++it) {
    UrdfJoint j;
    j.name = (*it)[1];
    j.type = (*it)[2];
    const std::string body = (*it)[3];
    j.origin.parent = Capture(body, "<parent link=\"([^\"]+)\"/>");
    j.origin.child = Capture(body, "<child link=\"([^\"]+)\"/>");
    const std::vector<double> xyz =
        Numbers(Capture(body, "<origin xyz=\"([^\"]+)\""));
    const std::vector<double> rpy = Numbers(Capture(body, "rpy=\"([^\"]+)\""));
    EXPECT_EQ(xyz.size(), 3u);
    EXPECT_EQ(rpy.size(), 3u);
    if (xyz.size() != 3u || rpy.size() != 3u) continue;
    j.origin.parent_from_child =
        FromMatrix(RotationOfRpy(Eigen::Vector3d(rpy[0], rpy[1], rpy[2])),
                   Eigen::Vector3d(xyz[0], xyz[1], xyz[2]));
    if (body.find("<axis") != std::string::npos) {
      const std::vector<double> a =
          Numbers(Capture(body, "<axis xyz=\"([^\"]+)\"/>"));
      EXPECT_EQ(a.size(), 3u);
      if (a.size() == 3u) j.axis = Eigen::Vector3d(a[0], a[1], a[2]);
    }
    urdf.joints.push_back(j);
  }
  return urdf;
}

// The URDF's tree at the given joint positions (rad): a revolute joint's
// child is turned about its axis by the position after the origin.
std::vector<Edge> UrdfTree(const Urdf& urdf,
                           const std::map<std::string, double>& positions) {
  std::vector<Edge> edges;
  for (const UrdfJoint& j : urdf.joints) {
    Edge e = j.origin;
    if (j.type == "revolute") {
      EXPECT_EQ(positions.count(j.name), 1u) << j.name;
      const double q = positions.count(j.name) ? positions.at(j.name) : 0.0;
      e.parent_from_child =
          e.parent_from_child *
          Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(q, j.axis.normalized())),
                  Eigen::Vector3d::Zero());
    } else {
      EXPECT_EQ(j.type, "fixed") << j.name;
    }
    edges.push_back(e);
  }
  return edges;
}

// ---- Rigs -------------------------------------------------------------

// The paper's rig (configs/rig_paper.yaml): the stereo pair, the scanner's
// mount, and the camera looking along the cloud's x with a mounting error.
RosRigTransforms LabRig() {
  RosRigTransforms rig;
  rig.right_from_left =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.0079, 0.0276, -0.0196),
                             Eigen::Vector3d(-0.119936, -0.0003041, -0.000821));
  rig.servo_from_lidar = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.013962634015954637, 0.0, -0.020943951023931952),
      Eigen::Vector3d(0.0095, 0.0, -0.0073));
  Eigen::Matrix3d left_from_cloud_nominal;
  left_from_cloud_nominal << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const Eigen::Matrix3d mounting_error =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.004, -0.006, 0.003),
                             Eigen::Vector3d::Zero())
          .rotation.toRotationMatrix();
  const Eigen::Matrix3d r = mounting_error * left_from_cloud_nominal;
  rig.left_from_cloud = FromMatrix(r, -r * Eigen::Vector3d(0.03, 0.06, 0.10));
  rig.right_from_left_source = "stereo/stereo.yaml";
  rig.servo_from_lidar_source = "axis.yaml";
  rig.left_from_cloud_source = "extrinsic.yaml";
  return rig;
}

// Rotations at and near pitch = +-90 deg in each exported transform's own
// direction (the URDF writes cloud_from_left, left_from_right,
// servo_from_lidar), and quaternions of negative w.
RosRigTransforms GimbalRig() {
  RosRigTransforms rig;
  const Rigid3d cloud_from_left =
      FromMatrix(Rz(0.3) * Ry(kHalfPi) * Rx(-1.1), {0.03, 0.06, 0.10});
  rig.left_from_cloud = Inverse(cloud_from_left);
  const Rigid3d left_from_right =
      FromMatrix(Rz(-2.9) * Ry(-kHalfPi + 3e-8) * Rx(2.5), {0.12, 0.01, -0.02});
  rig.right_from_left = Inverse(left_from_right);
  rig.servo_from_lidar =
      FromMatrix(Rz(1.0) * Ry(kHalfPi - 1e-12) * Rx(0.2), {0.01, 0.0, -0.007});
  return rig;
}

RosRigTransforms NegativeWRig() {
  RosRigTransforms rig;
  rig.right_from_left = Rigid3d(Eigen::Quaterniond(-0.9, 0.1, -0.3, 0.2),
                                Eigen::Vector3d(-0.12, 0.001, 0.002));
  rig.servo_from_lidar = Rigid3d(Eigen::Quaterniond(-0.99, 0.01, 0.0, -0.02),
                                 Eigen::Vector3d(0.0095, 0.0, -0.0073));
  rig.left_from_cloud = Rigid3d(Eigen::Quaterniond(-0.5, 0.5, -0.5, 0.5),
                                Eigen::Vector3d(0.06, 0.1, -0.03));
  EXPECT_LT(rig.right_from_left->rotation.w(), 0.0);
  EXPECT_LT(Inverse(*rig.right_from_left).rotation.w(), 0.0);
  return rig;
}

// What every tree must give back: the calibration's three transforms, and
// the lidar in the cloud at servo angle 0 (cloud_from_lidar(0) =
// servo_from_lidar, calib/lidar/lidar_model.h).
void ExpectRig(const std::vector<Edge>& edges, const RosRigTransforms& rig,
               const RosExportOptions& o, const std::string& what) {
  ExpectSame(Between(edges, o.left_frame, o.cloud_frame), *rig.left_from_cloud,
             what + ": left_from_cloud");
  ExpectSame(Between(edges, o.right_frame, o.left_frame), *rig.right_from_left,
             what + ": right_from_left");
  ExpectSame(Between(edges, o.servo_frame, o.lidar_frame),
             *rig.servo_from_lidar, what + ": servo_from_lidar");
  ExpectSame(Between(edges, o.cloud_frame, o.lidar_frame),
             CloudFromLidar(0.0, *rig.servo_from_lidar),
             what + ": cloud_from_lidar at servo angle 0");
  ExpectSame(Between(edges, o.right_frame, o.lidar_frame),
             *rig.right_from_left * *rig.left_from_cloud *
                 CloudFromLidar(0.0, *rig.servo_from_lidar),
             what + ": right_from_lidar at servo angle 0");
}

void ExpectTfRoundTrip(RosExportTest* test, const RosRigTransforms& rig,
                       const std::string& what) {
  const RosExportOptions o;
  const std::string script = RosStaticTransformsScript(rig, o);
  for (const std::string version : {"1", "2"}) {
    int code = -1;
    const std::vector<Edge> edges =
        test->RunScript(script, version, /*servo_at_zero=*/true, &code);
    EXPECT_EQ(code, 0) << test->Output();
    ASSERT_EQ(edges.size(), 4u) << test->Output();
    for (const Edge& e : edges) {
      EXPECT_GE(e.qw, 0.0) << e.parent << " -> " << e.child;
    }
    ExpectRig(edges, rig, o, what + ", ROS " + version);
    // Without SERVO_AT_ZERO the servo's turn is left to the URDF's joint.
    const std::vector<Edge> without =
        test->RunScript(script, version, /*servo_at_zero=*/false, &code);
    EXPECT_EQ(code, 0) << test->Output();
    EXPECT_EQ(without.size(), 3u);
  }
}

void ExpectUrdfRoundTrip(const RosRigTransforms& rig, const std::string& what) {
  const RosExportOptions o;
  const Urdf urdf = ParseUrdf(RosRigUrdf(rig, o));
  ASSERT_EQ(urdf.links.size(), 5u);
  ASSERT_EQ(urdf.joints.size(), 4u);
  for (const UrdfJoint& j : urdf.joints) {
    for (const std::string& link : {j.origin.parent, j.origin.child}) {
      EXPECT_NE(std::find(urdf.links.begin(), urdf.links.end(), link),
                urdf.links.end())
          << link;
    }
  }
  ExpectRig(UrdfTree(urdf, {{o.servo_joint, 0.0}}), rig, o,
            what + ", URDF at angle 0");
  // Away from 0 the joint turns the lidar as mmcal's model does.
  for (const double beta : {0.7, -1.3, 3.0}) {
    const std::vector<Edge> edges = UrdfTree(urdf, {{o.servo_joint, beta}});
    ExpectSame(Between(edges, o.cloud_frame, o.lidar_frame),
               CloudFromLidar(beta, *rig.servo_from_lidar),
               what + ": cloud_from_lidar at beta " + std::to_string(beta));
    ExpectSame(
        Between(edges, o.left_frame, o.lidar_frame),
        *rig.left_from_cloud * CloudFromLidar(beta, *rig.servo_from_lidar),
        what + ": left_from_lidar at beta " + std::to_string(beta));
  }
}

TEST_F(RosExportTest, LabRigTfLinesComposeToTheCalibration) {
  ExpectTfRoundTrip(this, LabRig(), "lab rig");
}

TEST_F(RosExportTest, GimbalLockTfLinesComposeToTheCalibration) {
  ExpectTfRoundTrip(this, GimbalRig(), "gimbal rig");
}

TEST_F(RosExportTest, NegativeWTfLinesComposeToTheCalibration) {
  ExpectTfRoundTrip(this, NegativeWRig(), "negative-w rig");
}

TEST(RosExport, UrdfComposesToTheCalibration) {
  ExpectUrdfRoundTrip(LabRig(), "lab rig");
  ExpectUrdfRoundTrip(GimbalRig(), "gimbal rig");
  ExpectUrdfRoundTrip(NegativeWRig(), "negative-w rig");
}

TEST(RosExport, UrdfOfTheLabRigReadsAsWritten) {
  const RosExportOptions o;
  const std::string urdf = RosRigUrdf(LabRig(), o);
  EXPECT_NE(urdf.find("<robot name=\"mmcal_rig\">"), std::string::npos);
  EXPECT_NE(urdf.find("<axis xyz=\"0 -1 0\"/>"), std::string::npos);
  // XML allows no "--" inside a comment.
  for (size_t at = urdf.find("<!--"); at != std::string::npos;
       at = urdf.find("<!--", at + 1)) {
    const size_t end = urdf.find("-->", at + 4);
    ASSERT_NE(end, std::string::npos);
    EXPECT_EQ(urdf.substr(at + 4, end - at - 4).find("--"), std::string::npos)
        << urdf.substr(at, end - at);
  }
  const Urdf parsed = ParseUrdf(urdf);
  // The nominal camera mount is the optical axes' usual rpy (-pi/2, 0,
  // -pi/2) from a body frame of x forward, y left, z up, plus the error.
  const UrdfJoint* left = nullptr;
  for (const UrdfJoint& j : parsed.joints) {
    if (j.origin.child == o.left_frame) left = &j;
  }
  ASSERT_NE(left, nullptr);
  EXPECT_EQ(left->type, "fixed");
  EXPECT_EQ(left->origin.parent, o.cloud_frame);
  const Eigen::Vector3d rpy =
      UrdfRpyFromRotation(left->origin.parent_from_child.rotation.matrix());
  EXPECT_NEAR(rpy.x(), -kHalfPi, 0.02);
  EXPECT_NEAR(rpy.y(), 0.0, 0.02);
  EXPECT_NEAR(rpy.z(), -kHalfPi, 0.02);
}

TEST(RosExport, RpyRoundTripsEverywhereIncludingGimbalLock) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  std::vector<Eigen::Matrix3d> rotations;
  for (int i = 0; i < 2000; ++i) {
    rotations.push_back(Eigen::Quaterniond::UnitRandom().toRotationMatrix());
  }
  for (const double pitch :
       {kHalfPi, -kHalfPi, kHalfPi - 1e-15, kHalfPi - 1e-9, -kHalfPi + 1e-7,
        kHalfPi - 1e-4, -kHalfPi + 1e-12}) {
    for (int i = 0; i < 50; ++i) {
      rotations.push_back(Rz(angle(rng)) * Ry(pitch) * Rx(angle(rng)));
    }
  }
  double worst = 0.0;
  for (const Eigen::Matrix3d& r : rotations) {
    const Eigen::Vector3d rpy = UrdfRpyFromRotation(r);
    EXPECT_LE(std::abs(rpy.y()), kHalfPi + 1e-15);
    const double err = (RotationOfRpy(rpy) - r).cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    EXPECT_LT(
        (RotationFromUrdfRpy(rpy) - RotationOfRpy(rpy)).cwiseAbs().maxCoeff(),
        4e-15);
  }
  EXPECT_LT(worst, 1e-14);
  // The lock itself: yaw 0, roll carries roll - yaw (pitch +90) or roll +
  // yaw (pitch -90).
  const Eigen::Vector3d up = UrdfRpyFromRotation(Ry(kHalfPi));
  EXPECT_NEAR(up.y(), kHalfPi, 1e-15);
  EXPECT_LT((RotationOfRpy(up) - Ry(kHalfPi)).cwiseAbs().maxCoeff(), 1e-15);
}

TEST_F(RosExportTest, ScriptRefusesToGuessTheRosVersion) {
  int code = -1;
  const std::vector<Edge> edges =
      RunScript(RosStaticTransformsScript(LabRig(), {}), "",
                /*servo_at_zero=*/true, &code);
  EXPECT_EQ(code, 1);
  EXPECT_TRUE(edges.empty());
  EXPECT_NE(Output().find("source a ROS 1 or ROS 2 setup first"),
            std::string::npos)
      << Output();
}

TEST_F(RosExportTest, OnlyTheStagesThatSucceeded) {
  RosRigTransforms stereo_only;
  stereo_only.right_from_left = LabRig().right_from_left;
  const auto files = RosExportFiles(stereo_only, "ros");
  ASSERT_EQ(files.size(), 1u);  // no URDF without left_from_cloud
  EXPECT_EQ(files[0].first,
            (fs::path("ros") / "static_transforms.sh").string());
  int code = -1;
  const std::vector<Edge> edges =
      RunScript(files[0].second, "2", /*servo_at_zero=*/false, &code);
  EXPECT_EQ(code, 0) << Output();
  ASSERT_EQ(edges.size(), 1u);
  EXPECT_EQ(edges[0].parent, "left_camera_optical_frame");
  EXPECT_EQ(edges[0].child, "right_camera_optical_frame");
  ExpectSame(Inverse(edges[0].parent_from_child), *stereo_only.right_from_left,
             "right_from_left");

  EXPECT_TRUE(RosExportFiles(RosRigTransforms(), "ros").empty());
  const auto all = RosExportFiles(LabRig(), "ros");
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[1].first, (fs::path("ros") / "rig.urdf").string());

  // The URDF without the servo: the cameras only.
  RosRigTransforms no_servo = LabRig();
  no_servo.servo_from_lidar.reset();
  const Urdf urdf = ParseUrdf(RosRigUrdf(no_servo, {}));
  EXPECT_EQ(urdf.links.size(), 3u);
  EXPECT_EQ(urdf.joints.size(), 2u);
}

TEST_F(RosExportTest, FrameNamesAreParameters) {
  RosExportOptions o;
  o.cloud_frame = "rig/servo_base";
  o.lidar_frame = "hokuyo_link";
  o.left_frame = "mynteye_left_mono_frame";
  o.right_frame = "mynteye_right_mono_frame";
  o.servo_joint = "tilt_joint";
  const RosRigTransforms rig = LabRig();
  int code = -1;
  const std::vector<Edge> edges = RunScript(RosStaticTransformsScript(rig, o),
                                            "1", /*servo_at_zero=*/true, &code);
  EXPECT_EQ(code, 0) << Output();
  ExpectRig(edges, rig, o, "renamed, ROS 1");
  const Urdf urdf = ParseUrdf(RosRigUrdf(rig, o));
  ExpectRig(UrdfTree(urdf, {{"tilt_joint", 0.0}}), rig, o, "renamed, URDF");
}

TEST(RosExport, CheckRefusesNamesThatAreNotOneWord) {
  std::string why;
  EXPECT_TRUE(RosExportOptions().Check(&why)) << why;
  auto refused = [](void (*edit)(RosExportOptions*), const char* part) {
    RosExportOptions o;
    edit(&o);
    std::string why;
    EXPECT_FALSE(o.Check(&why)) << part;
    EXPECT_NE(why.find(part), std::string::npos) << why;
  };
  refused([](RosExportOptions* o) { o->cloud_frame = ""; }, "empty");
  refused([](RosExportOptions* o) { o->left_frame = "left camera"; },
          "character");
  refused([](RosExportOptions* o) { o->lidar_frame = "laser\"/>"; },
          "character");
  refused([](RosExportOptions* o) { o->right_frame = "-x"; }, "starts with");
  refused([](RosExportOptions* o) { o->cloud_frame = "/cloud"; },
          "starts with");
  refused([](RosExportOptions* o) { o->right_frame = o->left_frame; },
          "another frame");
  refused([](RosExportOptions* o) { o->servo_joint = "laser_joint"; },
          "fixed joint");
  refused([](RosExportOptions* o) { o->servo_upper_rad = -4.0; }, "lower");
}

}  // namespace
}  // namespace mmcal
