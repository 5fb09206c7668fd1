#include "calib/camera/zhang.h"

#include <cmath>

#include <Eigen/SVD>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "calib/core/eigen_solvers.h"

namespace mmcal {
namespace {

// Zhang's v_ij row built from columns i and j of H.
Eigen::Matrix<double, 1, 6> V(const Eigen::Matrix3d& h, int i, int j) {
  Eigen::Matrix<double, 1, 6> v;
  v << h(0, i) * h(0, j), h(0, i) * h(1, j) + h(1, i) * h(0, j),
      h(1, i) * h(1, j), h(2, i) * h(0, j) + h(0, i) * h(2, j),
      h(2, i) * h(1, j) + h(1, i) * h(2, j), h(2, i) * h(2, j);
  return v;
}

}  // namespace

std::optional<Eigen::Matrix3d> BoardToImageHomography(
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const CornerObservations& obs) {
  if (obs.size() < 4) return std::nullopt;
  std::vector<cv::Point2d> src, dst;
  for (size_t k = 0; k < obs.size(); ++k) {
    const Eigen::Vector3d& p = corners_in_board.at(obs.corner_ids[k]);
    src.emplace_back(p.x(), p.y());
    dst.emplace_back(obs.pixels[k].x(), obs.pixels[k].y());
  }
  const cv::Mat h = cv::findHomography(src, dst, 0);
  if (h.empty()) return std::nullopt;
  Eigen::Matrix3d out;
  cv::cv2eigen(h, out);
  if (!out.allFinite()) return std::nullopt;
  return out;
}

std::optional<Eigen::Matrix3d> ZhangIntrinsics(
    const std::vector<Eigen::Matrix3d,
                      Eigen::aligned_allocator<Eigen::Matrix3d>>& homographies,
    int width, int height) {
  if (homographies.size() < 2) return std::nullopt;
  // Condition the pixels: N maps the image to about [-1, 1]^2.
  const double s = 2.0 / std::max(width, height);
  Eigen::Matrix3d n;
  n << s, 0, -s * 0.5 * (width - 1), 0, s, -s * 0.5 * (height - 1), 0, 0, 1;
  Eigen::MatrixXd a(2 * homographies.size() + 1, 6);
  for (size_t k = 0; k < homographies.size(); ++k) {
    Eigen::Matrix3d h = n * homographies[k];
    h /= h.col(2).norm();
    a.row(2 * k) = V(h, 0, 1);
    a.row(2 * k + 1) = V(h, 0, 0) - V(h, 1, 1);
  }
  a.row(a.rows() - 1) << 0, 1, 0, 0, 0, 0;  // zero skew: B12 = 0
  Eigen::JacobiSVD<Eigen::MatrixXd> svd =
      JacobiSvd<Eigen::MatrixXd>(a, Eigen::ComputeFullV);
  const Eigen::Matrix<double, 6, 1> b = svd.matrixV().col(5);
  const double b11 = b(0), b12 = b(1), b22 = b(2), b13 = b(3), b23 = b(4),
               b33 = b(5);
  const double den = b11 * b22 - b12 * b12;
  if (std::abs(den) < 1e-300 || std::abs(b11) < 1e-300) return std::nullopt;
  const double v0 = (b12 * b13 - b11 * b23) / den;
  const double lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
  const double alpha2 = lambda / b11;
  const double beta2 = lambda * b11 / den;
  if (!(alpha2 > 0.0) || !(beta2 > 0.0)) return std::nullopt;
  const double alpha = std::sqrt(alpha2), beta = std::sqrt(beta2);
  const double gamma = -b12 * alpha2 * beta / lambda;
  const double u0 = gamma * v0 / beta - b13 * alpha2 / lambda;
  Eigen::Matrix3d k_normalised;
  k_normalised << alpha, 0.0, u0, 0, beta, v0, 0, 0, 1;
  Eigen::Matrix3d k = n.inverse() * k_normalised;
  k /= k(2, 2);
  if (!k.allFinite() || k(0, 0) <= 0 || k(1, 1) <= 0) return std::nullopt;
  return k;
}

std::optional<Rigid3d> BoardPoseFromCorners(
    const CameraIntrinsics& camera,
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const CornerObservations& obs) {
  if (obs.size() < 4) return std::nullopt;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (size_t k = 0; k < obs.size(); ++k) {
    const Eigen::Vector3d& p = corners_in_board.at(obs.corner_ids[k]);
    object.emplace_back(p.x(), p.y(), p.z());
    image.emplace_back(obs.pixels[k].x(), obs.pixels[k].y());
  }
  cv::Mat k_cv;
  cv::eigen2cv(camera.K(), k_cv);
  const std::array<double, 5> d = camera.Distortion();
  const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(d.data()));
  std::vector<cv::Mat> rvecs, tvecs;
  std::vector<double> errors;
  cv::Mat rvec, tvec;
  try {
    cv::solvePnPGeneric(object, image, k_cv, dist, rvecs, tvecs, false,
                        cv::SOLVEPNP_IPPE, cv::noArray(), cv::noArray(),
                        errors);
    if (rvecs.empty()) return std::nullopt;
    size_t best = 0;
    for (size_t i = 1; i < rvecs.size(); ++i) {
      if (errors[i] < errors[best]) best = i;
    }
    rvec = rvecs[best];
    tvec = tvecs[best];
    cv::solvePnPRefineLM(object, image, k_cv, dist, rvec, tvec);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  const Eigen::Vector3d w(rvec.at<double>(0), rvec.at<double>(1),
                          rvec.at<double>(2));
  const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1),
                          tvec.at<double>(2));
  if (!w.allFinite() || !t.allFinite() || t.z() <= 0) return std::nullopt;
  return Rigid3d::FromAngleAxis(w, t);
}

}  // namespace mmcal
