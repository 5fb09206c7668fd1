#include "calib/camera/camera_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <glog/logging.h>
#include <opencv2/calib3d.hpp>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"

namespace mmcal {
namespace {

// ---------------------------------------------------------------- helpers

std::string SizeText(int rows, int cols) {
  return std::to_string(rows) + "x" + std::to_string(cols);
}

// Shortest text that reads back to the same double, always with a '.' in
// the mantissa and a signed exponent: YAML 1.1 readers (PyYAML, hence Kalibr
// and rospy) take "1e-05" or "0" for a string or an int, "1.0e-05" and "0.0"
// for floats. yaml-cpp and OpenCV read either.
std::string YamlDouble(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), v);
  std::string s(buf, result.ptr);
  const size_t e = s.find('e');
  const std::string mantissa = s.substr(0, e);
  std::string exponent = e == std::string::npos ? "" : s.substr(e);
  std::string out = mantissa;
  if (out.find('.') == std::string::npos) out += ".0";
  if (!exponent.empty() && exponent[1] != '-' && exponent[1] != '+') {
    exponent.insert(1, "+");
  }
  return out + exponent;
}

// A scalar string, plain when that is unambiguous, otherwise double-quoted.
std::string YamlString(const std::string& s) {
  static const char* const kReserved[] = {"y",   "n",    "yes",   "no",   "on",
                                          "off", "true", "false", "null", "~"};
  bool plain = !s.empty() && (std::isalpha(static_cast<unsigned char>(s[0])) ||
                              s[0] == '_' || s[0] == '/');
  for (const char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (!(std::isalnum(c) || c == '_' || c == '/' || c == '.' || c == '-')) {
      plain = false;
    }
  }
  std::string lower = s;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  for (const char* word : kReserved) {
    if (lower == word) plain = false;
  }
  if (plain) return s;
  std::string out = "\"";
  for (const char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20) {
      char hex[8];
      std::snprintf(hex, sizeof(hex), "\\x%02x", c);
      out += hex;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

std::string FlowList(const std::vector<double>& values) {
  std::string out = "[";
  for (size_t i = 0; i < values.size(); ++i) {
    if (i > 0) out += ", ";
    out += YamlDouble(values[i]);
  }
  return out + "]";
}

// Row-major elements of a single-channel float or double matrix.
std::vector<double> RowMajor(const cv::Mat& m) {
  cv::Mat d;
  m.convertTo(d, CV_64F);
  std::vector<double> out;
  out.reserve(d.total());
  for (int r = 0; r < d.rows; ++r) {
    for (int c = 0; c < d.cols; ++c) out.push_back(d.at<double>(r, c));
  }
  return out;
}

void CheckMatrixArg(const cv::Mat& m, int rows, int cols, const char* name) {
  CHECK_EQ(m.rows, rows) << name;
  CHECK_EQ(m.cols, cols) << name;
  CHECK_EQ(m.channels(), 1) << name;
  CHECK(m.depth() == CV_64F || m.depth() == CV_32F) << name;
}

// ------------------------------------------------------- OpenCV reading

class OpenCvStereoReader {
 public:
  OpenCvStereoReader(const std::string& path, const cv::FileStorage& fs)
      : path_(path), fs_(fs) {}

  int PositiveInt(const std::string& key) const {
    const cv::FileNode node = fs_[key];
    if (node.empty() || node.isNone()) Missing(key, "a positive integer");
    if (!node.isInt()) {
      throw InputError(path_, key, "a positive integer", "a non-integer value");
    }
    const int v = static_cast<int>(node);
    if (v <= 0) {
      throw InputError(path_, key, "a positive integer", std::to_string(v));
    }
    return v;
  }

  // A finite single-channel matrix of one of the allowed sizes, as CV_64F.
  cv::Mat Matrix(const std::string& key,
                 const std::vector<std::pair<int, int>>& sizes,
                 const std::string& expected) const {
    const cv::FileNode node = fs_[key];
    if (node.empty() || node.isNone()) Missing(key, expected);
    if (!node.isMap()) {
      throw InputError(path_, key, expected + " (an opencv-matrix)",
                       "a " + NodeKind(node));
    }
    // The declared size before cv::read, which allocates rows x cols before
    // it reads the data: a corrupt size (libFuzzer's "cols:$5" in a 3 KB
    // file) had it allocate 16 GiB.
    const cv::FileNode rows = node["rows"], cols = node["cols"];
    if (!rows.isInt() || !cols.isInt()) {
      throw InputError(path_, key, expected + " (an opencv-matrix)",
                       "no integer rows and cols");
    }
    bool declared_ok = false;
    for (const auto& [r, c] : sizes) {
      declared_ok |= static_cast<int>(rows) == r && static_cast<int>(cols) == c;
    }
    if (!declared_ok) {
      throw InputError(
          path_, key, expected,
          SizeText(static_cast<int>(rows), static_cast<int>(cols)));
    }
    cv::Mat m;
    try {
      node >> m;
    } catch (const cv::Exception& e) {
      throw InputError(path_, key, expected + " (an opencv-matrix)",
                       "an unreadable matrix (" + e.err + ")");
    }
    if (m.empty()) {
      throw InputError(path_, key, expected + " (an opencv-matrix)",
                       "an empty or ill-formed matrix");
    }
    if (m.channels() != 1) {
      throw InputError(path_, key, expected,
                       std::to_string(m.channels()) + " channels");
    }
    // Calibration values are real numbers: integer data (dt u, c, w, s, i)
    // is a file written by something else or edited by hand (a uint8
    // matrix cannot hold a focal length of 755.7 or a distortion of -0.25),
    // so it is refused rather than converted.
    if (m.depth() != CV_32F && m.depth() != CV_64F) {
      const std::string dt =
          node["dt"].isString()
              ? static_cast<std::string>(node["dt"]).substr(0, 8)
              : std::string("?");
      throw InputError(path_, key,
                       expected + " of floating-point data (dt f or d)",
                       "dt '" + dt + "' (integer data)");
    }
    bool size_ok = false;
    for (const auto& [rows, cols] : sizes) {
      size_ok |= m.rows == rows && m.cols == cols;
    }
    if (!size_ok)
      throw InputError(path_, key, expected, SizeText(m.rows, m.cols));
    cv::Mat d;
    m.convertTo(d, CV_64F);
    if (!cv::checkRange(d)) {
      throw InputError(path_, key, expected + " of finite values",
                       "NaN or infinity");
    }
    return d;
  }

  // Fills fx fy cx cy from a zero-skew camera matrix.
  void CameraMatrixInto(const std::string& key, CameraIntrinsics* cam) const {
    const std::string expected =
        "a 3x3 camera matrix [fx 0 cx; 0 fy cy; 0 0 1]";
    const cv::Mat k = Matrix(key, {{3, 3}}, expected);
    const auto at = [&](int r, int c) { return k.at<double>(r, c); };
    if (at(0, 1) != 0.0 || at(1, 0) != 0.0 || at(2, 0) != 0.0 ||
        at(2, 1) != 0.0 || std::abs(at(2, 2) - 1.0) > 1e-12) {
      throw InputError(path_, key, expected, "a matrix not of that form");
    }
    if (!(at(0, 0) > 0.0) || !(at(1, 1) > 0.0)) {
      throw InputError(
          path_, key, expected + " with fx, fy > 0",
          "fx = " + YamlDouble(at(0, 0)) + ", fy = " + YamlDouble(at(1, 1)));
    }
    cam->params[BrownConradyModel::kFx] = at(0, 0);
    cam->params[BrownConradyModel::kFy] = at(1, 1);
    cam->params[BrownConradyModel::kCx] = at(0, 2);
    cam->params[BrownConradyModel::kCy] = at(1, 2);
  }

  void DistortionInto(const std::string& key, CameraIntrinsics* cam) const {
    const cv::Mat d =
        Matrix(key, {{1, 5}, {5, 1}, {1, 4}, {4, 1}},
               "a 1x5 or 5x1 [k1 k2 p1 p2 k3] or 1x4 or 4x1 [k1 k2 p1 p2] "
               "distortion vector");
    const std::vector<double> v = RowMajor(d);
    cam->params[BrownConradyModel::kK1] = v[0];
    cam->params[BrownConradyModel::kK2] = v[1];
    cam->params[BrownConradyModel::kP1] = v[2];
    cam->params[BrownConradyModel::kP2] = v[3];
    cam->params[BrownConradyModel::kK3] = v.size() == 5 ? v[4] : 0.0;
  }

  Eigen::Quaterniond Rotation(const std::string& key) const {
    const std::string expected = "a 3x3 rotation matrix";
    const cv::Mat m = Matrix(key, {{3, 3}}, expected);
    Eigen::Matrix3d r;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = m.at<double>(i, j);
    }
    const double orthogonality =
        (r * r.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orthogonality > 1e-6 || r.determinant() <= 0.0) {
      std::ostringstream got;
      got << "max |R R^T - I| = " << orthogonality
          << ", det = " << r.determinant();
      throw InputError(path_, key, expected, got.str());
    }
    return Eigen::Quaterniond(r).normalized();
  }

  Eigen::Vector3d Translation(const std::string& key) const {
    const cv::Mat m =
        Matrix(key, {{3, 1}, {1, 3}}, "a 3x1 translation vector (metres)");
    const std::vector<double> v = RowMajor(m);
    return Eigen::Vector3d(v[0], v[1], v[2]);
  }

 private:
  [[noreturn]] void Missing(const std::string& key,
                            const std::string& expected) const {
    throw InputError(path_, key, expected, "no such key");
  }

  static std::string NodeKind(const cv::FileNode& node) {
    if (node.isSeq()) return "sequence";
    if (node.isString()) return "string";
    if (node.isInt() || node.isReal()) return "number";
    return "non-matrix value";
  }

  const std::string& path_;
  const cv::FileStorage& fs_;
};

}  // namespace

