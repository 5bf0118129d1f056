#include "estimator/tool_check.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>

#include "ceres/normal_prior.h"
#include "core/option_check.h"
#include "estimator/calibration_problem.h"
#include "estimator/chi_square.h"
#include "estimator/edge_points.h"
#include "estimator/tool_check_advice.h"
#include "estimator/tool_check_noise.h"
#include "estimator/tool_check_state.h"
#include "residuals/correlated_rows_cost.h"
#include "residuals/point_error.h"
#include "residuals/shifted_point_error.h"

namespace beamcal {

ToolCheckOptions::ToolCheckOptions() {
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = 50;
  solver.function_tolerance = 1e-14;
  solver.parameter_tolerance = 1e-14;
  solver.gradient_tolerance = 1e-16;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
}

Status ToolCheckOptions::Check() const {
  std::string solver_error;
  return OptionCheck("ToolCheckOptions")
      .Greater("tolerance_mm", tolerance_mm, 0.0)
      .That(std::isfinite(tolerance_mm), "tolerance_mm", "must be finite")
      .Greater("alpha", alpha, 0.0)
      .Less("alpha", alpha, 1.0)
      .Greater("rank_tolerance", rank_tolerance, 0.0)
      .Less("rank_tolerance", rank_tolerance, 1.0)
      .That(solver.IsValid(&solver_error), "solver", solver_error);
}

namespace {

// One check observation as the residual needs it.
struct CheckPoint {
  int tool = 0;  // Index into the report's tools.
  Pose base_from_flange;
  Eigen::Vector3d tcp_in_sensor;
};

// Consecutive points [begin, begin + count) of one stay of the robot
// (StayLengths): one tool, one logged pose, one robot error.
struct Stay {
  int begin = 0;
  int count = 1;
  RobotNoise robot;
};

// The check's least-squares problem for a given sensor basis B.
class CheckProblem {
 public:
  // `stays` (all points, in order) carry the robot's pose noise; empty: the
  // sensor's noise alone. A stay without robot noise is its points one by
  // one, exactly as without stays.
  CheckProblem(const StoredState& state, const std::vector<CheckPoint>& points,
               const std::vector<int>& tool_x_index, const Eigen::Vector3d& sigma,
               const Eigen::MatrixXd& sensor_basis, const std::vector<Stay>& stays = {})
      : problem_(std::make_unique<ceres::Problem>()),
        x_(state.x0.data(), state.x0.data() + state.x0.size()),
        shifts_(tool_x_index.size() * 3, 0.0),
        z_(sensor_basis.cols(), 0.0),
        sigma_(sigma),
        sensor_rotation_(state.rotation.toRotationMatrix()),
        tool_x_index_(tool_x_index) {
    const int n = static_cast<int>(x_.size());
    blocks_.push_back(x_.data());
    for (size_t k = 0; k < tool_x_index.size(); ++k) blocks_.push_back(&shifts_[3 * k]);
    if (!z_.empty()) blocks_.push_back(z_.data());
    auto params_of = [&](const CheckPoint& p) {
      std::vector<double*> params = {x_.data(), &shifts_[3 * p.tool]};
      if (!z_.empty()) params.push_back(z_.data());
      return params;
    };
    auto add_point = [&](const CheckPoint& p) {
      data_blocks_.push_back(problem_->AddResidualBlock(
          ShiftedPointError::Create(p.base_from_flange, p.tcp_in_sensor, sigma, state.rotation, n,
                                    tool_x_index[p.tool], sensor_basis),
          nullptr, params_of(p)));
    };
    if (stays.empty()) {
      for (const CheckPoint& p : points) add_point(p);
    }
    for (const Stay& stay : stays) {
      if (stay.robot.IsZero()) {
        for (int i = stay.begin; i < stay.begin + stay.count; ++i) add_point(points[i]);
        continue;
      }
      // Members in mm (sigma 1): the stay's whitening carries all the noise.
      // One block of all the stay's rows (CorrelatedGroup's W r).
      const CheckPoint& first = points[stay.begin];
      Group g{stay, first.tool, first.base_from_flange.RotationMatrix(), {}, nullptr};
      std::vector<const ceres::CostFunction*> members;
      for (int i = stay.begin; i < stay.begin + stay.count; ++i) {
        g.members.emplace_back(ShiftedPointError::Create(
            points[i].base_from_flange, points[i].tcp_in_sensor, Eigen::Vector3d::Ones(),
            state.rotation, n, tool_x_index[points[i].tool], sensor_basis));
        members.push_back(g.members.back().get());
      }
      g.rows = std::make_unique<CorrelatedGroup>(members);
      groups_.push_back(std::move(g));
      Whiten(&groups_.back());
      const CorrelatedGroup& rows = *groups_.back().rows;
      data_blocks_.push_back(problem_->AddResidualBlock(
          new CorrelatedRowsCost(&rows, 0, rows.num_residuals()), nullptr, params_of(first)));
    }
    // The prior: S (x_free - x0_free); constant entries have zero columns
    // and are held by the manifold.
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(state.num_free, n);
    a.leftCols(state.num_free) = state.sqrt_information;
    problem_->AddResidualBlock(new ceres::NormalPrior(a, state.x0), nullptr, x_.data());
    if (state.num_free < n) {
      std::vector<int> constant;
      for (int i = state.num_free; i < n; ++i) constant.push_back(i);
      problem_->SetManifold(x_.data(), new ceres::SubsetManifold(n, constant));
    }
  }

