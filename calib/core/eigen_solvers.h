// Eigen's dense decompositions, instantiated once (calib/core/eigen_solvers.cc)
// for the matrix types mmcal uses, instead of in every file that calls
// them.
//
// Why: GCC 12 spends seconds of template instantiation on each of them in
// every file that uses one: SelfAdjointEigenSolver<Matrix2d> 7.5 s (its
// Householder tridiagonalisation of a 2 x 2), <Matrix<6, 6>> 6.5 s,
// <MatrixXd> 5.7 s, JacobiSVD<MatrixXd> 8.5 s (docs/testing.md). The
// functions return Eigen's own solver objects, computed exactly as their
// constructors would (the same bits); their accessors (eigenvalues(),
// matrixV(), info(), ...) are inline and cheap to instantiate.
//
//   const auto eig = SymmetricEigen<Eigen::Matrix2d>(c.topLeftCorner<2, 2>());
//
// Only the types instantiated in eigen_solvers.cc link; add one there.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

namespace mmcal {

// SelfAdjointEigenSolver<MatrixType>(m): eigenvalues ascending,
// eigenvectors in the columns. MatrixType: Matrix2d, Matrix3d, Matrix4d,
// Matrix<double, 6, 6>, MatrixXd.
template <typename MatrixType>
Eigen::SelfAdjointEigenSolver<MatrixType> SymmetricEigen(const MatrixType& m);

// JacobiSVD<MatrixType>(m, options), options as Eigen's (ComputeFullU,
// ComputeThinV, ...). MatrixType: Matrix3d, Matrix<double, 5, 6>, MatrixXd.
template <typename MatrixType>
Eigen::JacobiSVD<MatrixType> JacobiSvd(const MatrixType& m,
                                       unsigned int options);

extern template Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> SymmetricEigen(
    const Eigen::Matrix2d&);
extern template Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> SymmetricEigen(
    const Eigen::Matrix3d&);
extern template Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> SymmetricEigen(
    const Eigen::Matrix4d&);
extern template Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>
SymmetricEigen(const Eigen::Matrix<double, 6, 6>&);
extern template Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> SymmetricEigen(
    const Eigen::MatrixXd&);
extern template Eigen::JacobiSVD<Eigen::Matrix3d> JacobiSvd(
    const Eigen::Matrix3d&, unsigned int);
extern template Eigen::JacobiSVD<Eigen::Matrix<double, 5, 6>> JacobiSvd(
    const Eigen::Matrix<double, 5, 6>&, unsigned int);
extern template Eigen::JacobiSVD<Eigen::MatrixXd> JacobiSvd(
    const Eigen::MatrixXd&, unsigned int);

}  // namespace mmcal
