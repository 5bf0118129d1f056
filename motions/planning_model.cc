#include "motions/planning_model.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>

#include "ceres/ceres.h"
#include "glog/logging.h"

namespace beamcal {

PlanningModel::PlanningModel(const Session& skeleton, const PlanningPrior& prior)
    : skeleton_(skeleton) {
  // RunProcedure checks its options (the prior among them) before it builds
  // a model: no input reaches this.
  BEAMCAL_CHECK_OPTIONS(prior);
  skeleton_.observations.clear();
  skeleton_.truth.reset();
  // A session without a noise level is planned for DESIGN.md's default; a
  // smaller level than kMinPlanningSigmaMm is planned as that one.
  sigma_tcp_ = skeleton.sensor.TcpSigma()
                   .value_or(Eigen::Vector3d::Constant(0.01))
                   .cwiseMax(kMinPlanningSigmaMm);
  for (size_t k = 0; k < skeleton.tools.size(); ++k)
    if (!skeleton.tools[k].offset) unknown_tools_.push_back(static_cast<int>(k));
  estimate_ = CalibrationParameters::FromSession(skeleton);
  for (int k : unknown_tools_) estimate_.tcp_in_flange[k] = prior.tool_offset;
  prior_mean_ = estimate_;
  const int n = num_tangent();
  Eigen::VectorXd inverse_sigma(n);
  // Rotation tangent is half the angle.
  inverse_sigma.head<2>().setConstant(2.0 / (prior.tilt_sigma_deg * kDegToRad));
  inverse_sigma(2) = 2.0 / (prior.yaw_sigma_deg * kDegToRad);
  inverse_sigma.segment<3>(3).setConstant(1.0 / prior.position_sigma_mm);
  inverse_sigma.tail(n - 6).setConstant(1.0 / prior.tool_sigma_mm);
  prior_directions_ = inverse_sigma.asDiagonal();
  prior_information_ = prior_directions_ * prior_directions_.transpose();
  data_information_ = Eigen::MatrixXd::Zero(n, n);
  UpdatePosteriorCovariance();
}

void PlanningModel::UpdatePosteriorCovariance() {
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(PosteriorInformation());
  posterior_covariance_ = ldlt.solve(Eigen::MatrixXd::Identity(num_tangent(), num_tangent()));
}

int PlanningModel::OffsetIndex(int tool) const {
  for (size_t j = 0; j < unknown_tools_.size(); ++j)
    if (unknown_tools_[j] == tool) return 6 + 3 * static_cast<int>(j);
  return -1;
}

Status PlanningModel::Update(const Session& session) {
  Session s = skeleton_;
  for (const Observation& o : session.observations)
    if (o.tcp_in_sensor) s.observations.push_back(o);
  if (s.observations.empty()) return Status::Ok();
  if (!started_) {
    // The first TCP fixes the sensor position given the prior's guesses.
    estimate_.base_from_sensor.translation = SensorPositionFrom(s, s.observations.front());
    prior_mean_.base_from_sensor.translation = estimate_.base_from_sensor.translation;
    started_ = true;
  }
  if (!yaw_known_) InitializeYaw(s);
  ProblemOptions options;
  options.sigma_tcp = sigma_tcp_;
  options.tangent_prior_directions = prior_directions_;
  options.tangent_prior_anchor = prior_mean_;
  CalibrationProblem problem(s, estimate_, options);
  // Every tool of the skeleton must be in the layout, observed or not.
  if (problem.num_tangent() != num_tangent())
    return Status::Failed(
        "planning: every unknown tool needs an observation before planning with it");
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = 50;
  solver.function_tolerance = 1e-12;
  solver.parameter_tolerance = 1e-12;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem.problem(), &summary);
  if (summary.termination_type == ceres::FAILURE)
    return Status::NotConverged("planning estimate: " + summary.message);
  estimate_ = problem.Parameters();
  // Robot noise: the information with the whitening at this estimate.
  problem.Rewhiten();
  StatusOr<Eigen::MatrixXd> information = problem.Information(nullptr);
  if (!information.ok())
    return Status::NotConverged("planning estimate: " + information.status().message());
  data_information_ = std::move(*information);
  UpdatePosteriorCovariance();
  return Status::Ok();
}

Eigen::Vector3d PlanningModel::SensorPositionFrom(const Session& s, const Observation& o) const {
  const int k = static_cast<int>(s.FindTool(o.tool) - s.tools.data());
  return o.base_from_flange * estimate_.tcp_in_flange[k] -
         estimate_.base_from_sensor.rotation * *o.tcp_in_sensor;
}

void PlanningModel::InitializeYaw(const Session& s) {
  const Observation& first = s.observations.front();
  for (size_t i = 1; i < s.observations.size(); ++i) {
    const Observation& o = s.observations[i];
    if (o.tool != first.tool ||
        RotationErrorDeg(o.base_from_flange.rotation, first.base_from_flange.rotation) > 1e-6)
      continue;
    const Eigen::Vector3d v = o.base_from_flange.translation - first.base_from_flange.translation;
    const Eigen::Vector3d d = *o.tcp_in_sensor - *first.tcp_in_sensor;
    if (v.head<2>().norm() < 0.5 || d.head<2>().norm() < 0.5) continue;
    // Level sensor: R = Rz(yaw), R^T v = d in the xy-plane.
    const double yaw = std::atan2(v.y(), v.x()) - std::atan2(d.y(), d.x());
    estimate_.base_from_sensor.rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
    estimate_.base_from_sensor.translation = SensorPositionFrom(s, first);
    prior_mean_.base_from_sensor = estimate_.base_from_sensor;
    yaw_known_ = true;
    return;
  }
}

