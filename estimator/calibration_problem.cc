#include "estimator/calibration_problem.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

#include "core/option_check.h"
#include "glog/logging.h"
#include "residuals/correlated_rows_cost.h"
#include "residuals/edge_error.h"
#include "residuals/edge_group_cost.h"
#include "residuals/latched_edge_error.h"
#include "residuals/point_error.h"
#include "residuals/prior_error.h"
#include "residuals/robot_shift.h"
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
  group_loss_ = options.loss != LossType::kNone ? loss_.get() : nullptr;

  const std::vector<bool> uses_edges = UsesEdges(session, options.measurements);
  const double half_width = 0.5 * session.sensor.beam_width;
  // The edges carry the lag where it is estimated or given; elsewhere the
  // plain edge residual (no parameter that only ever stays constant).
  const bool with_lag = options.estimate_edge_lag || initial.edge_lag != 0.0;
  sigma_tcp_ = options.sigma_tcp;
  auto add = [this](Block b, ceres::CostFunction* cost, std::initializer_list<double*> parameters) {
    costs_.emplace_back(cost);
    b.measurement = b.cost = cost;
    for (double* p : parameters) b.parameters[b.num_parameters++] = p;
    blocks_.push_back(b);
  };
  // The last block added joins robot group `group` (a new one past the end).
  auto join = [this](size_t group, const RobotNoise& noise, const Eigen::Vector3d& flange) {
    if (group == robot_groups_.size()) robot_groups_.push_back({{}, noise, nullptr, nullptr});
    Block& b = blocks_.back();
    b.robot_group = static_cast<int>(group);
    b.flange_position = flange;
    robot_groups_[group].blocks.push_back(static_cast<int>(blocks_.size() - 1));
  };
  // The measurements of one stay of the robot (StayLengths) share its error:
  // one group per stay, made at its first measurement with robot noise.
  // Every block at once: at a million measurements the vectors' doublings
  // held 1.5 times their final size while they copied.
  size_t num_blocks = 1;  // A prior.
  for (size_t i = 0; i < session.observations.size(); ++i)
    num_blocks += uses_edges[i] ? session.observations[i].edges.size() : 1;
  blocks_.reserve(num_blocks);
  costs_.reserve(num_blocks);
  const std::vector<int> stays = StayLengths(session);
  size_t stay_begin = 0;
  int stay_group = -1;
  auto join_stay = [&](const RobotNoise& noise, const Eigen::Vector3d& flange) {
    if (stay_group < 0) stay_group = static_cast<int>(robot_groups_.size());
    join(stay_group, noise, flange);
  };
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
    const RobotNoise robot = session.RobotNoiseOf(o);
    const bool with_robot = options.robot_noise && !robot.IsZero();
    if (i == stay_begin + stays[stay_begin]) {
      stay_begin = i;
      stay_group = -1;
    }
    if (!uses_edges[i]) {
      b.size = 3;
      b.active = options.drop_point.empty() || !options.drop_point[i];
      add(b, TcpPointError::Create(rf, pf, *o.tcp_in_sensor, sigma_tcp_),
          {rotation_, position_, offsets_[k].data()});
      if (with_robot) join_stay(robot, pf);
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
        if (with_robot) join(robot_groups_.size(), robot, edge.base_from_flange->translation);
        continue;
      }
      if (with_lag) {
        auto* cost = new BeamEdgeLagError(rf, pf, edge.axes, beam, half_width, edge.scan,
                                          edge.blocked, options.sigma_edge);
        b.lag_edge = cost;
        add(b, cost, {rotation_, position_, offsets_[k].data(), &radii_[k], &edge_lag_});
        b.lag_edge = nullptr;
      } else {
        auto* cost =
            new BeamEdgeError(rf, pf, edge.axes, beam, half_width, edge.scan, options.sigma_edge);
        b.plain_edge = cost;
        add(b, cost, {rotation_, position_, offsets_[k].data(), &radii_[k]});
        b.plain_edge = nullptr;
      }
      if (with_robot) join_stay(robot, pf);
    }
  }
  // A group with edges carries the robot's error as an unknown; the others'
  // blocks mix their measurements (whitened at the initial values, and again
  // by Rewhiten()) over the group's parameter blocks: those of its longest
  // member, which every member's begin with (one tool).
  for (RobotGroup& group : robot_groups_) {
    const bool edges = std::any_of(group.blocks.begin(), group.blocks.end(), [&](int j) {
      return blocks_[j].edge >= 0 && !blocks_[j].latched;
    });
    if (edges) {
      group.shift = std::make_unique<RobotShift>();
      RobotShift& shift = *group.shift;
      const Block& first = blocks_[group.blocks[0]];
      shift.flange_rotation =
          session.observations[first.observation].base_from_flange.RotationMatrix();
      shift.tcp_in_flange = first.parameters[2];
      for (int j : group.blocks) {
        Block& b = blocks_[j];
        b.parameters[b.num_parameters++] = shift.u;
        costs_.emplace_back(new RobotShiftedCost(b.measurement, &shift.sqrt_covariance));
        b.cost = costs_.back().get();
      }
      UpdateShift(&shift, group.noise);
      continue;
    }
    std::vector<const ceres::CostFunction*> members;
    const Block* longest = &blocks_[group.blocks[0]];
    for (int j : group.blocks) {
      members.push_back(blocks_[j].measurement);
      if (blocks_[j].num_parameters > longest->num_parameters) longest = &blocks_[j];
    }
    group.rows = std::make_unique<CorrelatedGroup>(members);
    const std::array<double*, 6> parameters = longest->parameters;
    const int num_parameters = longest->num_parameters;
    for (size_t m = 0; m < group.blocks.size(); ++m) {
      Block& b = blocks_[group.blocks[m]];
      CHECK(std::equal(b.parameters.begin(), b.parameters.begin() + b.num_parameters,
                       parameters.begin()));
      b.parameters = parameters;
      b.num_parameters = num_parameters;
      costs_.emplace_back(new CorrelatedRowsCost(group.rows.get(), static_cast<int>(m), b.size));
      b.cost = costs_.back().get();
    }
    WhitenGroup(group);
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

// The robot's pose error in a measurement. The measurement depends on the
// flange and sensor poses only through H_S^-1 H_F, so moving the flange on
// the left by (dp, dtheta), (Exp(dtheta) R_F, p_F + dp), is moving the
// sensor instead: H_S^-1 H_F' = H_S'^-1 H_F for
//
//   R_S' = Exp(-dtheta) R_S,   p_S' = p_S - dp + [p_S - p_F]x dtheta
//
// (to first order; the flange's rotation about p_F moves p_S relative to it).
// With J_phi and J_p the measurement's derivatives by a left rotation phi of
// the sensor and by its position,
//
//   dr = -J_p dp + (J_p [p_S - p_F]x - J_phi) dtheta.
//
// J_phi is half the derivative by the tangent of ceres::EigenQuaternionManifold
// (its Plus turns by twice the tangent's length). For a located TCP this is
// RobotNoiseCovariance's R_S^T (dp - [R_F t]x dtheta) (tests), and the same
// holds for every edge residual, latched or not, without a model of its own.
// A latched edge's latency correction moves p_F by a fraction of a mm, which
// changes G by far less than the noise it carries.
Eigen::MatrixXd CalibrationProblem::RobotPoseJacobian(const Block& b) const {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  RowMajor d_rotation(b.size, 4), d_position(b.size, 3);
  std::array<double*, 6> jacobians{};
  jacobians[0] = d_rotation.data();
  jacobians[1] = d_position.data();
  Eigen::VectorXd r(b.size);
  CHECK(b.measurement->Evaluate(b.parameters.data(), r.data(), jacobians.data()));
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> plus;
  CHECK(quaternion_manifold_.PlusJacobian(rotation_, plus.data()));
  const Eigen::MatrixXd d_phi = 0.5 * d_rotation * plus;
  const Eigen::Vector3d lever = Eigen::Map<const Eigen::Vector3d>(position_) - b.flange_position;
  Eigen::Matrix3d cross;
  cross << 0, -lever.z(), lever.y(), lever.z(), 0, -lever.x(), -lever.y(), lever.x(), 0;
  Eigen::MatrixXd g(b.size, 6);
  g.leftCols(3) = -d_position;
  g.rightCols(3) = d_position * cross - d_phi;
  return g;
}

double CalibrationProblem::WhitenGroup(const RobotGroup& group) {
  const double sigma_rot = group.noise.sigma_rot_deg * kDegToRad;
  Eigen::Matrix<double, 6, 1> robot_variance;
  robot_variance << Eigen::Vector3d::Constant(group.noise.sigma_p * group.noise.sigma_p),
      Eigen::Vector3d::Constant(sigma_rot * sigma_rot);
  // The active blocks whiten together by W = Q^-1/2, Q = I + G Sigma G^T of
  // their measurements (each already whitened by the sensor's noise), the
  // symmetric root: any W with W Q W^T = I gives the likelihood, and each
  // block's rows of W r are N(0, I) for the outlier test; the symmetric one
  // keeps a gross error mostly in its own block, whatever the order. For a
  // stay of k located TCPs (G the same for all) it is w_i = (r_i - rbar) +
  // (I + k B)^-1/2 rbar, B = G Sigma G^T: the deviations from the stay's
  // mean as they are, the mean with the robot's share. A block left out is
  // whitened as the next one after the active blocks (the last rows of L^-1,
  // L L^T the Q of them and it): its error given theirs (a left-out locate
  // against its stay's others, whose mean pins the robot's error down;
  // against its marginal noise a gross error the size of the robot's would
  // pass).
  const CorrelatedGroup& rows = *group.rows;
  std::vector<int> active, left_out;  // Members (indices into group.blocks).
  std::vector<Eigen::MatrixXd> jacobians;
  int num_active_rows = 0;
  for (size_t m = 0; m < group.blocks.size(); ++m) {
    const Block& b = blocks_[group.blocks[m]];
    jacobians.push_back(RobotPoseJacobian(b));
    if (!b.active) {
      left_out.push_back(static_cast<int>(m));
      continue;
    }
    active.push_back(static_cast<int>(m));
    num_active_rows += b.size;
  }
  // G of the active members, then of `last` if any.
  auto stacked = [&](int last) {
    const int extra = last < 0 ? 0 : static_cast<int>(jacobians[last].rows());
    Eigen::MatrixXd g(num_active_rows + extra, 6);
    int row = 0;
    for (int m : active) {
      g.middleRows(row, jacobians[m].rows()) = jacobians[m];
      row += static_cast<int>(jacobians[m].rows());
    }
    if (last >= 0) g.bottomRows(extra) = jacobians[last];
    return g;
  };
  auto covariance = [&](const Eigen::MatrixXd& g) -> Eigen::MatrixXd {
    return Eigen::MatrixXd::Identity(g.rows(), g.rows()) +
           g * robot_variance.asDiagonal() * g.transpose();
  };
  // Scatters `local` (rows of member `to`, columns of the active members and
  // then of `last`) into the group's weights.
  Eigen::MatrixXd weights = Eigen::MatrixXd::Zero(rows.num_residuals(), rows.num_residuals());
  auto scatter = [&](const Eigen::MatrixXd& local, int local_row, int to, int last) {
    const int size = blocks_[group.blocks[to]].size;
    int column = 0;
    for (int m : active) {
      const int width = blocks_[group.blocks[m]].size;
      weights.block(rows.Row(to), rows.Row(m), size, width) =
          local.block(local_row, column, size, width);
      column += width;
    }
    if (last >= 0)
      weights.block(rows.Row(to), rows.Row(last), size, size) =
          local.block(local_row, column, size, size);
  };
  if (!active.empty()) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(covariance(stacked(-1)));
    const Eigen::MatrixXd w = eigen.operatorInverseSqrt();
    for (int a = 0, row = 0; a < static_cast<int>(active.size()); ++a) {
      scatter(w, row, active[a], -1);
      row += blocks_[group.blocks[active[a]]].size;
    }
  }
  for (int m : left_out) {
    const Eigen::MatrixXd q = covariance(stacked(m));
    const Eigen::MatrixXd l = q.llt().matrixL();
    const Eigen::MatrixXd inverse =
        l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(q.rows(), q.rows()));
    scatter(inverse, num_active_rows, m, m);
  }
  const double change = (weights - rows.weights()).norm() / rows.weights().norm();
  group.rows->SetWeights(std::move(weights));
  return change;
}