  // With robot noise the whitening depends on the tool offset (the lever
  // arm of the rotation noise): solve, re-whiten at the offset now, and solve
  // again until the weights settle. Shifts are small against the tool's
  // length, so one pass changes them by about |d| / |t| and the next by its
  // square; without robot noise there is one solve.
  Status Solve(const ceres::Solver::Options& options) {
    constexpr int kMaxRewhitening = 10;
    constexpr double kSettled = 1e-10;  // Relative change of the weights.
    for (int pass = 0;; ++pass) {
      ceres::Solver::Summary summary;
      ceres::Solve(options, problem_.get(), &summary);
      // A re-solve starts at the last solution, where a small change of the
      // weights may leave Ceres no step whose predicted decrease exceeds
      // roundoff: it stops with FAILURE (invalid steps) where it started,
      // which is then the solution.
      const bool stuck_at_start = pass > 0 && summary.termination_type == ceres::FAILURE &&
                                  summary.final_cost <= summary.initial_cost;
      if ((!summary.IsSolutionUsable() && !stuck_at_start) || !AllFinite())
        return Status::NotConverged("the check's solve did not converge: " + summary.BriefReport() +
                                    " (" + summary.message + ")");
      if (groups_.empty()) return Status::Ok();
      double change = 0.0;
      for (Group& g : groups_) change = std::max(change, Whiten(&g));
      if (change < kSettled) return Status::Ok();
      if (pass == kMaxRewhitening)
        return Status::NotConverged("the check's robot-noise weights did not settle in " +
                                    std::to_string(kMaxRewhitening) + " passes");
    }
  }

  // The covariance of every tangent coordinate (x's free entries, each
  // tool's shift, z), from J^T J with the prior.
  StatusOr<Eigen::MatrixXd> Covariance() {
    const Eigen::MatrixXd information = Information(false);
    Eigen::LDLT<Eigen::MatrixXd> ldlt(information);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0))
      return Status::Unobservable("the check does not determine the shifts");
    const Eigen::MatrixXd covariance =
        ldlt.solve(Eigen::MatrixXd::Identity(information.rows(), information.cols()));
    if (!covariance.allFinite())
      return Status::NotConverged("the check's covariance is not finite");
    return covariance;
  }

  // J^T J in the tangent space of blocks_ (data only: no prior rows).
  Eigen::MatrixXd Information(bool data_only) {
    ceres::Problem::EvaluateOptions evaluate;
    evaluate.parameter_blocks = blocks_;
    if (data_only) evaluate.residual_blocks = data_blocks_;
    ceres::CRSMatrix j;
    problem_->Evaluate(evaluate, nullptr, nullptr, nullptr, &j);
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(j.num_rows, j.num_cols);
    for (int r = 0; r < j.num_rows; ++r)
      for (int k = j.rows[r]; k < j.rows[r + 1]; ++k) dense(r, j.cols[k]) = j.values[k];
    return dense.transpose() * dense;
  }

