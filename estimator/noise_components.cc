#include "estimator/noise_components.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "core/geometry.h"
#include "core/option_check.h"
#include "estimator/joint_estimator_stages.h"

namespace beamcal {
namespace {

constexpr int kSensor = 0, kRobotPosition = 1, kRobotRotation = 2;
constexpr std::array<const char*, 3> kNames = {"sensor", "robot.sigma_p", "robot.sigma_rot_deg"};

// The smallest robot noise a session may declare (RobotNoise's plausible
// low ends): a component held, or estimated below it, sits there, where its
// share of any located TCP's noise is negligible.
constexpr double kFloorP2 = RobotNoise::kMinSigmaMm * RobotNoise::kMinSigmaMm;
constexpr double kFloorRot2 =
    RobotNoise::kMinSigmaDeg * kDegToRad * RobotNoise::kMinSigmaDeg * kDegToRad;
// Per source (the sensor's is ComponentState::Floor's).
constexpr std::array<double, 3> kFloors = {0.0, kFloorP2, kFloorRot2};
// The smallest sensor sigma estimated, mm: below the round-off of noise-free
// data only (1e-9 mm and less) would an estimate end there.
constexpr double kMinSensorSigmaMm = 1e-6;

// Where each active measurement block's rows sit in the problem's Jacobian.
std::vector<int> RowOffsets(const CalibrationProblem& problem) {
  std::vector<int> offsets(problem.blocks().size(), -1);
  int row = 0;
  for (size_t b = 0; b < problem.blocks().size(); ++b)
    if (problem.blocks()[b].active) {
      offsets[b] = row;
      row += problem.blocks()[b].size;
    }
  return offsets;
}

// The pseudo-inverse of a symmetric positive semi-definite matrix: the
// directions the data do not determine take no share of the redundancy.
Eigen::MatrixXd PseudoInverse(const Eigen::MatrixXd& n) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(n);
  const Eigen::VectorXd& values = eigen.eigenvalues();
  const double floor = 1e-12 * std::max(1e-300, values.cwiseAbs().maxCoeff());
  Eigen::VectorXd inverse = Eigen::VectorXd::Zero(values.size());
  for (int i = 0; i < values.size(); ++i)
    if (values(i) > floor) inverse(i) = 1.0 / values(i);
  return eigen.eigenvectors() * inverse.asDiagonal() * eigen.eigenvectors().transpose();
}

// The inverse of the components' information, scaled to unit diagonal
// first: the variances differ by many orders (mm^2 against rad^2), and the
// pseudo-inverse's threshold is relative.
Eigen::MatrixXd ScaledInverse(const Eigen::MatrixXd& f) {
  const Eigen::VectorXd d = f.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  return d.asDiagonal() * PseudoInverse(d.asDiagonal() * f * d.asDiagonal()) * d.asDiagonal();
}

RobotNoise AsRobotNoise(const Eigen::Vector3d& variance) {
  return {std::sqrt(variance(kRobotPosition)), std::sqrt(variance(kRobotRotation)) * kRadToDeg};
}

// The session with the noise at `variance` declared: the robot's, and the
// sensor's sigma where it is estimated.
Session WithNoise(const Session& session, const Eigen::Vector3d& variance, bool sensor_estimated,
                  double sensor_sigma) {
  Session s = session;
  s.robot = AsRobotNoise(variance);
  // A per-observation robot (all zero: HasRobotNoise() is false) would win.
  for (Observation& o : s.observations) o.robot.reset();
  if (sensor_estimated) {
    s.sensor.sigma_tcp = sensor_sigma;
    s.sensor.sigma_tcp_xyz.reset();
    s.sensor.sigma_edge = sensor_sigma;
  }
  return s;
}

// The sources not held, and the information among them.
std::vector<int> FreeIndex(const std::array<bool, 3>& free) {
  std::vector<int> index;
  for (int k = 0; k < 3; ++k)
    if (free[k]) index.push_back(k);
  return index;
}
Eigen::MatrixXd FreeBlock(const Eigen::Matrix3d& information, const std::vector<int>& index) {
  Eigen::MatrixXd f(index.size(), index.size());
  for (size_t i = 0; i < index.size(); ++i)
    for (size_t j = 0; j < index.size(); ++j) f(i, j) = information(index[i], index[j]);
  return f;
}

// Whether the data tell the free sources apart: the smallest eigenvalue of
// their information, scaled to unit diagonal, above the tolerance.
bool Separable(const Eigen::Matrix3d& information, const std::array<bool, 3>& free,
               double tolerance) {
  const Eigen::MatrixXd f = FreeBlock(information, FreeIndex(free));
  const Eigen::VectorXd d = f.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(d.asDiagonal() * f * d.asDiagonal())
             .eigenvalues()
             .minCoeff() > tolerance;
}

// Fisher scoring's step, information^-1 score, over the free sources.
Eigen::Vector3d ScoringStep(const ComponentStep& step, const std::array<bool, 3>& free) {
  const std::vector<int> index = FreeIndex(free);
  Eigen::VectorXd g(index.size());
  for (size_t i = 0; i < index.size(); ++i) g(i) = step.score(index[i]);
  const Eigen::VectorXd d = ScaledInverse(FreeBlock(step.information, index)) * g;
  Eigen::Vector3d delta = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < index.size(); ++i) delta(index[i]) = d(i);
  return delta;
}

