#include "calib/core/eigen_solvers.h"

namespace mmcal {

template <typename MatrixType>
Eigen::SelfAdjointEigenSolver<MatrixType> SymmetricEigen(const MatrixType& m) {
  return Eigen::SelfAdjointEigenSolver<MatrixType>(m);
}

template <typename MatrixType>
Eigen::JacobiSVD<MatrixType> JacobiSvd(const MatrixType& m,
                                       unsigned int options) {
  return Eigen::JacobiSVD<MatrixType>(m, options);
}

template Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> SymmetricEigen(
    const Eigen::Matrix2d&);
template Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> SymmetricEigen(
    const Eigen::Matrix3d&);
template Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> SymmetricEigen(
    const Eigen::Matrix4d&);
template Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>
SymmetricEigen(const Eigen::Matrix<double, 6, 6>&);
template Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> SymmetricEigen(
    const Eigen::MatrixXd&);
template Eigen::JacobiSVD<Eigen::Matrix3d> JacobiSvd(const Eigen::Matrix3d&,
                                                     unsigned int);
template Eigen::JacobiSVD<Eigen::Matrix<double, 5, 6>> JacobiSvd(
    const Eigen::Matrix<double, 5, 6>&, unsigned int);
template Eigen::JacobiSVD<Eigen::MatrixXd> JacobiSvd(const Eigen::MatrixXd&,
                                                     unsigned int);

}  // namespace mmcal