  // The chi-square of the fit: twice the cost, prior rows included.
  double ChiSquare() {
    double cost = 0.0;
    problem_->Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
    return 2.0 * cost;
  }

  const std::vector<double>& x() const { return x_; }
  Eigen::Vector3d Shift(int tool) const { return Eigen::Vector3d(&shifts_[3 * tool]); }
  Eigen::VectorXd Z() const {
    return Eigen::Map<const Eigen::VectorXd>(z_.data(), static_cast<Eigen::Index>(z_.size()));
  }

 private:
  // One stay with robot noise: its members and their whitening, which its
  // cost reads.
  struct Group {
    Stay stay;
    int tool = 0;
    Eigen::Matrix3d flange_rotation;
    std::vector<std::unique_ptr<ceres::CostFunction>> members;
    std::unique_ptr<CorrelatedGroup> rows;
  };

  // The stay's weights at the current tool offset (the estimate of the
  // offset now, x's plus the shift) and the stored sensor rotation (the
  // check's sensor shift is far too small to turn the noise). Returns their
  // change relative to their norm.
  double Whiten(Group* g) {
    const int k = tool_x_index_[g->tool];
    const Eigen::Vector3d offset = Eigen::Vector3d(&x_[k]) + Shift(g->tool);
    const Eigen::MatrixXd w = StayWhitening(StayCovariance(
        sigma_, g->stay.robot, sensor_rotation_, g->flange_rotation, offset, g->stay.count));
    const Eigen::MatrixXd& before = g->rows->weights();
    const double change = before.size() == 0 ? 1.0 : (w - before).norm() / before.norm();
    g->rows->SetWeights(w);
    return change;
  }

  bool AllFinite() const {
    for (double v : x_)
      if (!std::isfinite(v)) return false;
    for (double v : shifts_)
      if (!std::isfinite(v)) return false;
    for (double v : z_)
      if (!std::isfinite(v)) return false;
    return true;
  }

  std::unique_ptr<ceres::Problem> problem_;
  std::vector<double> x_, shifts_, z_;
  std::vector<double*> blocks_;
  std::vector<ceres::ResidualBlockId> data_blocks_;
  Eigen::Vector3d sigma_;
  Eigen::Matrix3d sensor_rotation_;
  std::vector<int> tool_x_index_;
  std::vector<Group> groups_;
};

// Everything a check needs from its session, validated.
struct CheckInput {
  StoredState state;
  std::vector<std::string> tools;  // Checked tools, in session order.
  std::vector<int> tool_x_index;
  std::vector<CheckPoint> points;
  std::vector<Stay> stays;  // All points, in order (robot noise 0 where none).
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();
  double sensor_radius = 105.0;  // Lever length that scales rotations, mm.
  std::vector<std::string> warnings;
};