std::string Describe(const NoiseComponents& c) {
  std::string text = "estimated from the residuals (variance components, REML):";
  for (const NoiseComponent& k : c.components) {
    char part[160];
    const bool rotation = k.name == kNames[kRobotRotation];
    const double unit = rotation ? kRadToDeg : 1.0;
    const double sigma = std::sqrt(k.variance) * unit;
    if (!k.separable) {
      std::snprintf(part, sizeof(part),
                    " %s not told apart from the sensor's noise (no pose "
                    "holds two locates): held at its floor, %g mm, the sensor's carries it;",
                    k.name.c_str(), RobotNoise::kMinSigmaMm);
    } else if (k.at_floor && k.variance_sigma) {
      // At the boundary the delta method's d var / (2 sigma) means nothing:
      // the bound is that of the variance, sqrt(2 sd).
      std::snprintf(part, sizeof(part),
                    " %s at its floor %g (the residuals show none; at most %.2g %s at 2 sigma);",
                    k.name.c_str(), sigma, std::sqrt(2.0 * *k.variance_sigma) * unit,
                    rotation ? "deg" : "mm");
    } else if (k.variance_sigma && sigma > 0.0) {
      // The sigma's standard error from the variance's: d sigma = d var / (2 sigma).
      std::snprintf(part, sizeof(part), " %s %.3g +- %.2g %s;",
                    k.name == kNames[kSensor] ? "sensor sigma" : k.name.c_str(), sigma,
                    *k.variance_sigma * unit * unit / (2.0 * sigma), rotation ? "deg" : "mm");
    } else {
      std::snprintf(part, sizeof(part), " %s %.3g %s;", k.name.c_str(), sigma,
                    rotation ? "deg" : "mm");
    }
    text += part;
  }
  text.back() = '.';
  return text + " " + std::to_string(c.iterations) + " iterations";
}

}  // namespace

Status NoiseComponentsOptions::Check() const {
  return OptionCheck("NoiseComponentsOptions")
      .AtLeast("max_iterations", max_iterations, 1)
      .Greater("tolerance", tolerance, 0.0)
      .Greater("separability_tolerance", separability_tolerance, 0.0);
}