cv::Mat ToCvMat(const Eigen::MatrixXd& m) {
  cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
  for (int r = 0; r < out.rows; ++r) {
    for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
  }
  return out;
}

cv::Mat CvCameraMatrix(const CameraIntrinsics& camera) {
  return ToCvMat(camera.K());
}

cv::Mat CvDistortionRow(const CameraIntrinsics& camera) {
  const std::array<double, 5> d = camera.Distortion();
  cv::Mat out(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) out.at<double>(0, i) = d[i];
  return out;
}

// ------------------------------------------------------------ rectification

StereoRectification ComputeStereoRectification(const StereoRig& rig) {
  const CameraIntrinsics& l = rig.left;
  const CameraIntrinsics& r = rig.right;
  if (l.width <= 0 || l.height <= 0 || l.width != r.width ||
      l.height != r.height) {
    throw InputError(
        "stereo rectification: expected left and right images "
        "of one positive size, got left " +
        std::to_string(l.width) + "x" + std::to_string(l.height) +
        " and right " + std::to_string(r.width) + "x" +
        std::to_string(r.height));
  }
  const cv::Mat rotation =
      ToCvMat(rig.right_from_left.rotation.toRotationMatrix());
  const cv::Mat translation_m = ToCvMat(rig.right_from_left.translation);
  StereoRectification out;
  cv::stereoRectify(CvCameraMatrix(l), CvDistortionRow(l), CvCameraMatrix(r),
                    CvDistortionRow(r), cv::Size(l.width, l.height), rotation,
                    translation_m, out.rect_left_from_left,
                    out.rect_right_from_right, out.projection_left,
                    out.projection_right, out.disparity_to_depth,
                    cv::CALIB_ZERO_DISPARITY, /*alpha=*/0.0);
  return out;
}