StatusOr<CheckInput> ReadCheckInput(const CalibrationResult& calibration, const Session& check,
                                    bool need_tcp, const ToolCheckOptions& options) {
  StatusOr<StoredState> state = ReadStoredState(calibration);
  if (!state.ok()) return state.status().WithPrefix(options.calibration_name);
  CheckInput in;
  in.state = std::move(*state);
  in.sensor_radius = check.sensor.sensing_diameter / 2.0;
  const std::string& session = options.session_name;
  if (check.observations.empty())
    return Status::InvalidInput(session + ": observations: the check has none");
  for (size_t i = 0; i < check.observations.size(); ++i) {
    const Observation& o = check.observations[i];
    const std::string where =
        session + ": observations[" + std::to_string(i) + "] (id \"" + o.id + "\")";
    const int x_index = in.state.ToolIndex(o.tool);
    const auto& undetermined = in.state.undetermined_tools;
    if (std::find(undetermined.begin(), undetermined.end(), o.tool) != undetermined.end())
      return Status::Unobservable(options.calibration_name + ": the calibration does not " +
                                  "determine the offset of tool \"" + o.tool +
                                  "\" (its covariance is null): a check cannot compare against "
                                  "it; recalibrate it");
    if (x_index < 0)
      return Status::InvalidInput(where + ": tool: \"" + o.tool + "\" is not a tool of " +
                                  options.calibration_name);
    auto it = std::find(in.tools.begin(), in.tools.end(), o.tool);
    if (it == in.tools.end()) {
      in.tools.push_back(o.tool);
      in.tool_x_index.push_back(x_index);
      it = in.tools.end() - 1;
    }
    CheckPoint p;
    p.tool = static_cast<int>(it - in.tools.begin());
    p.base_from_flange = o.base_from_flange;
    if (o.tcp_in_sensor) {
      p.tcp_in_sensor = *o.tcp_in_sensor;
    } else if (!need_tcp) {
      p.tcp_in_sensor.setZero();  // The prediction needs only the pose.
    } else {
      const Tool* tool = check.FindTool(o.tool);
      const std::optional<Eigen::Vector3d> fitted =
          tool ? FitTcpToEdges(o, check.sensor, tool->radius) : std::nullopt;
      if (!fitted)
        return Status::InvalidInput(where + ": tcp_S: missing, and the edges do not fix the TCP");
      p.tcp_in_sensor = *fitted;
    }
    in.points.push_back(p);
  }
  // Consecutive locates at one logged pose of one tool share the robot's
  // error (the paper's sensor moves its beams about a robot standing still).
  const std::vector<int> stays = StayLengths(check);
  for (int i = 0; i < static_cast<int>(stays.size()); i += stays[i])
    in.stays.push_back({i, stays[i], check.RobotNoiseOf(check.observations[i])});
  return in;
}

// The noise of a located coordinate: the check session's, else the
// calibration's own residual level (with a warning).
StatusOr<Eigen::Vector3d> CheckSigma(const CalibrationResult& calibration, const Session& check,
                                     std::vector<std::string>* warnings) {
  if (std::optional<Eigen::Vector3d> sigma = check.sensor.TcpSigma()) return *sigma;
  const ResidualSummary& r = calibration.residuals;
  if (r.count > calibration.rank && r.rms > 0.0) {
    // rms is over all components; the unbiased level divides by m - n.
    const double sigma = r.rms * std::sqrt(double(r.count) / double(r.count - calibration.rank));
    std::ostringstream w;
    w << "the check session gives no sensor.sigma_tcp: the calibration's residual level, " << sigma
      << " mm, is used as the noise of a located coordinate";
    warnings->push_back(w.str());
    return Eigen::Vector3d(Eigen::Vector3d::Constant(sigma));
  }
  return Status::InvalidInput(
      "sensor.sigma_tcp: the check session gives no noise level and the calibration has no "
      "residuals to take it from");
}

// Orthonormal basis of the eigenvectors of a symmetric matrix whose
// eigenvalues exceed `floor`.
Eigen::MatrixXd DeterminedDirections(const Eigen::MatrixXd& schur, double floor) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(0.5 * (schur + schur.transpose()));
  std::vector<int> keep;
  for (int i = 0; i < schur.rows(); ++i)
    if (eigen.eigenvalues()(i) > floor) keep.push_back(i);
  Eigen::MatrixXd basis(schur.rows(), keep.size());
  for (size_t k = 0; k < keep.size(); ++k) basis.col(k) = eigen.eigenvectors().col(keep[k]);
  return basis;
}

// Schur complement of the columns `target` of `information` given `nuisance`.
Eigen::MatrixXd Schur(const Eigen::MatrixXd& i_tt, const Eigen::MatrixXd& i_tn,
                      const Eigen::MatrixXd& i_nn) {
  return i_tt - i_tn * i_nn.ldlt().solve(i_tn.transpose());
}