double CalibrationProblem::UpdateShift(RobotShift* shift, const RobotNoise& noise) {
  // RobotNoiseCovariance in {B} (R_S = I), at the tool's offset now. Its
  // symmetric root: with sigma_p = 0 it is singular (no error along the
  // tool), where a Cholesky factor does not exist.
  const Eigen::Matrix3d covariance =
      RobotNoiseCovariance(noise, Eigen::Matrix3d::Identity(), shift->flange_rotation,
                           Eigen::Map<const Eigen::Vector3d>(shift->tcp_in_flange));
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  const Eigen::Matrix3d root = eigen.eigenvectors() *
                               eigen.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
                               eigen.eigenvectors().transpose();
  const double before = shift->sqrt_covariance.norm();
  const double change =
      before > 0.0 ? (root - shift->sqrt_covariance).norm() / before : (root.norm() > 0.0 ? 1 : 0);
  shift->sqrt_covariance = root;
  return change;
}

double CalibrationProblem::Rewhiten() {
  double change = 0.0;
  for (RobotGroup& group : robot_groups_)
    change = std::max(
        change, group.shift ? UpdateShift(group.shift.get(), group.noise) : WhitenGroup(group));
  return change;
}

bool CalibrationProblem::has_robot_shifts() const {
  return std::any_of(robot_groups_.begin(), robot_groups_.end(),
                     [](const RobotGroup& g) { return g.shift != nullptr; });
}