// ------------------------------------------------------------ OpenCV YAML

std::string OpenCvStereoYaml(const StereoRig& rig) {
  const StereoRectification rect = ComputeStereoRectification(rig);
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                  cv::FileStorage::FORMAT_YAML);
  // R, T are right_from_left (cv::stereoCalibrate's camera 1 -> camera 2):
  // p_in_right = R p_in_left + T. T is in metres, the board's unit.
  fs.writeComment(
      "mmcal stereo calibration. Camera 1 = left, camera 2 = right.\n"
      "R, T = right_from_left: p_right = R * p_left + T; T in metres.\n"
      "R1 R2 P1 P2 Q from cv::stereoRectify (CALIB_ZERO_DISPARITY, alpha 0).");
  fs << "image_width" << rig.left.width;
  fs << "image_height" << rig.left.height;
  fs << "K1" << CvCameraMatrix(rig.left);
  fs << "D1" << CvDistortionRow(rig.left);
  fs << "K2" << CvCameraMatrix(rig.right);
  fs << "D2" << CvDistortionRow(rig.right);
  fs << "R" << ToCvMat(rig.right_from_left.rotation.toRotationMatrix());
  fs << "T" << ToCvMat(rig.right_from_left.translation);
  fs << "R1" << rect.rect_left_from_left;
  fs << "R2" << rect.rect_right_from_right;
  fs << "P1" << rect.projection_left;
  fs << "P2" << rect.projection_right;
  fs << "Q" << rect.disparity_to_depth;
  return fs.releaseAndGetString();
}

