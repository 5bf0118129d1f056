// The rotation of a vector into {S} by the sensor's quaternion, with its
// derivatives: what the point and edge residuals' analytic Jacobians share.
#ifndef BEAMCAL_RESIDUALS_CONJUGATE_ROTATION_H_
#define BEAMCAL_RESIDUALS_CONJUGATE_ROTATION_H_

#include <Eigen/Core>

namespace beamcal {

// c = q^* y for a quaternion q = (u, w) stored as Eigen does (x, y, z, w).
// Eigen evaluates q^* y as
//
//   f(q, y) = y - 2 w (u x y) + 2 u x (u x y),
//
// which at a unit q is R^T y, R = R(q). Its derivatives in the ambient
// coordinates of q (Ceres takes them to the tangent with the quaternion
// manifold's plus Jacobian) are, from d(u x a) = -[a]x du + [u]x da:
//
//   df/du = 2 w [y]x - 2 [u x y]x - 2 [u]x [y]x,
//   df/dw = -2 u x y,
//   df/dy = I - 2 w [u]x + 2 [u]x [u]x  (= R^T at a unit q).
//
// Skew matrices are built inline here (core's Skew is an out-of-line call,
// several per residual evaluation): the same entries, the same arithmetic.
class ConjugateRotation {
 public:
  explicit ConjugateRotation(const double* q) : u_(q[0], q[1], q[2]), w_(q[3]) {
    const Eigen::Matrix3d su = SkewOf(u_);
    matrix_ = Eigen::Matrix3d::Identity() - 2.0 * w_ * su + 2.0 * su * su;
  }

  // df/dy: R^T.
  const Eigen::Matrix3d& matrix() const { return matrix_; }
  // df/dq at y, 3 x 4 (columns x, y, z, w).
  Eigen::Matrix<double, 3, 4> Jacobian(const Eigen::Vector3d& y) const {
    const Eigen::Vector3d uy = u_.cross(y);
    Eigen::Matrix<double, 3, 4> j;
    const Eigen::Matrix3d sy = SkewOf(y);
    j.leftCols<3>() = 2.0 * w_ * sy - 2.0 * SkewOf(uy) - 2.0 * SkewOf(u_) * sy;
    j.col(3) = -2.0 * uy;
    return j;
  }

 private:
  static Eigen::Matrix3d SkewOf(const Eigen::Vector3d& v) {
    Eigen::Matrix3d s;
    s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
    return s;
  }

  Eigen::Vector3d u_;
  double w_;
  Eigen::Matrix3d matrix_;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_CONJUGATE_ROTATION_H_