double CalibrationProblem::RobotShiftSquaredNorm() const {
  double sum = 0.0;
  for (const RobotGroup& group : robot_groups_)
    if (group.shift) sum += Eigen::Map<const Eigen::Vector3d>(group.shift->u).squaredNorm();
  return sum;
}

Status CalibrationProblem::FitRobotShifts() {
  if (!has_robot_shifts()) return Status::Ok();
  for (double* block : estimated_blocks_) problem_->SetParameterBlockConstant(block);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_SCHUR;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, problem_.get(), &summary);
  for (double* block : estimated_blocks_) problem_->SetParameterBlockVariable(block);
  if (summary.termination_type == ceres::FAILURE)
    return Status::NotConverged("fitting the robot's errors failed: " + summary.message);
  return Status::Ok();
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
  group_costs_.clear();
  group_losses_.clear();

  // The sensor pose blocks exist even without residuals, so that the layout
  // of estimated_blocks() never changes.
  problem_->AddParameterBlock(rotation_, 4, &quaternion_manifold_);
  problem_->AddParameterBlock(position_, 3);
  for (RobotGroup& group : robot_groups_)
    if (group.shift)
      group.shift->prior_id =
          problem_->AddResidualBlock(&group.shift->prior, nullptr, group.shift->u);

  const size_t num_tools = tool_names_.size();
  std::vector<bool> tool_used(num_tools, false), tool_has_edges(num_tools, false);
  std::vector<bool> observation_used;
  for (size_t i = 0, end = 0; i < blocks_.size(); ++i) {
    Block& b = blocks_[i];
    if (i >= end && b.edge >= 0) {
      // The run of edges of one observation from here, which joins one block.
      for (end = i + 1; end < blocks_.size() && blocks_[end].observation == b.observation &&
                        blocks_[end].edge >= 0 && !blocks_[end].prior;)
        ++end;
      if (!AddEdgeGroup(i, end)) end = i;
    }
    if (i >= end) {
      b.id = nullptr;
      if (!b.active) continue;
      b.id = problem_->AddResidualBlock(b.cost, b.prior ? nullptr : loss_.get(),
                                        b.parameters.data(), b.num_parameters);
    }
    if (!b.active || b.prior) continue;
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

bool CalibrationProblem::AddEdgeGroup(size_t begin, size_t end) {
  std::vector<const BeamEdgeError*> plain;
  std::vector<const BeamEdgeLagError*> lag;
  std::vector<Block*> members;
  for (size_t i = begin; i < end; ++i) {
    Block& b = blocks_[i];
    // A cost of its own: an edge wrapped by a robot group, or latched.
    if (b.cost != (b.plain_edge ? static_cast<const ceres::CostFunction*>(b.plain_edge)
                                : static_cast<const ceres::CostFunction*>(b.lag_edge)) ||
        !b.cost)
      return false;
    if (!b.active) continue;
    members.push_back(&b);
    if (b.plain_edge) plain.push_back(b.plain_edge);
    if (b.lag_edge) lag.push_back(b.lag_edge);
  }
  // One edge is its own block; mixed kinds do not occur (one lag choice per
  // problem) and are left to the edges' blocks.
  if (members.size() < 2 || (!plain.empty() && !lag.empty())) return false;
  for (size_t i = begin; i < end; ++i) blocks_[i].id = nullptr;
  auto group = plain.empty() ? std::make_unique<EdgeGroupCost>(lag, &group_loss_)
                             : std::make_unique<EdgeGroupCost>(std::move(plain), &group_loss_);
  group_losses_.push_back(std::make_unique<GroupLoss>(group.get()));
  const Block& first = *members[0];
  const ceres::ResidualBlockId id = problem_->AddResidualBlock(
      group.get(), group_losses_.back().get(), first.parameters.data(), first.num_parameters);
  group_costs_.push_back(std::move(group));
  for (Block* b : members) b->id = id;
  return true;
}

void CalibrationProblem::SetLoss(LossType type, double scale) {
  loss_->Reset(MakeLoss(type, scale), ceres::TAKE_OWNERSHIP);
  group_loss_ = type != LossType::kNone ? loss_.get() : nullptr;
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
  if (!changed) return;
  Build();
  // A robot group whitens its active blocks together.
  Rewhiten();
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

std::vector<int> StayLengths(const Session& session) {
  const auto same_stay = [&](size_t i, size_t j) {
    const Observation& a = session.observations[i];
    const Observation& b = session.observations[j];
    const RobotNoise ra = session.RobotNoiseOf(a), rb = session.RobotNoiseOf(b);
    return a.tool == b.tool && a.base_from_flange.translation == b.base_from_flange.translation &&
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

}  // namespace beamcal
