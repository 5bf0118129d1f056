#include "estimator/linear_initializer.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "core/geometry.h"
#include "glog/logging.h"

namespace beamcal {
namespace {

// Minimum-norm least squares through the column-scaled normal equations
// (the systems are tall: 3 rows per observation, <= 12 + 3 tools columns).
// Returns false in *determined when a null space had to be dropped.
Eigen::VectorXd SolveLeastSquares(const Eigen::MatrixXd& ata, const Eigen::VectorXd& atb,
                                  double rank_tolerance, bool* determined) {
  const Eigen::VectorXd scale = ata.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd scaled = scale.asDiagonal() * ata * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(scaled);
  const Eigen::VectorXd& lambda = eig.eigenvalues();
  const double largest = lambda.maxCoeff();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(lambda.size());
  *determined = true;
  for (int i = 0; i < lambda.size(); ++i) {
    if (lambda(i) > rank_tolerance * largest) {
      inv(i) = 1.0 / lambda(i);
    } else {
      *determined = false;
    }
  }
  const Eigen::MatrixXd& v = eig.eigenvectors();
  return scale.asDiagonal() * (v * inv.asDiagonal() * v.transpose() * (scale.asDiagonal() * atb));
}

// The rotation Q whose first `dimension` columns are nearest to the columns
// of `columns` (vec of 3 x dimension), completed to a rotation: the polar
// factor for 2 and 3 columns, the unit vector for 1, the identity for none.
Eigen::Matrix3d CompleteRotation(const Eigen::VectorXd& columns, int dimension) {
  if (dimension == 3) return ProjectToRotation(Eigen::Map<const Eigen::Matrix3d>(columns.data()));
  Eigen::Matrix3d q = Eigen::Matrix3d::Identity();
  if (dimension == 2) {
    Eigen::MatrixXd q12 = Eigen::Map<const Eigen::MatrixXd>(columns.data(), 3, 2);
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(q12, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::MatrixXd ortho = svd.matrixU() * svd.matrixV().transpose();
    q.col(0) = ortho.col(0);
    q.col(1) = ortho.col(1);
  } else if (dimension == 1 && columns.norm() > 0.0) {
    q.col(0) = columns.normalized();
    // Any unit vector perpendicular to it: the rotation about the line is free.
    int smallest;
    q.col(0).cwiseAbs().minCoeff(&smallest);
    q.col(1) = q.col(0).cross(Eigen::Vector3d::Unit(smallest)).normalized();
  } else {
    return q;
  }
  q.col(2) = q.col(0).cross(q.col(1));
  return q;
}

struct Row {
  int observation;
  int tool;  // Index into the unknown tools, -1 for a reference tool.
};

}  // namespace

std::vector<std::optional<Eigen::Vector3d>> LocatedPoints(const Session& session) {
  std::vector<std::optional<Eigen::Vector3d>> points;
  for (const Observation& o : session.observations) points.push_back(o.tcp_in_sensor);
  return points;
}

StatusOr<LinearEstimate> LinearInitialize(const Session& session,
                                          const std::vector<std::optional<Eigen::Vector3d>>& points,
                                          const LinearInitializerOptions& options) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  // One point per observation (LocatedPoints or the edge fits): not input.
  CHECK_EQ(points.size(), session.observations.size());
  // Unknown tools get a column block each.
  std::vector<int> unknown_index(session.tools.size(), -1);
  int num_unknown = 0;
  for (size_t k = 0; k < session.tools.size(); ++k)
    if (!session.tools[k].offset) unknown_index[k] = num_unknown++;
  auto tool_of = [&](const Observation& o) {
    for (size_t k = 0; k < session.tools.size(); ++k)
      if (session.tools[k].name == o.tool) return static_cast<int>(k);
    return -1;
  };

  std::vector<Row> rows;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t j = 0; j < points.size(); ++j) {
    if (!points[j]) continue;
    rows.push_back({static_cast<int>(j), unknown_index[tool_of(session.observations[j])]});
    mean += *points[j];
  }
  if (rows.size() < 3)
    return Status::Unobservable(
        "the linear initializer needs at least 3 located TCPs, the session has " +
        std::to_string(rows.size()));
  mean /= static_cast<double>(rows.size());