Eigen::MatrixXd PlanningModel::TcpJacobian(const Pose& flange, int tool) const {
  // c = R^T y, y = R_F t + p_F - p, R = Exp(2 d) R0 (tangent d):
  // dc/dd = 2 R0^T [y]_x, dc/dp = -R0^T, dc/dt = R0^T R_F.
  const Eigen::Matrix3d r0t = estimate_.base_from_sensor.RotationMatrix().transpose();
  const Eigen::Vector3d y =
      flange * estimate_.tcp_in_flange[tool] - estimate_.base_from_sensor.translation;
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(3, num_tangent());
  j.block<3, 3>(0, 0) = 2.0 * r0t * Skew(y);
  j.block<3, 3>(0, 3) = -r0t;
  const int t = OffsetIndex(tool);
  if (t >= 0) j.block<3, 3>(0, t) = r0t * flange.RotationMatrix();
  return j;
}

Eigen::Vector3d PlanningModel::PredictTcp(const Pose& flange, int tool) const {
  return estimate_.base_from_sensor.Inverse() * (flange * estimate_.tcp_in_flange[tool]);
}

Eigen::Matrix3d PlanningModel::TcpCovariance(const Pose& flange, int tool) const {
  const Eigen::MatrixXd j = TcpJacobian(flange, tool);
  return j * posterior_covariance_ * j.transpose();
}

Eigen::Matrix3d PlanningModel::NoiseCovariance(const Pose& flange, int tool, int locates) const {
  const Eigen::Matrix3d sensor = sigma_tcp_.cwiseAbs2().asDiagonal();
  if (!skeleton_.robot || skeleton_.robot->IsZero()) return sensor / locates;
  return sensor / locates +
         RobotNoiseCovariance(*skeleton_.robot, estimate_.base_from_sensor.RotationMatrix(),
                              flange.RotationMatrix(), estimate_.tcp_in_flange[tool]);
}

Eigen::MatrixXd PlanningModel::InformationOf(const Pose& flange, int tool, int locates) const {
  if (!skeleton_.robot || skeleton_.robot->IsZero()) {
    // The sensor's noise alone: diagonal, as before robot noise.
    const Eigen::MatrixXd j = sigma_tcp_.cwiseInverse().asDiagonal() * TcpJacobian(flange, tool);
    return locates * (j.transpose() * j);
  }
  const Eigen::MatrixXd j = TcpJacobian(flange, tool);
  return j.transpose() * NoiseCovariance(flange, tool, locates).llt().solve(j);
}

namespace {

constexpr int kQuantileSamples = 4000;
constexpr int kQuantileRank = 3800;  // The p95 of kQuantileSamples.

// The fixed standard normal samples of NormQuantile95, one array per
// coordinate (the loop over them vectorizes).
struct QuantileSamples {
  double x[kQuantileSamples], y[kQuantileSamples], z[kQuantileSamples];
};

const QuantileSamples& Samples() {
  static const QuantileSamples samples = [] {
    std::mt19937_64 rng(12345);
    std::normal_distribution<double> n(0.0, 1.0);
    QuantileSamples s;
    for (int i = 0; i < kQuantileSamples; ++i) {
      // Drawn as the samples have always been drawn (the order in which the
      // three draws reach the vector is the compiler's), so the quantile
      // stays what it was.
      const Eigen::Vector3d v(n(rng), n(rng), n(rng));
      s.x[i] = v.x();
      s.y[i] = v.y();
      s.z[i] = v.z();
    }
    return s;
  }();
  return samples;
}

}  // namespace

double NormQuantile95(const Eigen::Matrix3d& covariance) {
  const QuantileSamples& s = Samples();
  const Eigen::LLT<Eigen::Matrix3d> llt(0.5 * (covariance + covariance.transpose()));
  if (llt.info() != Eigen::Success) return INFINITY;
  const Eigen::Matrix3d l = llt.matrixL();
  // |L v|^2 of each sample, L lower triangular, with the sums associated as
  // Eigen's (L v).squaredNorm() associates them (row k of L v is
  // l_k0 v_0 + (l_k1 v_1 + l_k2 v_2)): the quantile of the norms is the root
  // of that of the squares (the root is monotonic), bit for bit the same.
  const double l00 = l(0, 0), l10 = l(1, 0), l11 = l(1, 1);
  const double l20 = l(2, 0), l21 = l(2, 1), l22 = l(2, 2);
  double squares[kQuantileSamples];
  for (int i = 0; i < kQuantileSamples; ++i) {
    const double a = l00 * s.x[i];
    const double b = l10 * s.x[i] + l11 * s.y[i];
    const double c = l20 * s.x[i] + (l21 * s.y[i] + l22 * s.z[i]);
    squares[i] = (a * a + b * b) + c * c;
  }
  std::nth_element(squares, squares + kQuantileRank, squares + kQuantileSamples);
  return std::sqrt(squares[kQuantileRank]);
}

}  // namespace beamcal