// The sensor shifts the check tells from the tool shifts (DESIGN.md: judged
// from the geometry at the stored state, scale-free): first the sensor
// position's directions given the tool shifts (none with one flange
// orientation: then the sensor is not tested), then the rotation's given
// both. Returns B (6 x r), rotation rows first, in radians and mm. The
// sensor's noise alone weighs the points here, robot pose noise or not: the
// robot's share is positive semidefinite beside a positive definite sensor
// share, so it changes no direction's rank, only the margin, and the tested
// directions stay a matter of the poses (and robot noise 0 the same).
Eigen::MatrixXd SensorBasis(const CheckInput& in, double rank_tolerance) {
  CheckProblem full(in.state, in.points, in.tool_x_index, in.sigma,
                    Eigen::MatrixXd::Identity(6, 6));
  const Eigen::MatrixXd info = full.Information(true);
  const int nd = 3 * static_cast<int>(in.tools.size());
  // Scale the rotation columns by 1/L (the variable L dtheta is in mm).
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(nd + 6);
  scale.segment<3>(nd).setConstant(1.0 / in.sensor_radius);
  const Eigen::MatrixXd i =
      scale.asDiagonal() * info.bottomRightCorner(nd + 6, nd + 6) * scale.asDiagonal();
  const Eigen::MatrixXd i_dd = i.topLeftCorner(nd, nd);
  const double floor =
      rank_tolerance * rank_tolerance *
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(i_dd).eigenvalues().maxCoeff();
  const Eigen::MatrixXd bp = DeterminedDirections(
      Schur(i.block(nd + 3, nd + 3, 3, 3), i.block(nd + 3, 0, 3, nd), i_dd), floor);
  if (bp.cols() == 0) return Eigen::MatrixXd(6, 0);
  // Nuisance for the rotation: the tool shifts and the determined position.
  Eigen::MatrixXd t(nd + 6, nd + bp.cols());
  t.setZero();
  t.topLeftCorner(nd, nd).setIdentity();
  t.block(nd + 3, nd, 3, bp.cols()) = bp;
  const Eigen::MatrixXd i_nn = t.transpose() * i * t;
  const Eigen::MatrixXd i_rn = i.block(nd, 0, 3, nd + 6) * t;
  const Eigen::MatrixXd br = DeterminedDirections(Schur(i.block(nd, nd, 3, 3), i_rn, i_nn), floor);
  Eigen::MatrixXd basis = Eigen::MatrixXd::Zero(6, bp.cols() + br.cols());
  basis.block(3, 0, 3, bp.cols()) = bp;
  basis.block(0, bp.cols(), 3, br.cols()) = br / in.sensor_radius;
  return basis;
}

// The calibration now: each checked tool's offset_now, the sensor shifted
// if it moved, the rest as stored: w = x0 + M shift, shift = (d, z) of the
// model used. Its error is (x0 - x) + M (shift^ - shift), the stored error
// plus the check's, which are correlated: with C = H^-1 the check's
// covariance over (x, shift), Cov(x0 - x, shift^ - shift) = C_x,shift, so
//   Cov(w) = Sigma + M C_ss M^T + C_xs M^T + M C_sx
// (docs/CHECK.md). Writing the posterior covariance with the stored values
// instead would claim the check's precision for values it did not change.
CalibrationResult UpdatedCalibration(const CalibrationResult& stored, const CheckInput& in,
                                     const ToolCheckReport& report, const Eigen::MatrixXd& basis,
                                     const Eigen::MatrixXd& covariance, const Eigen::VectorXd& z) {
  CalibrationResult c = stored;
  const int n = in.state.num_free, ns = static_cast<int>(covariance.rows()) - n;
  const int nz = static_cast<int>(basis.cols());
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n, ns);
  for (size_t k = 0; k < in.tools.size(); ++k)
    if (in.tool_x_index[k] < n) m.block(in.tool_x_index[k], 3 * k, 3, 3).setIdentity();
  if (nz > 0) m.block(0, ns - nz, 6, nz) = basis;
  const Eigen::MatrixXd c_xs = covariance.topRightCorner(n, ns);
  const Eigen::MatrixXd cov = in.state.covariance +
                              m * covariance.bottomRightCorner(ns, ns) * m.transpose() +
                              c_xs * m.transpose() + m * c_xs.transpose();
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      c.covariance(in.state.stored_index[i], in.state.stored_index[j]) = cov(i, j);
  for (int k = 0; k < 3; ++k) {
    c.sensor_rot_sigma_deg[k] = std::sqrt(cov(k, k)) * kRadToDeg;
    c.sensor_p_sigma[k] = std::sqrt(cov(3 + k, 3 + k));
  }
  if (nz > 0) {
    const Eigen::VectorXd s = basis * z;
    c.base_from_sensor.rotation =
        Eigen::Quaterniond(ExpSO3(s.head<3>()) * stored.base_from_sensor.RotationMatrix());
    c.base_from_sensor.translation += s.tail<3>();
  }
  for (const ToolShiftResult& t : report.tools) {
    for (ToolResult& tool : c.tools) {
      if (tool.name != t.name) continue;
      tool.offset = t.offset_now;
      const int x = in.state.ToolIndex(t.name);
      if (x < n)
        for (int k = 0; k < 3; ++k) tool.sigma[k] = std::sqrt(cov(x + k, x + k));
    }
  }
  c.truth_error.reset();
  c.per_observation.clear();
  c.warnings.push_back("tool offsets updated by beamcal check (" + report.verdict + ")");
  return c;
}

