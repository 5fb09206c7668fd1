// The calibrated rig in the forms ROS users paste into their system
// (docs/conventions.md, "ROS: tf2 and URDF"; docs/formats.md, "ROS
// transforms"): static_transform_publisher command lines of tf2_ros for ROS 1
// and ROS 2, gathered in one shell script, and a URDF of the rig's links and
// joints. The camera_info files of the two cameras are the stereo stage's
// left.yaml and right.yaml (calib/camera/camera_io.h, WriteRosCameraInfoPair);
// they are not repeated here.
//
// In TF a transform published with frame_id P and child_frame_id C is the
// pose of C in P: it maps points of C into P, mmcal's P_from_C. The tree
// (frame names of RosExportOptions, defaults in brackets):
//
//   cloud [cloud]                     the servo's fixed base, the cloud frame
//    |- servo [servo]                 revolute joint [servo_joint] about -y:
//    |   |                            position = mmcal's servo angle beta,
//    |   |                            cloud_from_servo = Rservo(beta)
//    |   '- lidar [laser]             fixed: servo_from_lidar (axis.yaml)
//    '- left [left_camera_optical_frame]
//        |                            fixed: cloud_from_left, the inverse of
//        |                            left_from_cloud (extrinsic.yaml)
//        '- right [right_camera_optical_frame]
//                                     fixed: left_from_right, the inverse of
//                                     right_from_left (stereo.yaml)
//
// Numbers are written as the shortest decimal that reads back to the same
// double (calib/core/text.h, RoundTripText); quaternions with qw >= 0.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"

namespace mmcal {

struct RosExportOptions {
  // The servo's fixed base: mmcal's cloud frame (docs/conventions.md).
  std::string cloud_frame = "cloud";
  // The servo's turning output; it coincides with cloud_frame at angle 0.
  std::string servo_frame = "servo";
  // The scanner's frame: the frame_id of its LaserScan messages (urg_node's
  // and hokuyo_node's default is "laser").
  std::string lidar_frame = "laser";
  // The cameras, in OpenCV's optical axes (x right, y down, z forward), as
  // ROS's *_optical_frame convention.
  std::string left_frame = "left_camera_optical_frame";
  std::string right_frame = "right_camera_optical_frame";
  // The URDF's revolute joint of the servo: its joint_states name.
  std::string servo_joint = "servo_joint";
  std::string robot_name = "mmcal_rig";  // the URDF's <robot name>
  // The servo joint's limits in the URDF, radians of mmcal's servo angle
  // (one turn of the MX-28T's 4096 counts by default).
  double servo_lower_rad = -3.141592653589793;
  double servo_upper_rad = 3.141592653589793;
  // Every name non-empty, of letters, digits and `_ / . -`, not starting
  // with `-`, `.` or `/` (one shell word, one XML attribute, a tf2 frame
  // without the leading slash tf2 refuses); the five frames distinct; the
  // servo joint not named as a fixed joint (`<child frame>_joint`); the
  // limits finite with lower < upper.
  bool Check(std::string* why) const;
};

// The calibrations to export; absent for a stage that did not succeed.
// Each `*_source` (may be empty) names where the transform came from, for
// the files' comments.
struct RosRigTransforms {
  std::optional<Rigid3d> right_from_left;   // stereo.yaml
  std::optional<Rigid3d> servo_from_lidar;  // axis.yaml
  std::optional<Rigid3d> left_from_cloud;   // extrinsic.yaml
  std::string right_from_left_source;
  std::string servo_from_lidar_source;
  std::string left_from_cloud_source;
};

// One static transform: p_in_parent = parent_from_child * p_in_child.
struct RosStaticTransform {
  std::string parent;  // frame_id
  std::string child;   // child_frame_id
  Rigid3d parent_from_child;
  std::string what;  // one line: which mmcal transform it is
};

// The static transforms of the tree above for the transforms present, in
// the order cloud -> left, left -> right, servo -> lidar. The servo's own
// turn is not static and is not among them (see RosServoAtZero).
std::vector<RosStaticTransform> RosStaticTransforms(
    const RosRigTransforms& rig, const RosExportOptions& options);

// cloud -> servo at servo angle 0 (the identity): for a servo held at its
// zero, when nothing publishes the joint.
RosStaticTransform RosServoAtZero(const RosExportOptions& options);

// `rosrun tf2_ros static_transform_publisher x y z qx qy qz qw frame_id
// child_frame_id` (ROS 1, tf2_ros's ten-argument form).
std::string Ros1StaticTransformCommand(const RosStaticTransform& t);

// `ros2 run tf2_ros static_transform_publisher --x .. --y .. --z .. --qx ..
// --qy .. --qz .. --qw .. --frame-id .. --child-frame-id ..` (ROS 2 Humble
// and later).
std::string Ros2StaticTransformCommand(const RosStaticTransform& t);

// A POSIX shell script that runs the publishers of RosStaticTransforms
// (ROS 1 or ROS 2 by $ROS_VERSION), in the background until stopped, and
// the servo at angle 0 too when run with SERVO_AT_ZERO=1. CHECKs that
// options pass Check().
std::string RosStaticTransformsScript(const RosRigTransforms& rig,
                                      const RosExportOptions& options);

// The URDF of the tree above (links without geometry, joints with <origin
// xyz rpy>). Needs left_from_cloud, which joins the lidar's side to the
// cameras' (CHECKed); a missing servo_from_lidar leaves out the servo and
// the lidar, a missing right_from_left the right camera.
std::string RosRigUrdf(const RosRigTransforms& rig,
                       const RosExportOptions& options);

// URDF's rpy (roll, pitch, yaw, radians) of a rotation: fixed axes, roll
// about x, then pitch about y, then yaw about z, R = Rz(yaw) Ry(pitch)
// Rx(roll); pitch in [-pi/2, pi/2]. Exact to rounding also at and near
// pitch = +-pi/2 (there yaw is taken as the matrix gives it, 0 at the lock
// itself, and roll absorbs the rest).
Eigen::Vector3d UrdfRpyFromRotation(const Eigen::Matrix3d& rotation);

// R = Rz(yaw) Ry(pitch) Rx(roll) of rpy = (roll, pitch, yaw).
Eigen::Matrix3d RotationFromUrdfRpy(const Eigen::Vector3d& rpy);

// The files of `dir` (path, contents) for WriteFilesAtomically:
// static_transforms.sh when any transform is present, rig.urdf when
// left_from_cloud is. Empty when there is nothing to export.
std::vector<std::pair<std::string, std::string>> RosExportFiles(
    const RosRigTransforms& rig, const std::string& dir,
    const RosExportOptions& options = {});

}  // namespace mmcal