void WriteOpenCvStereoYaml(const StereoRig& rig, const std::string& path) {
  WriteFileAtomically(path, OpenCvStereoYaml(rig));
}

StereoRig ReadOpenCvStereoYaml(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(path, "(file)", "an existing OpenCV YAML file",
                     std::filesystem::exists(path, ec) ? "not a regular file"
                                                       : "no such file");
  }
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) {
      throw InputError(path, "(file)", "a readable OpenCV YAML file",
                       "cv::FileStorage could not open it");
    }
  } catch (const cv::Exception& e) {
    throw InputError(path, "(file)", "a well-formed OpenCV YAML file",
                     "a parse error (" + e.err + ")");
  } catch (const std::exception& e) {
    // OpenCV's parser lets standard exceptions through on some malformed
    // input (std::length_error from a string it sizes from the file; found
    // by fuzz/stereo_yaml_fuzzer.cc).
    throw InputError(path, "(file)", "a well-formed OpenCV YAML file",
                     std::string("a parse error (") + e.what() + ")");
  }
  const OpenCvStereoReader reader(path, fs);
  StereoRig rig;
  const int width = reader.PositiveInt("image_width");
  const int height = reader.PositiveInt("image_height");
  for (CameraIntrinsics* cam : {&rig.left, &rig.right}) {
    cam->width = width;
    cam->height = height;
  }
  reader.CameraMatrixInto("K1", &rig.left);
  reader.DistortionInto("D1", &rig.left);
  reader.CameraMatrixInto("K2", &rig.right);
  reader.DistortionInto("D2", &rig.right);
  RequireMonotonicLens(rig.left, path, "D1");
  RequireMonotonicLens(rig.right, path, "D2");
  rig.right_from_left = Rigid3d(reader.Rotation("R"), reader.Translation("T"));
  RequireBaselineInRange(rig.right_from_left.translation, path, "T");
  return rig;
}

void RequireBaselineInRange(const Eigen::Vector3d& translation_m,
                            const std::string& file, const std::string& field) {
  const double baseline_m = translation_m.norm();
  if (baseline_m >= kMinBaselineM && baseline_m <= kMaxBaselineM) return;
  std::ostringstream expected, got;
  expected << "a stereo baseline |t| in [" << 1e3 * kMinBaselineM << " mm, "
           << kMaxBaselineM
           << " m] (metres; below 1 mm the two cameras are one and nothing "
              "can be triangulated)";
  got << "|t| = " << baseline_m << " m";
  throw InputError(file, field, expected.str(), got.str());
}

// ---------------------------------------------------------------- ROS YAML