// The fit with the sensor free in the tested directions `basis`, and the
// sensor's chi-square test; with no tested direction, "not-tested".
Status TestSensor(const CheckInput& in, const Eigen::MatrixXd& basis,
                  const ToolCheckOptions& options, std::unique_ptr<CheckProblem>* free,
                  Eigen::MatrixXd* free_cov, SensorShiftResult* s) {
  s->verdict = "not-tested";
  if (basis.cols() == 0) return Status::Ok();
  *free = std::make_unique<CheckProblem>(in.state, in.points, in.tool_x_index, in.sigma, basis,
                                         in.stays);
  BEAMCAL_RETURN_IF_ERROR((*free)->Solve(options.solver));
  StatusOr<Eigen::MatrixXd> c = (*free)->Covariance();
  if (!c.ok()) return c.status();
  *free_cov = *c;
  const int nz = static_cast<int>(basis.cols());
  const Eigen::VectorXd z = (*free)->Z();
  const Eigen::MatrixXd cz = free_cov->bottomRightCorner(nz, nz);
  s->tested = true;
  s->dof = nz;
  s->chi2 = z.dot(cz.ldlt().solve(z));
  s->p_value = ChiSquareSurvival(s->chi2, nz);
  s->verdict = s->p_value < options.alpha ? "moved" : "unchanged";
  const Eigen::VectorXd shift = basis * z;
  s->shift_p_mm = shift.tail<3>();
  if (basis.topRows<3>().norm() > 0.0) s->shift_rot_deg = shift.head<3>() * kRadToDeg;
  return Status::Ok();
}

// Each checked tool's shift from `fit` and its chi-square against the
// marginal covariance (the block of `covariance` after x's free entries).
std::vector<ToolShiftResult> ToolShifts(const CheckInput& in, const CheckProblem& fit,
                                        const Eigen::MatrixXd& covariance) {
  std::vector<ToolShiftResult> tools;
  const int n = in.state.num_free;
  for (size_t k = 0; k < in.tools.size(); ++k) {
    ToolShiftResult t;
    t.name = in.tools[k];
    t.offset_before = in.state.x0.segment<3>(in.tool_x_index[k]);
    t.shift_mm = fit.Shift(static_cast<int>(k));
    t.offset_now = t.offset_before + t.shift_mm;
    t.covariance = covariance.block<3, 3>(n + 3 * k, n + 3 * k);
    t.chi2 = t.shift_mm.dot(t.covariance.ldlt().solve(t.shift_mm));
    t.p_value = ChiSquareSurvival(t.chi2, 3);
    tools.push_back(t);
  }
  return tools;
}

}  // namespace