  // The directions the points spread in.
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  for (const Row& r : rows)
    spread += (*points[r.observation] - mean) * (*points[r.observation] - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(spread);
  const Eigen::Vector3d s = pca.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // Ascending.
  // How many directions the points span: 0 (one point, a pivot), 1 (a
  // line), 2 (a plane) or 3. A point's own size sets the scale of "one
  // point" (1 mm at the origin of {S}).
  int dimension = 3;
  if (s(2) <= options.coplanar_ratio * std::max(mean.norm(), 1.0)) {
    dimension = 0;
  } else if (s(1) <= options.coplanar_ratio * s(2)) {
    dimension = 1;
  } else if (s(0) <= options.coplanar_ratio * s(2)) {
    dimension = 2;
  }
  // Basis B = [b1 b2 b3] of {S} along the spread: the points' coordinates
  // c = B^T m; with Q = R B, R m = Q c. Beyond `dimension`, c_i is the same
  // for all points, so its term merges with p and only the first
  // `dimension` columns of Q are unknown (p is solved again below); the
  // rest of R is then not determined by the points and is completed as a
  // rotation (the joint estimate reports it undetermined).
  Eigen::Matrix3d basis = Eigen::Matrix3d::Identity();
  if (dimension < 3) {
    basis.col(0) = pca.eigenvectors().col(2);
    basis.col(1) = pca.eigenvectors().col(1);
    basis.col(2) = basis.col(0).cross(basis.col(1));
  }
  const int rotation_columns = 3 * dimension;
  const int n = rotation_columns + 3 + 3 * num_unknown;

  Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd atb = Eigen::VectorXd::Zero(n);
  for (const Row& r : rows) {
    const Observation& o = session.observations[r.observation];
    const Eigen::Matrix3d rf = o.base_from_flange.RotationMatrix();
    const Eigen::Vector3d c = basis.transpose() * *points[r.observation];
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3, n);
    for (int col = 0; col < rotation_columns / 3; ++col)
      a.block<3, 3>(0, 3 * col) = c(col) * Eigen::Matrix3d::Identity();
    a.block<3, 3>(0, rotation_columns) = Eigen::Matrix3d::Identity();
    Eigen::Vector3d b = o.base_from_flange.translation;
    if (r.tool >= 0) {
      a.block<3, 3>(0, rotation_columns + 3 + 3 * r.tool) = -rf;
    } else {
      b += rf * *session.FindTool(o.tool)->offset;
    }
    ata += a.transpose() * a;
    atb += a.transpose() * b;
  }
  bool determined_first;
  const Eigen::VectorXd x = SolveLeastSquares(ata, atb, options.rank_tolerance, &determined_first);

  const Eigen::Matrix3d q = CompleteRotation(x.head(rotation_columns), dimension);
  const Eigen::Matrix3d rotation = q * basis.transpose();

  // Second step: p and t with R fixed.
  const int n2 = 3 + 3 * num_unknown;
  Eigen::MatrixXd ata2 = Eigen::MatrixXd::Zero(n2, n2);
  Eigen::VectorXd atb2 = Eigen::VectorXd::Zero(n2);
  for (const Row& r : rows) {
    const Observation& o = session.observations[r.observation];
    const Eigen::Matrix3d rf = o.base_from_flange.RotationMatrix();
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3, n2);
    a.block<3, 3>(0, 0) = Eigen::Matrix3d::Identity();
    Eigen::Vector3d b = o.base_from_flange.translation - rotation * *points[r.observation];
    if (r.tool >= 0) {
      a.block<3, 3>(0, 3 + 3 * r.tool) = -rf;
    } else {
      b += rf * *session.FindTool(o.tool)->offset;
    }
    ata2 += a.transpose() * a;
    atb2 += a.transpose() * b;
  }
  bool determined_second;
  const Eigen::VectorXd y =
      SolveLeastSquares(ata2, atb2, options.rank_tolerance, &determined_second);

  LinearEstimate estimate;
  estimate.parameters = CalibrationParameters::FromSession(session);
  estimate.parameters.base_from_sensor = Pose(Eigen::Quaterniond(rotation), y.head<3>());
  for (size_t k = 0; k < session.tools.size(); ++k)
    if (unknown_index[k] >= 0)
      estimate.parameters.tcp_in_flange[k] = y.segment<3>(3 + 3 * unknown_index[k]);
  estimate.determined = determined_first && determined_second;
  return estimate;
}

}  // namespace beamcal
