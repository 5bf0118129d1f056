#include "estimator/calibration_problem.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>

#include "core/option_check.h"
#include "glog/logging.h"
#include "residuals/edge_error.h"
#include "residuals/latched_edge_error.h"
#include "residuals/point_error.h"
#include "residuals/prior_error.h"
#include "residuals/tangent_prior_error.h"

namespace beamcal {

CalibrationParameters CalibrationParameters::FromSession(const Session& session) {
  CalibrationParameters p;
  for (const Tool& tool : session.tools) {
    p.tcp_in_flange.push_back(tool.offset ? *tool.offset : Eigen::Vector3d::Zero());
    p.radius.push_back(tool.radius);
  }
  p.latency_ms = session.sensor.latency_ms.value_or(0.0);
  return p;
}

bool CalibrationParameters::AllFinite() const {
  bool finite =
      base_from_sensor.translation.allFinite() && base_from_sensor.rotation.coeffs().allFinite();
  for (const Eigen::Vector3d& t : tcp_in_flange) finite = finite && t.allFinite();
  for (double r : radius) finite = finite && std::isfinite(r);
  return finite && std::isfinite(edge_lag) && std::isfinite(latency_ms);
}

Eigen::VectorXd ParameterLayout::TangentToPhysical() const {
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(size());
  scale.segment<3>(kRotation).setConstant(2.0);
  return scale;
}

Eigen::VectorXd ParameterLayout::TangentToMetric() const {
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(size());
  scale.segment<3>(kRotation).setConstant(2.0 * kLeverArmMm);
  if (latency) scale(Latency()) = latency_mm_per_ms;
  return scale;
}

ProblemOptions ProblemOptions::WithNoiseOf(const Session& session) {
  ProblemOptions options;
  options.sigma_tcp = session.sensor.TcpSigma().value_or(Eigen::Vector3d::Constant(0.01));
  options.sigma_edge = session.sensor.sigma_edge.value_or(0.01);
  return options;
}

Status ProblemOptions::Check() const {
  return OptionCheck("ProblemOptions")
      .Greater("loss_scale", loss_scale, 0.0)
      .Greater("sigma_tcp[0]", sigma_tcp[0], 0.0)
      .Greater("sigma_tcp[1]", sigma_tcp[1], 0.0)
      .Greater("sigma_tcp[2]", sigma_tcp[2], 0.0)
      .Greater("sigma_edge", sigma_edge, 0.0);
}

std::vector<bool> UsesEdges(const Session& session, MeasurementKind kind) {
  std::vector<bool> edges(session.observations.size());
  for (size_t i = 0; i < edges.size(); ++i) {
    const Observation& o = session.observations[i];
    edges[i] = kind == MeasurementKind::kEdges ? !o.edges.empty() : !o.tcp_in_sensor.has_value();
  }
  return edges;
}

namespace {

ceres::LossFunction* MakeLoss(LossType type, double scale) {
  switch (type) {
    case LossType::kHuber:
      return new ceres::HuberLoss(scale);
    case LossType::kCauchy:
      return new ceres::CauchyLoss(scale);
    case LossType::kNone:
      break;
  }
  return nullptr;
}

int ToolIndex(const Session& session, const std::string& name) {
  for (size_t i = 0; i < session.tools.size(); ++i)
    if (session.tools[i].name == name) return static_cast<int>(i);
  // The reader refuses an observation of an undeclared tool
  // (tests/data/bad/unknown_tool.json) and the procedure labels each with
  // the mounted tool, so no input reaches this.
  LOG(FATAL) << "observation of unknown tool " << name;
  return -1;
}

}  // namespace

CalibrationProblem::CalibrationProblem(const Session& session, const CalibrationParameters& initial,
                                       const ProblemOptions& options)
    : estimate_radius_(options.estimate_radius),
      estimate_edge_lag_(options.estimate_edge_lag),
      estimate_latency_(options.estimate_latency) {
  BEAMCAL_CHECK_OPTIONS(options);
  // `initial` is made from this session (CalibrationParameters::FromSession).
  CHECK_EQ(initial.tcp_in_flange.size(), session.tools.size());
  CHECK_EQ(initial.radius.size(), session.tools.size());
  for (const Tool& tool : session.tools) {
    tool_names_.push_back(tool.name);
    reference_tools_.push_back(tool.offset.has_value());
  }
  const Eigen::Quaterniond q = initial.base_from_sensor.rotation.normalized();
  Eigen::Map<Eigen::Quaterniond>{rotation_} = q;
  Eigen::Map<Eigen::Vector3d>{position_} = initial.base_from_sensor.translation;
  offsets_.resize(session.tools.size());
  radii_ = initial.radius;
  edge_lag_ = initial.edge_lag;
  // A known latency is the session's, corrected for (held constant).
  latency_ms_ =
      options.estimate_latency ? initial.latency_ms : session.sensor.latency_ms.value_or(0.0);
  for (size_t k = 0; k < session.tools.size(); ++k)
    Eigen::Map<Eigen::Vector3d>{offsets_[k].data()} =
        session.tools[k].offset ? *session.tools[k].offset : initial.tcp_in_flange[k];
  loss_ = std::make_unique<ceres::LossFunctionWrapper>(MakeLoss(options.loss, options.loss_scale),
                                                       ceres::TAKE_OWNERSHIP);

  const std::vector<bool> uses_edges = UsesEdges(session, options.measurements);
  const double half_width = 0.5 * session.sensor.beam_width;
  // The edges carry the lag where it is estimated or given; elsewhere the
  // plain edge residual (no parameter that only ever stays constant).
  const bool with_lag = options.estimate_edge_lag || initial.edge_lag != 0.0;
  sigma_tcp_ = options.sigma_tcp;
  auto add = [this](Block b, ceres::CostFunction* cost, std::initializer_list<double*> parameters) {
    costs_.emplace_back(cost);
    b.cost = cost;
    for (double* p : parameters) b.parameters[b.num_parameters++] = p;
    blocks_.push_back(b);
  };
  const std::vector<int> stays = StayLengths(session, uses_edges);
  double speed_sq_sum = 0.0;
  int num_velocities = 0;
  for (size_t i = 0; i < session.observations.size(); ++i) {
    const Observation& o = session.observations[i];
    const int k = ToolIndex(session, o.tool);
    const Eigen::Quaterniond& rf = o.base_from_flange.rotation;
    const Eigen::Vector3d& pf = o.base_from_flange.translation;
    Block b;
    b.observation = static_cast<int>(i);
    b.tool = k;
    if (!uses_edges[i]) {
      b.size = 3;
      b.active = options.drop_point.empty() || !options.drop_point[i];
      const RobotNoise robot = session.RobotNoiseOf(o);
      if (options.robot_noise && !robot.IsZero()) {
        b.robot = static_cast<int>(robot_points_.size());
        robot_points_.push_back({rf.toRotationMatrix(), robot, stays[i]});
      }
      // Whitened at the initial values (and again by Rewhiten()).
      add(b, TcpPointError::Create(rf, pf, *o.tcp_in_sensor, sigma_tcp_),
          {rotation_, position_, offsets_[k].data()});
      WhitenPoint(&blocks_.back());
      continue;
    }
    for (size_t e = 0; e < o.edges.size(); ++e) {
      const Edge& edge = o.edges[e];
      b.edge = static_cast<int>(e);
      b.size = 1;
      b.sigma_mm = options.sigma_edge;
      b.active = options.drop_edge.empty() || !options.drop_edge[i][e];
      const BeamLine beam = session.sensor.Beam(edge.beam);
      if (edge.base_from_flange) {
        const Eigen::Vector3d velocity = edge.flange_velocity.value_or(Eigen::Vector3d::Zero());
        if (edge.flange_velocity) {
          speed_sq_sum += velocity.squaredNorm();
          ++num_velocities;
        }
        b.latched = true;
        add(b,
            LatchedEdgeError::Create(*edge.base_from_flange, velocity, edge.axes, beam, half_width,
                                     options.sigma_edge),
            {rotation_, position_, offsets_[k].data(), &radii_[k], &latency_ms_});
        b.latched = false;
      } else if (with_lag) {
        add(b,
            BeamEdgeLagError::Create(rf, pf, edge.axes, beam, half_width, edge.scan, edge.blocked,
                                     options.sigma_edge),
            {rotation_, position_, offsets_[k].data(), &radii_[k], &edge_lag_});
      } else {
        add(b,
            BeamEdgeError::Create(rf, pf, edge.axes, beam, half_width, edge.scan,
                                  options.sigma_edge),
            {rotation_, position_, offsets_[k].data(), &radii_[k]});
      }
    }
  }
  // mm/s to mm/ms.
  if (num_velocities > 0) latency_mm_per_ms_ = 1e-3 * std::sqrt(speed_sq_sum / num_velocities);
  if (session.priors.sensor_height) {
    Block b;
    b.observation = -1;
    b.size = 1;
    b.sigma_mm = session.priors.sensor_height->sigma;
    b.prior = true;
    add(b,
        SensorHeightPriorError::Create(session.priors.sensor_height->value,
                                       session.priors.sensor_height->sigma),
        {position_});
  }
  Build();
  if (options.tangent_prior_anchor && options.tangent_prior_directions.cols() > 0)
    AddTangentPrior(options.tangent_prior_directions, *options.tangent_prior_anchor);
}

CalibrationProblem::~CalibrationProblem() = default;

Eigen::Matrix3d RobotNoiseCovariance(const RobotNoise& robot,
                                     const Eigen::Matrix3d& sensor_rotation,
                                     const Eigen::Matrix3d& flange_rotation,
                                     const Eigen::Vector3d& tcp_in_flange) {
  const Eigen::Vector3d a = flange_rotation * tcp_in_flange;
  const double sigma_rot = robot.sigma_rot_deg * kDegToRad;
  const Eigen::Matrix3d in_base =
      robot.sigma_p * robot.sigma_p * Eigen::Matrix3d::Identity() +
      sigma_rot * sigma_rot * (a.squaredNorm() * Eigen::Matrix3d::Identity() - a * a.transpose());
  return sensor_rotation.transpose() * in_base * sensor_rotation;
}

void CalibrationProblem::WhitenPoint(Block* b) {
  Eigen::Matrix3d sqrt_information;
  if (b->robot < 0) {
    // The sensor's noise alone: the diagonal whitening, number for number.
    b->sqrt_covariance = sigma_tcp_.asDiagonal();
    sqrt_information = sigma_tcp_.cwiseInverse().asDiagonal();
  } else {
    const RobotPoint& robot = robot_points_[b->robot];
    const Eigen::Matrix3d sensor_rotation =
        Eigen::Map<const Eigen::Quaterniond>(rotation_).normalized().toRotationMatrix();
    // A stay of k located TCPs shares one robot error: their mean has
    // covariance S / k + C_robot, which k blocks of S + k C_robot each carry
    // exactly (k (S + k C)^-1 = (S / k + C)^-1, and the same normal equations).
    const Eigen::Matrix3d covariance =
        Eigen::Matrix3d(sigma_tcp_.cwiseAbs2().asDiagonal()) +
        robot.stay * RobotNoiseCovariance(robot.noise, sensor_rotation, robot.flange_rotation,
                                          Eigen::Map<const Eigen::Vector3d>(b->parameters[2]));
    // C = L L^T (positive definite: sigma_tcp > 0); W = L^-1, so W^T W = C^-1.
    b->sqrt_covariance = covariance.llt().matrixL();
    sqrt_information =
        b->sqrt_covariance.triangularView<Eigen::Lower>().solve(Eigen::Matrix3d::Identity());
  }
  // Point blocks are TcpPointError (the constructor above).
  static_cast<TcpPointError*>(b->cost)->SetSqrtInformation(sqrt_information);
}

double CalibrationProblem::Rewhiten() {
  double change = 0.0;
  for (Block& b : blocks_) {
    if (b.robot < 0) continue;
    const Eigen::Matrix3d before = b.sqrt_covariance;
    WhitenPoint(&b);
    change = std::max(change, (b.sqrt_covariance - before).norm() / before.norm());
  }
  return change;
}

void CalibrationProblem::Build() {
  ceres::Problem::Options problem_options;
  // The problem owns the cost functions, the loss and the manifold: a new
  // ceres::Problem (after SetOutliers) copies none of them.
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_ = std::make_unique<ceres::Problem>(problem_options);
  tangent_prior_.reset();

  // The sensor pose blocks exist even without residuals, so that the layout
  // of estimated_blocks() never changes.
  problem_->AddParameterBlock(rotation_, 4, &quaternion_manifold_);
  problem_->AddParameterBlock(position_, 3);

  const size_t num_tools = tool_names_.size();
  std::vector<bool> tool_used(num_tools, false), tool_has_edges(num_tools, false);
  std::vector<bool> observation_used;
  for (Block& b : blocks_) {
    b.id = nullptr;
    if (!b.active) continue;
    b.id = problem_->AddResidualBlock(b.cost, b.prior ? nullptr : loss_.get(), b.parameters.data(),
                                      b.num_parameters);
    if (b.prior) continue;
    if (b.observation >= static_cast<int>(observation_used.size()))
      observation_used.resize(b.observation + 1, false);
    observation_used[b.observation] = true;
    tool_used[b.tool] = true;
    tool_has_edges[b.tool] = tool_has_edges[b.tool] || b.edge >= 0;
  }
  num_observations_used_ =
      static_cast<int>(std::count(observation_used.begin(), observation_used.end(), true));

  estimated_blocks_ = {rotation_, position_};
  tangent_sizes_ = {3, 3};
  labels_ = {"rot_x", "rot_y", "rot_z", "p_x", "p_y", "p_z"};
  offset_tools_.clear();
  radius_tools_.clear();
  for (size_t k = 0; k < num_tools; ++k) {
    if (!tool_used[k]) continue;
    if (reference_tools_[k]) {
      problem_->SetParameterBlockConstant(offsets_[k].data());
    } else {
      estimated_blocks_.push_back(offsets_[k].data());
      tangent_sizes_.push_back(3);
      offset_tools_.push_back(static_cast<int>(k));
      for (const char* axis : {".x", ".y", ".z"}) labels_.push_back(tool_names_[k] + axis);
    }
  }
  for (size_t k = 0; k < num_tools; ++k) {
    if (!tool_has_edges[k]) {
      if (problem_->HasParameterBlock(&radii_[k])) problem_->SetParameterBlockConstant(&radii_[k]);
      continue;
    }
    if (estimate_radius_ && !reference_tools_[k]) {
      estimated_blocks_.push_back(&radii_[k]);
      tangent_sizes_.push_back(1);
      radius_tools_.push_back(static_cast<int>(k));
      labels_.push_back(tool_names_[k] + ".radius");
    } else {
      problem_->SetParameterBlockConstant(&radii_[k]);
    }
  }
  // A scalar block: estimated where asked (and in the problem), else constant.
  auto scalar = [this](double* block, bool estimate, const char* label) {
    if (!problem_->HasParameterBlock(block)) return false;
    if (!estimate) {
      problem_->SetParameterBlockConstant(block);
      return false;
    }
    estimated_blocks_.push_back(block);
    tangent_sizes_.push_back(1);
    labels_.push_back(label);
    return true;
  };
  estimates_edge_lag_ = scalar(&edge_lag_, estimate_edge_lag_, "edge_lag");
  // Only velocities give the latency a derivative: without, it stays put.
  estimates_latency_ =
      scalar(&latency_ms_, estimate_latency_ && latency_mm_per_ms_ > 0.0, "latency_ms");
}

void CalibrationProblem::SetLoss(LossType type, double scale) {
  loss_->Reset(MakeLoss(type, scale), ceres::TAKE_OWNERSHIP);
}

void CalibrationProblem::SetOutliers(const std::vector<bool>& drop_point,
                                     const std::vector<std::vector<bool>>& drop_edge) {
  bool changed = tangent_prior_ != nullptr;
  for (Block& b : blocks_) {
    if (b.prior) continue;
    const bool drop = b.edge < 0 ? !drop_point.empty() && drop_point[b.observation]
                                 : !drop_edge.empty() && drop_edge[b.observation][b.edge];
    changed = changed || b.active == drop;
    b.active = !drop;
  }
  if (changed) Build();
}

void CalibrationProblem::AddTangentPrior(const Eigen::MatrixXd& directions,
                                         const CalibrationParameters& anchor) {
  // The directions come from this problem's own tangent space.
  CHECK_EQ(directions.rows(), num_tangent());
  // Anchor values in the layout of estimated_blocks(): the quaternion, then
  // the position, the unknown offsets and the estimated radii.
  const Eigen::Quaterniond q = anchor.base_from_sensor.rotation.normalized();
  const Eigen::Vector3d& p = anchor.base_from_sensor.translation;
  std::vector<std::vector<double>> values = {{q.x(), q.y(), q.z(), q.w()}, {p.x(), p.y(), p.z()}};
  for (int k : offset_tools_) {
    const Eigen::Vector3d& t = anchor.tcp_in_flange[k];
    values.push_back({t.x(), t.y(), t.z()});
  }
  for (int k : radius_tools_) values.push_back({anchor.radius[k]});
  if (estimates_edge_lag_) values.push_back({anchor.edge_lag});
  if (estimates_latency_) values.push_back({anchor.latency_ms});
  tangent_prior_.reset(TangentPriorError::Create(directions, values, 1.0));
  problem_->AddResidualBlock(tangent_prior_.get(), nullptr, estimated_blocks_);
}

CalibrationParameters CalibrationProblem::Parameters() const {
  CalibrationParameters p;
  p.base_from_sensor =
      Pose(Eigen::Quaterniond(Eigen::Map<const Eigen::Quaterniond>(rotation_)).normalized(),
           Eigen::Map<const Eigen::Vector3d>(position_));
  for (const auto& t : offsets_)
    p.tcp_in_flange.push_back(Eigen::Map<const Eigen::Vector3d>(t.data()));
  p.radius = radii_;
  p.edge_lag = edge_lag_;
  p.latency_ms = latency_ms_;
  return p;
}

std::vector<Eigen::VectorXd> CalibrationProblem::BlockResiduals() const {
  std::vector<Eigen::VectorXd> out;
  out.reserve(blocks_.size());
  for (const Block& b : blocks_) {
    Eigen::VectorXd r(b.size);
    b.cost->Evaluate(b.parameters.data(), r.data(), nullptr);
    out.push_back(std::move(r));
  }
  return out;
}

StatusOr<ceres::CRSMatrix> CalibrationProblem::EvaluateJacobian() {
  ceres::Problem::EvaluateOptions options;
  options.apply_loss_function = false;
  options.parameter_blocks = estimated_blocks_;
  for (const Block& b : blocks_)
    if (b.active) options.residual_blocks.push_back(b.id);
  ceres::CRSMatrix jacobian;
  double cost = 0.0;
  // Ceres' Evaluate fails on a non-finite residual or Jacobian entry and then
  // leaves the matrix empty.
  if (!problem_->Evaluate(options, &cost, nullptr, nullptr, &jacobian) || !std::isfinite(cost))
    return Status::NotConverged(
        "the residuals or their derivatives are not finite at this estimate "
        "(the data overflow the arithmetic)");
  CHECK_EQ(jacobian.num_cols, num_tangent());
  return jacobian;
}

StatusOr<Eigen::MatrixXd> CalibrationProblem::Jacobian() {
  StatusOr<ceres::CRSMatrix> jacobian = EvaluateJacobian();
  if (!jacobian.ok()) return jacobian.status();
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(jacobian->num_rows, jacobian->num_cols);
  for (int row = 0; row < jacobian->num_rows; ++row)
    for (int a = jacobian->rows[row]; a < jacobian->rows[row + 1]; ++a)
      dense(row, jacobian->cols[a]) = jacobian->values[a];
  return dense;
}

StatusOr<Eigen::MatrixXd> CalibrationProblem::Information(int* num_residuals) {
  StatusOr<ceres::CRSMatrix> jacobian = EvaluateJacobian();
  if (!jacobian.ok()) return jacobian.status();
  if (num_residuals) *num_residuals = jacobian->num_rows;
  Eigen::MatrixXd information = InformationFromJacobian(*jacobian);
  if (!information.allFinite())
    return Status::NotConverged(
        "the information matrix is not finite at this estimate "
        "(the data overflow the arithmetic)");
  return information;
}

std::vector<int> StayLengths(const Session& session, const std::vector<bool>& uses_edges) {
  const auto same_stay = [&](size_t i, size_t j) {
    const Observation& a = session.observations[i];
    const Observation& b = session.observations[j];
    const RobotNoise ra = session.RobotNoiseOf(a), rb = session.RobotNoiseOf(b);
    return !uses_edges[i] && !uses_edges[j] && a.tool == b.tool &&
           a.base_from_flange.translation == b.base_from_flange.translation &&
           a.base_from_flange.rotation.coeffs() == b.base_from_flange.rotation.coeffs() &&
           ra.sigma_p == rb.sigma_p && ra.sigma_rot_deg == rb.sigma_rot_deg;
  };
  std::vector<int> stays(session.observations.size(), 1);
  for (size_t begin = 0, end = 0; begin < stays.size(); begin = end) {
    for (end = begin + 1; end < stays.size() && same_stay(begin, end);) ++end;
    for (size_t i = begin; i < end; ++i) stays[i] = static_cast<int>(end - begin);
  }
  return stays;
}

Eigen::MatrixXd InformationFromJacobian(const ceres::CRSMatrix& jacobian) {
  Eigen::MatrixXd info = Eigen::MatrixXd::Zero(jacobian.num_cols, jacobian.num_cols);
  for (int row = 0; row < jacobian.num_rows; ++row) {
    const int begin = jacobian.rows[row], end = jacobian.rows[row + 1];
    for (int a = begin; a < end; ++a)
      for (int b = begin; b < end; ++b)
        info(jacobian.cols[a], jacobian.cols[b]) += jacobian.values[a] * jacobian.values[b];
  }
  return info;
}

}  // namespace beamcal