StatusOr<ToolCheckReport> CheckTools(const CalibrationResult& calibration, const Session& check,
                                     const ToolCheckOptions& options) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  StatusOr<CheckInput> input = ReadCheckInput(calibration, check, true, options);
  if (!input.ok()) return input.status();
  CheckInput& in = *input;
  StatusOr<Eigen::Vector3d> sigma = CheckSigma(calibration, check, &in.warnings);
  if (!sigma.ok()) return sigma.status().WithPrefix(options.session_name);
  in.sigma = *sigma;

  ToolCheckReport report;
  report.tolerance_mm = options.tolerance_mm;
  report.alpha = options.alpha;
  report.warnings = in.warnings;
  report.sigma_tcp_mm = in.sigma.maxCoeff();

  // The sensor held as stored (the tools' test when the sensor did not move).
  CheckProblem held(in.state, in.points, in.tool_x_index, in.sigma, Eigen::MatrixXd(6, 0),
                    in.stays);
  Status solved = held.Solve(options.solver);
  if (!solved.ok()) return solved;
  StatusOr<Eigen::MatrixXd> held_cov = held.Covariance();
  if (!held_cov.ok()) return held_cov.status();

  // The sensor free where the check can tell it from the tools.
  const Eigen::MatrixXd basis = SensorBasis(in, options.rank_tolerance);
  std::unique_ptr<CheckProblem> free;
  Eigen::MatrixXd free_cov;
  solved = TestSensor(in, basis, options, &free, &free_cov, &report.sensor);
  if (!solved.ok()) return solved;

  const bool moved = report.sensor.verdict == "moved";
  CheckProblem& chosen = moved ? *free : held;
  const Eigen::MatrixXd& cov = moved ? free_cov : *held_cov;
  report.tools = ToolShifts(in, chosen, cov);
  const int dof = 3 * static_cast<int>(in.points.size() - in.tools.size()) -
                  (moved ? static_cast<int>(basis.cols()) : 0);
  bool robot_declared = false;
  for (const Stay& s : in.stays) robot_declared = robot_declared || !s.robot.IsZero();
  double arm = 0.0;
  for (size_t k = 0; k < in.tools.size(); ++k)
    arm = std::max(arm, in.state.x0.segment<3>(in.tool_x_index[k]).norm());
  if (std::optional<std::string> w =
          MisfitWarning(chosen.ChiSquare(), dof, in.sigma.maxCoeff(), arm, robot_declared))
    report.warnings.push_back(*w);
  JudgeToolCheck(options, &report);
  report.updated =
      UpdatedCalibration(calibration, in, report, moved ? basis : Eigen::MatrixXd(6, 0), cov,
                         moved ? free->Z() : Eigen::VectorXd());
  return report;
}

StatusOr<ToolCheckPrediction> PredictToolCheck(const CalibrationResult& calibration,
                                               const Session& check,
                                               const Eigen::Vector3d& sigma_tcp,
                                               const ToolCheckOptions& options) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  StatusOr<CheckInput> input = ReadCheckInput(calibration, check, false, options);
  if (!input.ok()) return input.status();
  CheckInput& in = *input;
  in.sigma = sigma_tcp;
  // At the stored state with no shift: the covariance the check would have.
  CheckProblem held(in.state, in.points, in.tool_x_index, in.sigma, Eigen::MatrixXd(6, 0),
                    in.stays);
  StatusOr<Eigen::MatrixXd> cov = held.Covariance();
  if (!cov.ok()) return cov.status();
  ToolCheckPrediction p;
  p.tools = in.tools;
  for (size_t k = 0; k < in.tools.size(); ++k)
    p.shift_covariance.push_back(
        cov->block<3, 3>(in.state.num_free + 3 * k, in.state.num_free + 3 * k));
  p.sensor_rank = static_cast<int>(SensorBasis(in, options.rank_tolerance).cols());
  p.sensor_tested = p.sensor_rank > 0;
  return p;
}

double ToolCheckPrediction::Power(int tool, const Eigen::Vector3d& shift_mm, double alpha) const {
  const Eigen::Matrix3d& c = shift_covariance.at(tool);
  return ChiSquarePower(3, shift_mm.dot(c.ldlt().solve(shift_mm)), alpha);
}

double ToolCheckPrediction::WorstCasePower(int tool, double size_mm, double alpha) const {
  const double largest =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(shift_covariance.at(tool)).eigenvalues()(2);
  return ChiSquarePower(3, size_mm * size_mm / largest, alpha);
}

}  // namespace beamcal