// Restricted maximum likelihood (Koch, Parameter Estimation and Hypothesis
// Testing in Linear Models, 3.6). With the residuals v and the Jacobian A
// whitened by the sensor's noise as it stands, each group of rows sharing
// one robot error has the covariance
//
//   Sigma_g = theta_0 I + theta_p G_p G_p^T + theta_r G_r G_r^T,
//
// G = (G_p, G_r) the robot's pose error as the rows see it
// (RobotPoseJacobian). With W = Sigma^-1, N = A^T W A and the residual
// projector R = W - W A N^+ A^T W, the REML log-likelihood's gradient in
// theta_k is (v^T W Q_k W v - tr(R Q_k)) / 2 (zero at the estimate: each
// source's share of the residuals equals its share of the redundancy), and
// its expected negative Hessian F_kl = tr(R Q_k R Q_l) / 2. Every trace is a
// sum over groups; those through R expand into
//   tr(R Q_k) = tr(W Q_k) - tr(N^+ B_k),       B_k = A^T W Q_k W A,
//   tr(R Q_k R Q_l) = tr(W Q_k W Q_l) - 2 tr(N^+ C_kl) + tr(N^+ B_k N^+ B_l),
//   C_kl = A^T W Q_k W Q_l W A,
// so that no matrix of the size of all rows is formed.
StatusOr<ComponentStep> VarianceComponentStep(CalibrationProblem* robot, CalibrationProblem* sensor,
                                              const Eigen::Vector3d& variance) {
  StatusOr<Eigen::MatrixXd> jacobian = sensor->Jacobian();
  if (!jacobian.ok()) return jacobian.status();
  const Eigen::MatrixXd& a = *jacobian;
  const BlockVectors residuals = sensor->BlockResiduals();
  const std::vector<int> rows = RowOffsets(*sensor);
  const int p = static_cast<int>(a.cols());
  Eigen::MatrixXd n = Eigen::MatrixXd::Zero(p, p);
  std::array<Eigen::MatrixXd, 3> b_k;
  std::array<std::array<Eigen::MatrixXd, 3>, 3> c_kl;
  for (int k = 0; k < 3; ++k) {
    b_k[k] = Eigen::MatrixXd::Zero(p, p);
    for (int l = 0; l < 3; ++l) c_kl[k][l] = Eigen::MatrixXd::Zero(p, p);
  }
  Eigen::Vector3d q = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
  Eigen::Matrix3d tt = Eigen::Matrix3d::Zero();
  int num_rows = 0;
  for (const CalibrationProblem::RobotGroup& group : robot->robot_groups()) {
    std::vector<int> members;
    int size = 0;
    for (int b : group.blocks)
      if (robot->blocks()[b].active) {
        members.push_back(b);
        size += robot->blocks()[b].size;
      }
    if (size == 0) continue;
    Eigen::MatrixXd g(size, 6), a_g(size, p);
    Eigen::VectorXd v(size);
    int row = 0;
    for (int b : members) {
      const int m = robot->blocks()[b].size;
      g.middleRows(row, m) = robot->RobotPoseJacobian(robot->blocks()[b]);
      a_g.middleRows(row, m) = a.middleRows(rows[b], m);
      v.segment(row, m) = residuals[b];
      row += m;
    }
    num_rows += size;
    const std::array<Eigen::MatrixXd, 3> cofactor = {Eigen::MatrixXd::Identity(size, size),
                                                     g.leftCols(3) * g.leftCols(3).transpose(),
                                                     g.rightCols(3) * g.rightCols(3).transpose()};
    Eigen::MatrixXd sigma = Eigen::MatrixXd::Zero(size, size);
    for (int k = 0; k < 3; ++k) sigma += variance(k) * cofactor[k];
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(sigma);
    const Eigen::MatrixXd w = ldlt.solve(Eigen::MatrixXd::Identity(size, size));
    const Eigen::MatrixXd wa = w * a_g;
    const Eigen::VectorXd wv = w * v;
    n += a_g.transpose() * wa;
    std::array<Eigen::MatrixXd, 3> wq;
    for (int k = 0; k < 3; ++k) {
      wq[k] = w * cofactor[k];
      q(k) += wv.dot(cofactor[k] * wv);
      t(k) += wq[k].trace();
      b_k[k] += wa.transpose() * cofactor[k] * wa;
    }
    for (int k = 0; k < 3; ++k)
      for (int l = k; l < 3; ++l) {
        tt(k, l) += (wq[k] * wq[l]).trace();
        c_kl[k][l] += wa.transpose() * cofactor[k] * wq[l] * wa;
      }
  }
  // Priors (a sensor_height) are rows of known weight outside every source:
  // they add to N and to no trace.
  for (size_t b = 0; b < sensor->blocks().size(); ++b) {
    const CalibrationProblem::Block& block = sensor->blocks()[b];
    if (!block.prior || !block.active) continue;
    const Eigen::MatrixXd a_b = a.middleRows(rows[b], block.size);
    n += a_b.transpose() * a_b;
    num_rows += block.size;
  }
  if (num_rows != a.rows())
    return Status::Failed("variance components: " + std::to_string(a.rows() - num_rows) +
                          " measurement rows outside the robot's groups");
  const Eigen::MatrixXd n_plus = ScaledInverse(n);
  ComponentStep step;
  for (int k = 0; k < 3; ++k) {
    step.score(k) = 0.5 * (q(k) - (t(k) - (n_plus * b_k[k]).trace()));
    for (int l = k; l < 3; ++l) {
      step.information(k, l) = step.information(l, k) =
          0.5 * (tt(k, l) - 2.0 * (n_plus * c_kl[k][l]).trace() +
                 (n_plus * b_k[k] * n_plus * b_k[l]).trace());
    }
  }
  return step;
}

