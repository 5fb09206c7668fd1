// The rig's calibrations as tf2_ros command lines and a URDF
// (calib/io/ros_export.h).
#include "calib/io/ros_export.h"

#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>

#include <glog/logging.h>

#include "calib/core/text.h"

namespace mmcal {
namespace {

// The shortest text that reads back as `v`, without a negative zero.
std::string Num(double v) { return RoundTripText(v == 0.0 ? 0.0 : v); }

// `text` on one line, safe inside a shell or an XML comment: line breaks
// become spaces and "--" (which ends no shell comment but is not allowed
// inside an XML comment) becomes "- -".
std::string CommentText(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  for (size_t at = text.find("--"); at != std::string::npos;
       at = text.find("--", at)) {
    text.replace(at, 2, "- -");
  }
  return text;
}

// " (source)" or "".
std::string FromSource(const std::string& source) {
  return source.empty() ? "" : " (" + CommentText(source) + ")";
}

// The quaternion of `t` with qw >= 0 (q and -q are one rotation).
Eigen::Quaterniond CanonicalRotation(const Rigid3d& t) {
  Eigen::Quaterniond q = t.rotation.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  return q;
}

bool IsNameCharacter(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
         (c >= '0' && c <= '9') || c == '_' || c == '/' || c == '.' || c == '-';
}

// Why `name` cannot be a frame or joint name, or "".
std::string NameProblem(const std::string& name) {
  if (name.empty()) return "is empty";
  if (name[0] == '-' || name[0] == '.' || name[0] == '/') {
    return "starts with '" + std::string(1, name[0]) + "'";
  }
  for (char c : name) {
    if (!IsNameCharacter(c)) {
      return "holds a character other than letters, digits and _ / . -";
    }
  }
  return "";
}

// "x y z" of a vector.
std::string Triple(const Eigen::Vector3d& v) {
  return Num(v.x()) + " " + Num(v.y()) + " " + Num(v.z());
}

// The <origin> element of parent_from_child.
std::string UrdfOrigin(const Rigid3d& parent_from_child) {
  const Eigen::Vector3d rpy =
      UrdfRpyFromRotation(parent_from_child.rotation.toRotationMatrix());
  return "<origin xyz=\"" + Triple(parent_from_child.translation) +
         "\" rpy=\"" + Triple(rpy) + "\"/>";
}

// A fixed joint named after its child.
void AppendFixedJoint(const RosStaticTransform& t, std::ostringstream* s) {
  *s << "  <!-- " << CommentText(t.what) << " -->\n"
     << "  <joint name=\"" << t.child << "_joint\" type=\"fixed\">\n"
     << "    <parent link=\"" << t.parent << "\"/>\n"
     << "    <child link=\"" << t.child << "\"/>\n"
     << "    " << UrdfOrigin(t.parent_from_child) << "\n"
     << "  </joint>\n";
}

// The servo's revolute joint: the child turns by Rservo(beta) = AngleAxis(
// -beta, y) (calib/lidar/lidar_model.h, ServoRotation), so the axis is -y
// and the joint's position is beta itself.
void AppendServoJoint(const RosExportOptions& o, std::ostringstream* s) {
  *s << "  <!-- The servo's turn. The position is mmcal's servo angle beta "
        "(rad,\n"
     << "       the sweep's zero and sign); " << o.cloud_frame << "_from_"
     << o.servo_frame << " = rotation of -beta about y\n"
     << "       (docs/dataset-format.md, \"Frames of the rotating lidar\"). "
        "The\n"
     << "       effort and velocity limits are placeholders: mmcal does not "
        "know\n"
     << "       the servo's dynamics. -->\n"
     << "  <joint name=\"" << o.servo_joint << "\" type=\"revolute\">\n"
     << "    <parent link=\"" << o.cloud_frame << "\"/>\n"
     << "    <child link=\"" << o.servo_frame << "\"/>\n"
     << "    " << UrdfOrigin(Rigid3d()) << "\n"
     << "    <axis xyz=\"0 -1 0\"/>\n"
     << "    <limit lower=\"" << Num(o.servo_lower_rad) << "\" upper=\""
     << Num(o.servo_upper_rad) << "\" effort=\"0\" velocity=\"0\"/>\n"
     << "  </joint>\n";
}

// The script's lines for one ROS version: each publisher in the
// background, the servo at zero when asked.
void AppendScriptCase(int ros_version,
                      const std::vector<RosStaticTransform>& transforms,
                      const RosStaticTransform& servo_at_zero,
                      std::ostringstream* s) {
  auto command = [&](const RosStaticTransform& t) {
    return ros_version == 1 ? Ros1StaticTransformCommand(t)
                            : Ros2StaticTransformCommand(t);
  };
  *s << "  " << ros_version << ")\n";
  for (const RosStaticTransform& t : transforms) {
    *s << "    " << command(t) << " &\n";
  }
  *s << "    if [ \"$SERVO_AT_ZERO\" = 1 ]; then\n"
     << "      " << command(servo_at_zero) << " &\n"
     << "    fi\n"
     << "    ;;\n";
}

}  // namespace

bool RosExportOptions::Check(std::string* why) const {
  const std::vector<std::pair<const char*, const std::string*>> names = {
      {"cloud_frame", &cloud_frame}, {"servo_frame", &servo_frame},
      {"lidar_frame", &lidar_frame}, {"left_frame", &left_frame},
      {"right_frame", &right_frame}, {"servo_joint", &servo_joint},
      {"robot_name", &robot_name}};
  std::set<std::string> frames;
  for (const auto& [field, name] : names) {
    const std::string problem = NameProblem(*name);
    if (!problem.empty()) {
      *why = std::string(field) + " '" + *name + "' " + problem;
      return false;
    }
  }
  for (size_t i = 0; i < 5; ++i) {
    if (!frames.insert(*names[i].second).second) {
      *why = std::string(names[i].first) + " '" + *names[i].second +
             "' names another frame too";
      return false;
    }
  }
  for (const std::string* frame : {&lidar_frame, &left_frame, &right_frame}) {
    if (servo_joint == *frame + "_joint") {
      *why = "servo_joint '" + servo_joint +
             "' is the name of the fixed joint of frame '" + *frame + "'";
      return false;
    }
  }
  if (!std::isfinite(servo_lower_rad) || !std::isfinite(servo_upper_rad) ||
      !(servo_lower_rad < servo_upper_rad)) {
    *why = "servo_lower_rad " + Num(servo_lower_rad) + ", servo_upper_rad " +
           Num(servo_upper_rad) + ": expected finite limits, lower < upper";
    return false;
  }
  return true;
}

std::vector<RosStaticTransform> RosStaticTransforms(const RosRigTransforms& rig,
                                                    const RosExportOptions& o) {
  std::vector<RosStaticTransform> out;
  if (rig.left_from_cloud) {
    out.push_back({o.cloud_frame, o.left_frame, Inverse(*rig.left_from_cloud),
                   "cloud_from_left, the inverse of left_from_cloud" +
                       FromSource(rig.left_from_cloud_source)});
  }
  if (rig.right_from_left) {
    out.push_back({o.left_frame, o.right_frame, Inverse(*rig.right_from_left),
                   "left_from_right, the inverse of right_from_left" +
                       FromSource(rig.right_from_left_source)});
  }
  if (rig.servo_from_lidar) {
    out.push_back(
        {o.servo_frame, o.lidar_frame, *rig.servo_from_lidar,
         "servo_from_lidar" + FromSource(rig.servo_from_lidar_source)});
  }
  return out;
}

RosStaticTransform RosServoAtZero(const RosExportOptions& o) {
  return {o.cloud_frame, o.servo_frame, Rigid3d(),
          "the servo's turn at angle 0 (the identity), published only with "
          "SERVO_AT_ZERO=1; otherwise from the joint " +
              o.servo_joint + " of rig.urdf"};
}

std::string Ros1StaticTransformCommand(const RosStaticTransform& t) {
  const Eigen::Quaterniond q = CanonicalRotation(t.parent_from_child);
  return "rosrun tf2_ros static_transform_publisher " +
         Triple(t.parent_from_child.translation) + " " + Num(q.x()) + " " +
         Num(q.y()) + " " + Num(q.z()) + " " + Num(q.w()) + " " + t.parent +
         " " + t.child;
}

std::string Ros2StaticTransformCommand(const RosStaticTransform& t) {
  const Eigen::Quaterniond q = CanonicalRotation(t.parent_from_child);
  const Eigen::Vector3d& x = t.parent_from_child.translation;
  return "ros2 run tf2_ros static_transform_publisher --x " + Num(x.x()) +
         " --y " + Num(x.y()) + " --z " + Num(x.z()) + " --qx " + Num(q.x()) +
         " --qy " + Num(q.y()) + " --qz " + Num(q.z()) + " --qw " + Num(q.w()) +
         " --frame-id " + t.parent + " --child-frame-id " + t.child;
}

std::string RosStaticTransformsScript(const RosRigTransforms& rig,
                                      const RosExportOptions& o) {
  std::string why;
  CHECK(o.Check(&why)) << why;
  const std::vector<RosStaticTransform> transforms =
      RosStaticTransforms(rig, o);
  const RosStaticTransform servo_at_zero = RosServoAtZero(o);
  std::ostringstream s;
  s << "#!/bin/sh\n"
    << "# The rig calibrated by mmcal as tf2_ros static transforms\n"
    << "# (docs/conventions.md, \"ROS: tf2 and URDF\"). A transform with\n"
    << "# frame_id P and child_frame_id C is the pose of C in P, mmcal's\n"
    << "# P_from_C: p_in_P = R p_in_C + t, with x y z in metres and R the\n"
    << "# unit quaternion qx qy qz qw (written with qw >= 0).\n"
    << "#\n";
  for (const RosStaticTransform& t : transforms) {
    s << "#   " << t.parent << " -> " << t.child << ": " << t.what << "\n";
  }
  s << "#   " << servo_at_zero.parent << " -> " << servo_at_zero.child << ": "
    << servo_at_zero.what << "\n"
    << "#\n"
    << "# Source a ROS 1 or ROS 2 (Humble or later) setup first: ROS_VERSION\n"
    << "# picks the command lines (ROS 1 needs a running roscore). The\n"
    << "# publishers run in the background until this script is stopped.\n"
    << "set -u\n"
    << "SERVO_AT_ZERO=${SERVO_AT_ZERO:-0}\n"
    << "trap 'trap - INT TERM; kill 0' INT TERM\n"
    << "case \"${ROS_VERSION:-}\" in\n";
  AppendScriptCase(1, transforms, servo_at_zero, &s);
  AppendScriptCase(2, transforms, servo_at_zero, &s);
  s << "  *)\n"
    << "    echo \"static_transforms.sh: source a ROS 1 or ROS 2 setup first "
       "(ROS_VERSION is '${ROS_VERSION:-}', expected 1 or 2)\" >&2\n"
    << "    exit 1\n"
    << "    ;;\n"
    << "esac\n"
    << "wait\n";
  return s.str();
}

std::string RosRigUrdf(const RosRigTransforms& rig, const RosExportOptions& o) {
  std::string why;
  CHECK(o.Check(&why)) << why;
  CHECK(rig.left_from_cloud) << "a URDF of the rig needs left_from_cloud";
  std::vector<std::string> links = {o.cloud_frame};
  if (rig.servo_from_lidar) {
    links.push_back(o.servo_frame);
    links.push_back(o.lidar_frame);
  }
  links.push_back(o.left_frame);
  if (rig.right_from_left) links.push_back(o.right_frame);
  std::ostringstream s;
  s << "<?xml version=\"1.0\"?>\n"
    << "<!-- The rig calibrated by mmcal (docs/conventions.md, \"ROS: tf2 "
       "and\n"
    << "     URDF\"). A joint's origin is parent_from_child: p_in_parent = R "
       "p_in_child\n"
    << "     + xyz,"
       " xyz in metres, R = Rz(yaw) Ry(pitch) Rx(roll) of rpy = \"roll "
       "pitch\n"
    << "     yaw\""
       " (radians, fixed axes: roll about x, then pitch about y, then yaw\n"
    << "     about z). The camera frames have OpenCV's optical axes: x "
       "right,\n"
    << "     y down, z forward. Attach the rig to a robot with a joint from "
       "its\n"
    << "     base to " << o.cloud_frame << ". -->\n"
    << "<robot name=\"" << o.robot_name << "\">\n";
  for (const std::string& link : links) {
    s << "  <link name=\"" << link << "\"/>\n";
  }
  for (const RosStaticTransform& t : RosStaticTransforms(rig, o)) {
    if (t.child == o.lidar_frame) AppendServoJoint(o, &s);
    AppendFixedJoint(t, &s);
  }
  s << "</robot>\n";
  return s.str();
}

Eigen::Vector3d UrdfRpyFromRotation(const Eigen::Matrix3d& r) {
  // R = Rz(yaw) Ry(pitch) Rx(roll): its first column is cos(pitch) (cos yaw,
  // sin yaw, 0) + (0, 0, -sin pitch), so pitch is exact to rounding even
  // where cos(pitch) is tiny. Yaw from the same column is then uncertain by
  // rounding / cos(pitch), but roll is taken from what remains after yaw
  // and pitch are undone, which absorbs that error: near the lock only
  // roll - yaw (or roll + yaw) matters.
  const double pitch = std::atan2(-r(2, 0), std::hypot(r(0, 0), r(1, 0)));
  const double yaw = std::atan2(r(1, 0), r(0, 0));  // 0 at the lock itself
  const Eigen::Matrix3d rest =
      (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()))
          .toRotationMatrix()
          .transpose() *
      r;  // = Rx(roll)
  const double roll = std::atan2(rest(2, 1), rest(1, 1));
  return Eigen::Vector3d(roll, pitch, yaw);
}

Eigen::Matrix3d RotationFromUrdfRpy(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::vector<std::pair<std::string, std::string>> RosExportFiles(
    const RosRigTransforms& rig, const std::string& dir,
    const RosExportOptions& options) {
  namespace fs = std::filesystem;
  std::vector<std::pair<std::string, std::string>> files;
  if (!rig.right_from_left && !rig.servo_from_lidar && !rig.left_from_cloud) {
    return files;
  }
  files.push_back({(fs::path(dir) / "static_transforms.sh").string(),
                   RosStaticTransformsScript(rig, options)});
  if (rig.left_from_cloud) {
    files.push_back(
        {(fs::path(dir) / "rig.urdf").string(), RosRigUrdf(rig, options)});
  }
  return files;
}

}  // namespace mmcal