std::string RosCameraInfoYaml(const CameraIntrinsics& cam,
                              const std::string& camera_name,
                              const cv::Mat& rectification_3x3,
                              const cv::Mat& projection_3x4) {
  CheckMatrixArg(rectification_3x3, 3, 3, "rectification_3x3");
  CheckMatrixArg(projection_3x4, 3, 4, "projection_3x4");
  const auto matrix = [](const char* name, int rows, int cols,
                         const std::vector<double>& data) {
    return std::string(name) + ":\n  rows: " + std::to_string(rows) +
           "\n  cols: " + std::to_string(cols) + "\n  data: " + FlowList(data) +
           "\n";
  };
  const std::array<double, 5> d = cam.Distortion();
  std::string out;
  out += "image_width: " + std::to_string(cam.width) + "\n";
  out += "image_height: " + std::to_string(cam.height) + "\n";
  out += "camera_name: " + YamlString(camera_name) + "\n";
  out += matrix("camera_matrix", 3, 3, RowMajor(CvCameraMatrix(cam)));
  out += "distortion_model: plumb_bob\n";
  out += matrix("distortion_coefficients", 1, 5,
                std::vector<double>(d.begin(), d.end()));
  out += matrix("rectification_matrix", 3, 3, RowMajor(rectification_3x3));
  out += matrix("projection_matrix", 3, 4, RowMajor(projection_3x4));
  return out;
}

std::pair<std::string, std::string> RosCameraInfoPairYaml(
    const StereoRig& rig, const std::string& left_camera_name,
    const std::string& right_camera_name) {
  const StereoRectification rect = ComputeStereoRectification(rig);
  return {RosCameraInfoYaml(rig.left, left_camera_name,
                            rect.rect_left_from_left, rect.projection_left),
          RosCameraInfoYaml(rig.right, right_camera_name,
                            rect.rect_right_from_right, rect.projection_right)};
}

void WriteRosCameraInfoPair(const StereoRig& rig, const std::string& left_path,
                            const std::string& right_path,
                            const std::string& left_camera_name,
                            const std::string& right_camera_name) {
  auto [left, right] =
      RosCameraInfoPairYaml(rig, left_camera_name, right_camera_name);
  WriteFilesAtomically(
      {{left_path, std::move(left)}, {right_path, std::move(right)}});
}

// ------------------------------------------------------------- Kalibr YAML

namespace {

std::string KalibrCamera(const CameraIntrinsics& cam, const char* name,
                         const std::string& topic, int overlap) {
  const double k3 = cam.params[BrownConradyModel::kK3];
  std::string out;
  if (k3 != 0.0) {
    LOG(WARNING) << "Kalibr export: " << name << " has k3 = " << k3
                 << "; Kalibr's radtan model has no k3, it is dropped.";
    out += "  # k3 = " + YamlDouble(k3) +
           " dropped: Kalibr's radtan model has no k3.\n";
  }
  out += "  camera_model: pinhole\n";
  out += "  intrinsics: " + FlowList({cam.fx(), cam.fy(), cam.cx(), cam.cy()}) +
         "\n";
  out += "  distortion_model: radtan\n";
  out += "  distortion_coeffs: " +
         FlowList({cam.params[BrownConradyModel::kK1],
                   cam.params[BrownConradyModel::kK2],
                   cam.params[BrownConradyModel::kP1],
                   cam.params[BrownConradyModel::kP2]}) +
         "\n";
  out += "  resolution: [" + std::to_string(cam.width) + ", " +
         std::to_string(cam.height) + "]\n";
  out += "  rostopic: " + YamlString(topic) + "\n";
  out += "  cam_overlaps: [" + std::to_string(overlap) + "]\n";
  return out;
}

}  // namespace

std::string KalibrCamchainYaml(const StereoRig& rig,
                               const std::string& left_topic,
                               const std::string& right_topic) {
  std::string out;
  out += "cam0:\n";
  out += KalibrCamera(rig.left, "cam0 (left)", left_topic, 1);
  out += "cam1:\n";
  out += "  # T_cn_cnm1 = right_from_left: p_cam1 = T * p_cam0, metres.\n";
  out += "  T_cn_cnm1:\n";
  const Eigen::Matrix4d t = rig.right_from_left.ToMatrix();
  for (int r = 0; r < 4; ++r) {
    out += "  - " + FlowList({t(r, 0), t(r, 1), t(r, 2), t(r, 3)}) + "\n";
  }
  out += KalibrCamera(rig.right, "cam1 (right)", right_topic, 0);
  return out;
}

void WriteKalibrCamchainYaml(const StereoRig& rig, const std::string& path,
                             const std::string& left_topic,
                             const std::string& right_topic) {
  WriteFileAtomically(path, KalibrCamchainYaml(rig, left_topic, right_topic));
}

}  // namespace mmcal