namespace {

// What the iteration carries: the sources' variances (the sensor's relative
// to sensor_sigma, folded into it each step), which are free, and the
// problem's options and values.
struct ComponentState {
  Eigen::Vector3d variance;
  std::array<bool, 3> free = {false, true, true};
  bool sensor_estimated = false;
  double sensor_sigma = 0.0;  // mm, where estimated.
  // Which measurements the session's observations contribute.
  bool any_points = false, any_edges = false;
  ProblemOptions problem;
  CalibrationParameters x;
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  int iterations = 0;

  Session Noisy(const Session& session) const {
    return WithNoise(session, variance, sensor_estimated, sensor_sigma);
  }
  // The smallest variance of source k: RobotNoise's plausible low ends, and
  // kMinSensorSigmaMm for the sensor (its variance is relative to
  // sensor_sigma).
  double Floor(int k) const {
    if (k != kSensor) return kFloors[k];
    return std::pow(kMinSensorSigmaMm / sensor_sigma, 2);
  }
  bool AtFloor(int k) const { return free[k] && variance(k) <= Floor(k) * (1.0 + 1e-9); }
  void FoldSensor() {
    if (!sensor_estimated) return;
    sensor_sigma *= std::sqrt(variance(kSensor));
    variance(kSensor) = 1.0;
  }
};

// A first fit: with the sensor's sigma declared, at a generous robot noise
// (kStartRobot times the sensor's at the TCP: a noise above the truth is
// not refused, and the outliers it finds are gross); otherwise with every
// noise unknown (one variance factor). Its outliers stay out, its values
// start the iteration, and so does its noise: the generous one, or a third
// of the whole for each source.
StatusOr<ComponentState> StartComponents(const Session& session,
                                         const JointEstimatorOptions& options) {
  constexpr double kStartRobot = 3.0;
  const std::optional<Eigen::Vector3d> sigma_tcp = session.sensor.TcpSigma();
  const std::optional<double> sigma_edge = session.sensor.sigma_edge;
  ComponentState c;
  const std::vector<bool> uses_edges = UsesEdges(session, options.measurements);
  c.any_points = std::count(uses_edges.begin(), uses_edges.end(), false) > 0;
  c.any_edges = std::count(uses_edges.begin(), uses_edges.end(), true) > 0;
  c.sensor_estimated = !(c.any_points && sigma_tcp) && !(c.any_edges && sigma_edge);
  if (!c.sensor_estimated && ((c.any_points && !sigma_tcp) || (c.any_edges && !sigma_edge)))
    return Status::InvalidInput(
        "sensor: the session declares the noise of some of its measurements (sigma_tcp or "
        "sigma_edge) but not of the others; one sensor component is estimated, or none");
  Session first_session = session;
  double total = 0.0;
  if (c.sensor_estimated) {
    first_session.sensor.sigma_tcp.reset();
    first_session.sensor.sigma_tcp_xyz.reset();
    first_session.sensor.sigma_edge.reset();
  } else {
    // The rotation's as much at a lever of kLeverArmMm, more on a longer
    // tool.
    total = kStartRobot * (c.any_points ? sigma_tcp->mean() : *sigma_edge);
    first_session.robot = RobotNoise{total, total / kLeverArmMm * kRadToDeg};
  }
  JointEstimate first;
  StatusOr<CalibrationResult> start = EstimateJoint(first_session, options, &first);
  if (!start.ok()) return start.status();
  // The tool's lever, which turns the robot's rotation into the TCP's.
  double lever = 1.0;
  for (const Eigen::Vector3d& t : first.parameters.tcp_in_flange) lever = std::max(lever, t.norm());
  if (c.sensor_estimated)
    total = std::sqrt(first.variance_factor) *
            (c.any_points ? first.sigma_tcp.mean() : first.sigma_edge) / std::sqrt(3.0);
  c.variance = Eigen::Vector3d(1.0, std::max(kFloorP2, total * total),
                               std::max(kFloorRot2, total * total / (lever * lever)));
  c.free[kSensor] = c.sensor_estimated;
  c.sensor_sigma = total;
  c.x = first.parameters;
  c.problem.measurements = options.measurements;
  c.problem.estimate_radius = options.estimate_radius;
  c.problem.estimate_latency = options.estimate_latency;
  c.problem.drop_point = first.drop_point;
  c.problem.drop_edge = first.drop_edge;
  return c;
}

// The estimate at the current noise, and the components' score and
// information there.
StatusOr<ComponentStep> SolveAndStep(const Session& session, const JointEstimatorOptions& options,
                                     ComponentState* c) {
  const Session noisy = c->Noisy(session);
  ProblemOptions with_noise = c->problem;
  const ProblemOptions noise_of = ProblemOptions::WithNoiseOf(noisy);
  with_noise.sigma_tcp = noise_of.sigma_tcp;
  with_noise.sigma_edge = noise_of.sigma_edge;
  CalibrationProblem robot(noisy, c->x, with_noise);
  // An actuated sensor's edges respond to the robot's error nonlinearly (a
  // robot shift per stay): to first order, as the components take it, the
  // robot's noise came out 13% low and the tool's NEES 60% high.
  if (robot.has_robot_shifts())
    return Status::InvalidInput(
        "the robot's pose noise is estimated from located TCPs and latched edges, not from an "
        "actuated sensor's raw edges: estimate it with the located TCPs (method joint), then "
        "declare it as robot for joint-edges");
  ceres::Solver::Summary summary;
  JointEstimate solve;
  BEAMCAL_RETURN_IF_ERROR(SolveRewhitened(options.solver, &robot, &summary, &solve));
  c->x = robot.Parameters();
  ProblemOptions sensor_only = with_noise;
  sensor_only.robot_noise = false;
  CalibrationProblem sensor(noisy, c->x, sensor_only);
  return VarianceComponentStep(&robot, &sensor, c->variance);
}

// Fisher scoring until no free sigma moves by more than the tolerance,
// projected on the floors: a variance the data put at 0 (the REML maximum
// on the boundary) stops at its floor rather than crawl toward it. After the
// first step, the robot's position is held where an estimated sensor's noise
// cannot be told from it.
Status IterateComponents(const Session& session, const JointEstimatorOptions& options,
                         const NoiseComponentsOptions& components_options, ComponentState* c) {
  for (;;) {
    c->FoldSensor();
    StatusOr<ComponentStep> step = SolveAndStep(session, options, c);
    if (!step.ok()) return step.status();
    c->information = step->information;
    if (++c->iterations == 1) {
      const double tolerance = components_options.separability_tolerance;
      if (c->free[kSensor] && !Separable(c->information, c->free, tolerance)) {
        c->free[kRobotPosition] = false;
        c->variance(kRobotPosition) = kFloorP2;
      }
      if (!Separable(c->information, c->free, tolerance))
        return Status::Unobservable(
            std::string("the residuals cannot tell the sources of their noise apart (") +
            (c->free[kSensor] ? "sensor, " : "") +
            "robot position, robot rotation): the poses need more orientations about more "
            "axes, or declare the robot's noise");
    }
    const Eigen::Vector3d scoring = c->variance + ScoringStep(*step, c->free);
    if (!step->score.allFinite() || !step->information.allFinite() || !scoring.allFinite())
      return Status::NotConverged("variance components: a step is not finite");
    double change = 0.0;
    for (int k : FreeIndex(c->free)) {
      const double next = std::max(c->Floor(k), scoring(k));
      change = std::max(change, std::abs(std::sqrt(next / c->variance(k)) - 1.0));
      c->variance(k) = next;
    }
    if (change < components_options.tolerance) break;
    if (c->iterations >= components_options.max_iterations)
      return Status::NotConverged("variance components: not settled after " +
                                  std::to_string(c->iterations) + " iterations (last change " +
                                  std::to_string(change) + ")");
  }
  c->FoldSensor();
  return Status::Ok();
}

// The sources as found, with the standard errors of the free ones'
// variances (the inverse information).
NoiseComponents Components(const ComponentState& c) {
  NoiseComponents found;
  const std::vector<int> index = FreeIndex(c.free);
  const Eigen::MatrixXd covariance = ScaledInverse(FreeBlock(c.information, index));
  for (int k = c.sensor_estimated ? 0 : 1; k < 3; ++k) {
    NoiseComponent component;
    component.name = kNames[k];
    // The sensor's variance is in units of its sigma squared.
    const double unit = k == kSensor ? c.sensor_sigma * c.sensor_sigma : 1.0;
    component.variance = c.variance(k) * unit;
    component.separable = c.free[k];
    component.at_floor = c.AtFloor(k);
    const auto at = std::find(index.begin(), index.end(), k);
    if (at != index.end() && covariance(at - index.begin(), at - index.begin()) > 0.0)
      component.variance_sigma =
          std::sqrt(covariance(at - index.begin(), at - index.begin())) * unit;
    found.components.push_back(component);
  }
  found.robot = AsRobotNoise(c.variance);
  if (c.sensor_estimated && c.any_points)
    found.sigma_tcp = Eigen::Vector3d::Constant(c.sensor_sigma);
  if (c.sensor_estimated && c.any_edges) found.sigma_edge = c.sensor_sigma;
  found.iterations = c.iterations;
  return found;
}

}  // namespace

StatusOr<CalibrationResult> EstimateJointWithNoiseComponents(
    const Session& session, const JointEstimatorOptions& options,
    const NoiseComponentsOptions& components_options, NoiseComponents* components) {
  BEAMCAL_RETURN_IF_ERROR(components_options.Check());
  if (session.HasRobotNoise())
    return Status::InvalidInput(
        "robot: the session declares the robot's pose noise; its estimate from the residuals is "
        "for a robot whose noise is unknown (leave one out)");
  StatusOr<ComponentState> state = StartComponents(session, options);
  if (!state.ok()) return state.status();
  BEAMCAL_RETURN_IF_ERROR(IterateComponents(session, options, components_options, &*state));
  // The estimate with the noise found declared, from where the components
  // left it.
  JointEstimatorOptions final_options = options;
  final_options.initialization = Initialization::kGiven;
  final_options.initial = state->x;
  StatusOr<CalibrationResult> result = EstimateJoint(state->Noisy(session), final_options);
  if (!result.ok()) return result.status();
  NoiseComponents found = Components(*state);
  result->notes.emplace_back("noise_components", Describe(found));
  if (components) *components = std::move(found);
  return result;
}

}  // namespace beamcal
