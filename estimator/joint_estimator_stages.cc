#include "estimator/joint_estimator_stages.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/text.h"
#include "estimator/chi_square.h"
#include "estimator/closed_form.h"
#include "estimator/covariance.h"
#include "estimator/fit_report.h"
#include "estimator/fixed_beam_classic.h"
#include "glog/logging.h"

namespace beamcal {
namespace {

const char* MethodOf(const JointEstimatorOptions& options) {
  return options.measurements == MeasurementKind::kEdges ? "joint-edges" : "joint";
}

// The largest whitened RMS a fit with `dof` degrees of freedom may leave
// with the noise known: options.max_whitened_rms, or less where the
// chi-square of the fit would be beyond its 1 - misfit_probability quantile.
double MaxFitRms(const JointEstimatorOptions& options, int dof) {
  if (dof <= 0) return options.max_whitened_rms;
  return std::min(options.max_whitened_rms,
                  std::sqrt(ChiSquareInverseCdf(1.0 - options.misfit_probability, dof) / dof));
}

// Robust noise scale (1.4826 x median absolute value) of the whitened
// residual components of the blocks selected by `pick`.
template <typename Pick>
double RobustScale(const std::vector<CalibrationProblem::Block>& blocks,
                   const BlockVectors& residuals, Pick pick) {
  std::vector<double> values;
  for (size_t b = 0; b < blocks.size(); ++b)
    if (pick(blocks[b]))
      for (int i = 0; i < residuals[b].size(); ++i) values.push_back(std::abs(residuals[b](i)));
  if (values.empty()) return 1.0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  const double scale = 1.4826 * values[values.size() / 2];
  return scale > 0.0 ? scale : 1.0;
}

// Outlier masks: blocks of `problem` (left out or not) whose whitened squared
// norm at its values exceeds the chi-square quantile of their size.
void FindOutliers(const Session& session, const CalibrationProblem& problem, double probability,
                  std::vector<bool>* drop_point, std::vector<std::vector<bool>>* drop_edge) {
  const BlockVectors residuals = problem.BlockResiduals();
  const double limit_point = ChiSquareQuantile(3, 1.0 - probability);
  const double limit_edge = ChiSquareQuantile(1, 1.0 - probability);
  drop_point->assign(session.observations.size(), false);
  drop_edge->resize(session.observations.size());
  for (size_t i = 0; i < session.observations.size(); ++i)
    (*drop_edge)[i].assign(session.observations[i].edges.size(), false);
  for (size_t b = 0; b < problem.blocks().size(); ++b) {
    const CalibrationProblem::Block& block = problem.blocks()[b];
    if (block.prior) continue;
    const double sq = residuals[b].squaredNorm();
    if (block.edge < 0) {
      (*drop_point)[block.observation] = sq > limit_point;
    } else {
      (*drop_edge)[block.observation][block.edge] = sq > limit_edge;
    }
  }
}

bool IsOutlier(const JointState& state, size_t i) {
  return state.drop_point[i] || std::any_of(state.drop_edge[i].begin(), state.drop_edge[i].end(),
                                            [](bool b) { return b; });
}

// The robust noise scale of whitened residual blocks: the median over the
// blocks of |r_b|^2 over the median of its chi-square (2.366 for a point,
// 0.455 for an edge), whose root is the scale; corrected for the fit's
// degrees of freedom (a fit of p unknowns to n components leaves them
// sqrt((n - p) / n) of the noise on average). Per block rather than per
// component: robot noise is anisotropic in a block (across the tool, not
// along it), which a component median takes for a smaller scale. Its
// standard error from the median's, 1 / (2 sqrt(n) f(m)) for n blocks of
// density f at their median m: 0.56 / sqrt(n) for points, 1.17 / sqrt(n)
// for edges (`standard_error` gets it for the blocks' mix).
double FitRobustScale(const CalibrationProblem& problem, const BlockVectors& residuals,
                      double* standard_error) {
  std::vector<double> ratios;
  int components = 0;
  double variance = 0.0;  // Of the scale, summed per block.
  for (size_t b = 0; b < problem.blocks().size(); ++b) {
    const CalibrationProblem::Block& block = problem.blocks()[b];
    if (block.prior) continue;
    const double median = ChiSquareQuantile(block.size, 0.5);
    ratios.push_back(residuals[b].squaredNorm() / median);
    components += block.size;
    variance += block.size == 1 ? 1.17 * 1.17 : 0.56 * 0.56;
  }
  *standard_error = ratios.empty() ? 1.0 : std::sqrt(variance) / ratios.size();
  if (ratios.empty()) return 1.0;
  std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
  const double scale = std::sqrt(ratios[ratios.size() / 2]);
  return scale / std::sqrt(std::max(1.0, double(components - problem.num_tangent())) / components);
}

// More outliers than the declared noise gives once in 1 / `probability`
// sessions (each block passes the outlier test with probability 1 -
// `outlier_probability`), which the residuals' own spread no longer puts
// beyond the limit: a noise level set too low, not gross errors, which stay
// beyond it at any plausible spread. The spread is the robust scale of the
// first fit (robust where the options make it so), counted only where it is
// 3 of its standard errors above 1. The robust scale alone cannot tell it at
// a few poses (at 12 located TCPs its limit is twice the declared noise).
// The words, "" for none.
std::string OutliersOfTheNoise(const CalibrationProblem& problem, const BlockVectors& first_fit,
                               double outlier_probability, double probability) {
  double standard_error = 1.0;
  const double scale = FitRobustScale(problem, first_fit, &standard_error);
  const BlockVectors residuals = problem.BlockResiduals();
  int tested = 0, beyond = 0, beyond_at_scale = 0;
  for (size_t b = 0; b < problem.blocks().size(); ++b) {
    const CalibrationProblem::Block& block = problem.blocks()[b];
    if (block.prior) continue;
    ++tested;
    if (block.active) continue;
    ++beyond;
    beyond_at_scale += residuals[b].squaredNorm() >
                       scale * scale * ChiSquareQuantile(block.size, 1.0 - outlier_probability);
  }
  if (tested == 0 || scale <= 1.0 + 3.0 * standard_error ||
      BinomialSurvival(beyond, tested, outlier_probability) >= probability ||
      BinomialSurvival(beyond_at_scale, tested, outlier_probability) < probability)
    return "";
  return "more of them than the declared noise allows, and " +
         std::to_string(beyond - beyond_at_scale) +
         " within the outlier limit at the residuals' spread, " + FormatNumber("%.3g", scale) +
         " times the declared noise";
}

// Outliers that are the model's fault rather than the measurements', with
// the session's noise given: every observation of one tool left out (that
// tool's offset, usually a reference tool's, is what does not fit), or
// good measurements pushed out by a declared sigma that is too small: the
// robust scale of all whitened residuals, outliers included, more than 5 of
// its standard errors (1.17 / sqrt(n) for n normal components) above 1;
// gross errors among good measurements barely move it (10% of them: 1.13);
// or the measurements left in fitting worse than the declared noise allows
// (their chi-square, which leaving out the largest only lowers, beyond its
// 1 - `probability` quantile). The words, "" for none; `scale` gets the
// implied noise in declared sigmas and `max_scale` its limit (the fit a
// cause must reach, in MisfitStatus).
std::string OutliersOfTheModel(const Session& session, const CalibrationProblem& problem,
                               const JointState& state, double probability, double* scale,
                               double* max_scale) {
  const BlockVectors residuals = problem.BlockResiduals();
  std::vector<double> components;
  for (size_t b = 0; b < problem.blocks().size(); ++b)
    if (!problem.blocks()[b].prior)
      for (int i = 0; i < residuals[b].size(); ++i) components.push_back(residuals[b](i));
  *scale = RobustScale(problem.blocks(), residuals,
                       [](const CalibrationProblem::Block& b) { return !b.prior; });
  if (components.empty()) return "";
  *max_scale = 1.0 + 5.0 * 1.17 / std::sqrt(static_cast<double>(components.size()));
  if (*scale > *max_scale)
    return "the residuals spread " + FormatNumber("%.3g", *scale) +
           " times as wide as the declared noise";
  double inlier_sum = problem.RobotShiftSquaredNorm();
  int inlier_count = 0;
  for (size_t b = 0; b < problem.blocks().size(); ++b)
    if (!problem.blocks()[b].prior && problem.blocks()[b].active) {
      inlier_sum += residuals[b].squaredNorm();
      inlier_count += static_cast<int>(residuals[b].size());
    }
  const int dof = inlier_count - problem.num_tangent();
  if (dof > 0 && ChiSquareSurvival(inlier_sum, dof) < probability) {
    *scale = std::max(*scale, std::sqrt(inlier_sum / dof));
    *max_scale = std::sqrt(ChiSquareInverseCdf(1.0 - probability, dof) / dof);
    return "the measurements left in fit " + FormatNumber("%.3g", std::sqrt(inlier_sum / dof)) +
           " times as wide as the declared noise";
  }
  for (const Tool& tool : session.tools) {
    int count = 0, left_out = 0;
    for (size_t i = 0; i < session.observations.size(); ++i)
      if (session.observations[i].tool == tool.name) {
        ++count;
        left_out += IsOutlier(state, i);
      }
    if (count >= 2 && left_out == count)
      return "every observation of tool " + tool.name + " is an outlier";
  }
  return "";
}

std::string Join(const std::vector<std::string>& parts, const std::string& sep) {
  std::string s;
  for (size_t i = 0; i < parts.size(); ++i) s += (i ? sep : "") + parts[i];
  return s;
}

// The information of `problem` at its values, the variance factor of the
// final solve and the observability (from the data's geometry: the same at
// any noise level, given or estimated).
Status Analyze(const Session& session, const JointEstimatorOptions& options,
               CalibrationProblem* problem, JointState* state) {
  JointEstimate& est = state->estimate;
  // One evaluation of the Jacobian, reduced as it comes to J^T J and to the
  // observability's rows (a million measurements' Jacobian held was a fifth
  // of the peak memory); with robot shifts the information is their Schur
  // complement, from its own evaluation. Fails as Information() first.
  const bool shifts = problem->has_robot_shifts();
  StatusOr<Eigen::MatrixXd> information =
      shifts ? problem->Information(&state->num_residuals) : Eigen::MatrixXd();
  if (!information.ok()) return information.status();
  InformationSum sum(problem->num_tangent());
  CalibrationProblem::JacobianVisitor add;
  if (!shifts)
    add = [&sum](const CalibrationProblem::Block*, int size, int width, const int* cols,
                 const double* values) { sum.Add(size, width, cols, values); };
  StatusOr<Observability> observability =
      AnalyzeObservability(*problem, session, options.observability, add);
  if (!observability.ok()) return observability.status();
  if (!shifts) {
    information = sum.Take();
    if (!information.ok()) return information.status();
    state->num_residuals = sum.num_rows();
  }
  state->information = std::move(*information);
  const int dof = state->num_residuals - problem->num_tangent();
  est.variance_factor = dof > 0 ? 2.0 * est.summary.final_cost / dof : 1.0;
  est.observability = std::move(*observability);
  return Status::Ok();
}

}  // namespace

ProblemOptions JointState::InlierOptions() const {
  ProblemOptions inliers = problem;
  inliers.drop_point = drop_point;
  inliers.drop_edge = drop_edge;
  return inliers;
}

bool HasLatchedEdges(const Session& session) {
  for (const Observation& o : session.observations)
    for (const Edge& e : o.edges)
      if (e.base_from_flange) return true;
  return false;
}

bool HasLatchedVelocities(const Session& session) {
  for (const Observation& o : session.observations)
    for (const Edge& e : o.edges)
      if (e.base_from_flange && e.flange_velocity && !e.flange_velocity->isZero()) return true;
  return false;
}

bool AllLocated(const Session& session) {
  return std::all_of(session.observations.begin(), session.observations.end(),
                     [](const Observation& o) { return o.tcp_in_sensor.has_value(); });
}

Session LocatedPointsSession(const Session& session) {
  Session points;
  points.sensor = session.sensor;
  points.tools = session.tools;
  points.priors = session.priors;
  points.robot = session.robot;
  const std::vector<std::optional<Eigen::Vector3d>> tcps = InitializationPoints(session);
  for (size_t i = 0; i < tcps.size(); ++i) {
    if (!tcps[i]) continue;
    const Observation& source = session.observations[i];
    Observation o;
    o.id = source.id;
    o.tool = source.tool;
    o.base_from_flange = source.base_from_flange;
    o.tcp_in_sensor = tcps[i];
    o.robot = source.robot;
    points.observations.push_back(std::move(o));
  }
  return points;
}

CalibrationParameters ParametersFrom(const Session& session, const CalibrationResult& estimate) {
  CalibrationParameters p = CalibrationParameters::FromSession(session);
  p.base_from_sensor = estimate.base_from_sensor;
  for (const ToolResult& t : estimate.tools)
    for (size_t k = 0; k < session.tools.size(); ++k)
      if (session.tools[k].name == t.name && !session.tools[k].offset)
        p.tcp_in_flange[k] = t.offset;
  return p;
}

bool AnyLocated(const Session& session) {
  for (const Observation& o : session.observations)
    if (o.tcp_in_sensor) return true;
  return false;
}

// An unknown latency of 5 ms at 250 mm/s moves every edge 1.25 mm: a start
// the robust fit can lose its way from.
double StartLatencyMs(const Session& session, const JointEstimatorOptions& options) {
  const double known_ms = session.sensor.latency_ms.value_or(0.0);
  if (!options.estimate_latency || !HasLatchedEdges(session)) return known_ms;
  return known_ms + TwoWayLatencyMs(session).value_or(0.0);
}

// The session's nominal cell (nominal.sensor and each estimated tool's
// nominal offset, as `beamcal run` logs them), if it has all of it: the
// start of a fixed-beam session whose crossings the classic method cannot
// use (a short planned run places some beam at fewer than 3 places per
// orientation).
namespace {
std::optional<CalibrationParameters> NominalStart(const Session& session) {
  if (!session.nominal || !session.nominal->base_from_sensor) return std::nullopt;
  CalibrationParameters start = CalibrationParameters::FromSession(session);
  start.base_from_sensor = *session.nominal->base_from_sensor;
  for (size_t k = 0; k < session.tools.size(); ++k) {
    if (session.tools[k].offset) continue;  // A reference tool: held at its offset.
    const Eigen::Vector3d* t = session.nominal->Tool(session.tools[k].name);
    if (!t) return std::nullopt;
    start.tcp_in_flange[k] = *t;
  }
  return start;
}
}  // namespace

StatusOr<CalibrationParameters> InitialEstimateFrom(const Session& session,
                                                    const Session& with_points,
                                                    const JointEstimatorOptions& options,
                                                    std::string* method) {
  if (options.initialization == Initialization::kGiven) {
    *method = "given";
    return *options.initial;
  }
  // A fixed-beam session of latched edges alone locates no TCP for the
  // closed form or the linear start: its own classic method starts it.
  if (options.initialization == Initialization::kAuto && HasLatchedEdges(session) &&
      !AnyLocated(session)) {
    // At the start's latency: the classic method's one-way tip edges would
    // otherwise put the tool |v| tau long.
    Session at_start_latency = session;
    at_start_latency.sensor.latency_ms = StartLatencyMs(session, options);
    StatusOr<CalibrationResult> classic = EstimateFixedBeamClassic(at_start_latency);
    if (!classic.ok()) {
      const std::optional<CalibrationParameters> nominal = NominalStart(session);
      if (!nominal) return classic.status();
      *method = "nominal (the classic method failed: " + classic.status().message() + ")";
      return *nominal;
    }
    *method = "classic";
    for (const auto& [key, note] : classic->notes)
      if (key == "sensor_side") *method += " (" + note + ")";
    return ParametersFrom(session, *classic);
  }
  Status closed_form_status;
  if (options.initialization == Initialization::kAuto ||
      options.initialization == Initialization::kClosedForm) {
    StatusOr<CalibrationResult> closed_form = EstimateClosedForm(with_points, ClosedFormOptions());
    if (closed_form.ok()) {
      *method = "closed-form";
      return ParametersFrom(session, *closed_form);
    }
    if (options.initialization == Initialization::kClosedForm) return closed_form.status();
    closed_form_status = closed_form.status();
  }
  StatusOr<LinearEstimate> linear =
      LinearInitialize(with_points, LocatedPoints(with_points), options.linear);
  if (!linear.ok()) {
    if (!closed_form_status.ok())
      return Status(linear.status().code(), "no initial estimate: the closed form failed (" +
                                                closed_form_status.message() + ") and " +
                                                linear.status().message());
    return linear.status();
  }
  *method = "linear";
  return linear->parameters;
}

// Robot pose noise makes a located TCP's covariance C depend on the estimate
// (RobotNoiseCovariance: on R_S and the tool offset). The solve holds C,
// re-whitens at the new estimate and solves again until the whitening moves
// by less than kRewhitenTolerance (relative). That fixed point minimizes
// sum r^T C^-1 r with C at the estimate; the exact likelihood adds log det
// C(x) and the change of C^-1 in the quadratic form, whose gradients shift
// the estimate by O(sigma_rot^2 |R_F t|) (4e-6 mm for 0.005 deg and 300 mm):
// second order in the noise, so the estimate is the maximum-likelihood one
// to first order and its covariance is the inverse information at C.
constexpr double kRewhitenTolerance = 1e-6;
constexpr int kMaxRewhitenRounds = 8;
constexpr int kNormalEquationsResiduals = 30000;

Status SolveRewhitened(const ceres::Solver::Options& options, CalibrationProblem* problem,
                       ceres::Solver::Summary* summary, JointEstimate* est) {
  // Robot shifts are 3 unknowns per stay, each in its stay's rows only: the
  // Schur solver eliminates them first.
  ceres::Solver::Options solver = options;
  if (problem->has_robot_shifts() && (solver.linear_solver_type == ceres::DENSE_QR ||
                                      solver.linear_solver_type == ceres::DENSE_NORMAL_CHOLESKY))
    solver.linear_solver_type = ceres::DENSE_SCHUR;
  // Past kNormalEquationsResiduals rows a QR of the whole Jacobian (a copy
  // of it, and twice the work) costs more than forming J^T J (unknowns x
  // unknowns): on the sessions of 100,000 located TCPs compared the
  // estimates agree to 17 digits. Small sessions keep DENSE_QR: the normal
  // equations square the condition number, and a fixed-beam session started
  // from its nominal cell failed to factor them and ended in a wrong minimum
  // (FixedBeamClassicTest.JointStartsFromTheNominalCellWhereTheClassicMethodCannot
  // under clang).
  if (solver.linear_solver_type == ceres::DENSE_QR &&
      problem->problem().NumResiduals() > kNormalEquationsResiduals)
    solver.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  for (int round = 0;; ++round) {
    ceres::Solve(solver, &problem->problem(), summary);
    est->iterations += static_cast<int>(summary->iterations.size());
    if (!problem->Parameters().AllFinite() || summary->termination_type == ceres::FAILURE)
      return Status::NotConverged("the solver failed: " + summary->message);
    if (!problem->has_robot_noise() || round + 1 == kMaxRewhitenRounds ||
        problem->Rewhiten() < kRewhitenTolerance)
      return Status::Ok();
  }
}

StatusOr<JointState> PrepareJoint(const Session& session, const JointEstimatorOptions& options) {
  if (session.observations.empty())
    return Status::Unobservable(
        "the session has no observations: locate the TCP at robot poses first");
  if (options.initialization == Initialization::kGiven &&
      (options.initial->tcp_in_flange.size() != session.tools.size() ||
       options.initial->radius.size() != session.tools.size()))
    return Status::InvalidInput(
        "JointEstimatorOptions.initial: " + std::to_string(options.initial->tcp_in_flange.size()) +
        " tool offsets for a session of " + std::to_string(session.tools.size()) + " tools");
  JointState state;
  const std::vector<bool> uses_edges = UsesEdges(session, options.measurements);
  for (size_t i = 0; i < uses_edges.size(); ++i) {
    state.any_points = state.any_points || !uses_edges[i];
    state.any_edges = state.any_edges || uses_edges[i];
    if (uses_edges[i]) {
      const Tool* tool = session.FindTool(session.observations[i].tool);
      if (tool->radius + 0.5 * session.sensor.beam_width <= 0.0)
        return Status::InvalidInput("observations[" + std::to_string(i) + "] (id \"" +
                                    session.observations[i].id +
                                    "\"): edges need a tool radius or a beam "
                                    "width above 0 (tool " +
                                    tool->name + " has radius 0)");
    }
  }
  const std::optional<Eigen::Vector3d> tcp_sigma = session.sensor.TcpSigma();
  state.estimate.sigma_known =
      (!state.any_points || tcp_sigma) && (!state.any_edges || session.sensor.sigma_edge);
  // With the sensor's noise unknown one variance factor scales all of it.
  state.problem.robot_noise = state.estimate.sigma_known;

  state.problem.measurements = options.measurements;
  state.problem.estimate_radius = options.estimate_radius;
  state.problem.estimate_latency = options.estimate_latency;
  if (options.estimate_latency && !HasLatchedVelocities(session))
    return Status::InvalidInput(
        "the latency cannot be estimated: no edge has a flange_velocity other than zero (a "
        "latched flange pose with the flange's velocity at the latch)");
  state.problem.loss_scale = options.loss_scale;
  state.problem.sigma_tcp = tcp_sigma.value_or(Eigen::Vector3d::Ones());
  state.problem.sigma_edge = session.sensor.sigma_edge.value_or(1.0);

  // The located TCPs without the edges, built once: the initializer's points
  // and, for edges, the prefit's.
  if (options.initialization != Initialization::kGiven && (state.any_edges || !AllLocated(session)))
    state.points = LocatedPointsSession(session);
  state.drop_point.assign(session.observations.size(), false);
  state.drop_edge.resize(session.observations.size());
  for (size_t i = 0; i < session.observations.size(); ++i)
    state.drop_edge[i].assign(session.observations[i].edges.size(), false);
  return state;
}

Status InitializeJoint(const Session& session, const JointEstimatorOptions& options,
                       JointState* state) {
  JointEstimate& est = state->estimate;
  StatusOr<CalibrationParameters> initial = InitialEstimateFrom(
      session, state->points ? *state->points : session, options, &est.initialization);
  if (!initial.ok()) return initial.status();
  // Ceres refuses (aborts on) a parameter block that is not finite.
  if (!initial->AllFinite())
    return Status::NotConverged(
        "the initial estimate is not finite (the data overflow the arithmetic)");
  if (options.initialization != Initialization::kGiven)
    initial->latency_ms = StartLatencyMs(session, options);
  est.initial = *initial;
  state->parameters = *initial;
  return Status::Ok();
}

Status EstimateNoiseScale(const Session& session, const JointEstimatorOptions& options,
                          JointState* state) {
  if (state->estimate.sigma_known) return Status::Ok();
  // The noise levels change: the inliers' fit is built anew after this one.
  std::unique_ptr<CalibrationProblem> built = std::move(state->next);
  if (!built)
    built = std::make_unique<CalibrationProblem>(session, state->parameters, state->problem);
  CalibrationProblem& problem = *built;
  ceres::Solver::Summary summary;
  if (Status s = SolveRewhitened(options.solver, &problem, &summary, &state->estimate); !s.ok())
    return s;
  state->parameters = problem.Parameters();
  const BlockVectors residuals = problem.BlockResiduals();
  // Noise-free data leave residuals of round-off (1e-12 mm and less): a
  // noise level below kNoiseFloorMm would make round-off look like outliers.
  constexpr double kNoiseFloorMm = 1e-9;
  if (state->any_points && !session.sensor.TcpSigma())
    state->problem.sigma_tcp = Eigen::Vector3d::Constant(std::max(
        kNoiseFloorMm,
        RobustScale(problem.blocks(), residuals,
                    [](const CalibrationProblem::Block& b) { return !b.prior && b.edge < 0; })));
  if (state->any_edges && !session.sensor.sigma_edge)
    state->problem.sigma_edge = std::max(
        kNoiseFloorMm, RobustScale(problem.blocks(), residuals,
                                   [](const CalibrationProblem::Block& b) { return b.edge >= 0; }));
  return Status::Ok();
}

Status FitInliers(const Session& session, const JointEstimatorOptions& options, JointState* state) {
  JointEstimate& est = state->estimate;
  ProblemOptions first = state->problem;
  first.loss = options.loss;
  if (state->next) {
    state->fit = std::move(state->next);
    state->fit->SetLoss(first.loss, first.loss_scale);
  } else {
    state->fit = std::make_unique<CalibrationProblem>(session, state->parameters, first);
  }
  CalibrationProblem& problem = *state->fit;
  // The first fit's residuals, for the outlier count (OutliersOfTheNoise).
  BlockVectors first_fit;
  if (options.loss == LossType::kNone) {
    if (Status s = SolveRewhitened(options.solver, &problem, &est.summary, &est); !s.ok()) return s;
    if (est.sigma_known) first_fit = problem.BlockResiduals();
  } else {
    // The robust fit only decides the outliers (to within the chi-square
    // threshold, thousands of times coarser than 1e-8 relative); the inlier
    // fit below keeps the tight tolerances.
    ceres::Solver::Options robust_solver = options.solver;
    robust_solver.function_tolerance = std::max(robust_solver.function_tolerance, 1e-8);
    robust_solver.parameter_tolerance = std::max(robust_solver.parameter_tolerance, 1e-8);
    if (Status s = SolveRewhitened(robust_solver, &problem, &est.summary, &est); !s.ok()) return s;
    if (est.sigma_known) first_fit = problem.BlockResiduals();
    // Outliers by the robust fit, then plain least squares on the inliers;
    // re-test every block against that fit (a block the robust fit
    // misjudged comes back) until the inlier set settles.
    problem.SetLoss(LossType::kNone, options.loss_scale);
    for (int round = 0; round < 3; ++round) {
      std::vector<bool> drop_point;
      std::vector<std::vector<bool>> drop_edge;
      FindOutliers(session, problem, options.outlier_probability, &drop_point, &drop_edge);
      if (round > 0 && drop_point == state->drop_point && drop_edge == state->drop_edge) break;
      state->drop_point = std::move(drop_point);
      state->drop_edge = std::move(drop_edge);
      problem.SetOutliers(state->drop_point, state->drop_edge);
      if (Status s = SolveRewhitened(options.solver, &problem, &est.summary, &est); !s.ok())
        return s;
    }
  }
  state->parameters = problem.Parameters();

  for (size_t i = 0; i < session.observations.size(); ++i)
    if (IsOutlier(*state, i)) est.outliers.push_back(static_cast<int>(i));
  const size_t used = session.observations.size();
  const bool too_many = est.outliers.size() > options.max_outlier_fraction * used;
  const std::string refusal = std::to_string(est.outliers.size()) + " of " + std::to_string(used) +
                              " observations do not fit the model (more than the allowed " +
                              std::to_string(static_cast<int>(100 * options.max_outlier_fraction)) +
                              "%): the estimate would be unreliable";
  if (too_many && !est.sigma_known)
    return Status::NotConverged(refusal + "; check the tool, the sensor and the robot poses");
  if (!est.sigma_known || est.outliers.empty()) return Status::Ok();
  // Where the session gives its noise, name the likely cause as the fit
  // check does (a prior, a reference tool, the noise level).
  double scale = 1.0, max_scale = 1.0;
  std::string why =
      OutliersOfTheModel(session, problem, *state, options.outlier_probability, &scale, &max_scale);
  if (why.empty())
    why = OutliersOfTheNoise(problem, first_fit, options.outlier_probability,
                             options.outlier_probability);
  if (!too_many && why.empty()) return Status::Ok();
  const std::string what = too_many ? refusal
                                    : std::to_string(est.outliers.size()) + " of " +
                                          std::to_string(used) +
                                          " observations look like outliers, but " + why;
  // The noise level the residuals imply, from a fit of every observation:
  // the inliers' fit may rest on a few of them (robot pose noise left out
  // made 18 of 21 outliers, and their fit implied ten times the noise).
  // Where that solve fails, the inliers' values (a failed solve may leave
  // values that are not finite).
  CalibrationProblem all(session, state->parameters, state->problem);
  const double rms_at_inliers = WhitenedRms(&all, all.num_tangent());
  ceres::Solver::Summary all_summary;
  JointEstimate all_estimate;
  const bool solved = SolveRewhitened(options.solver, &all, &all_summary, &all_estimate).ok();
  const CalibrationParameters at = solved ? all.Parameters() : state->parameters;
  const double rms = solved ? WhitenedRms(&all, all.num_tangent()) : rms_at_inliers;
  const int dof = all_summary.num_residuals - all.num_tangent();
  return MisfitStatus(what, session, at, state->problem, options.solver, rms,
                      std::min(max_scale, MaxFitRms(options, dof)));
}

Status AnalyzeAndGauge(const Session& session, const JointEstimatorOptions& options,
                       JointState* state) {
  JointEstimate& est = state->estimate;
  CalibrationProblem& problem = *state->fit;
  if (Status s = Analyze(session, options, &problem, state); !s.ok()) return s;
  if (est.observability.complete()) return Status::Ok();
  if (!options.allow_partial) {
    return Status::Unobservable("the data cannot determine every unknown: " +
                                Join(est.observability.unobservable, "; "));
  }
  // Hold the undetermined directions where they are (a gauge prior in the
  // physical metric of the analysis) and let the rest converge.
  const Eigen::VectorXd metric = problem.layout().TangentToMetric();
  problem.AddTangentPrior(metric.cwiseAbs2().asDiagonal() * est.observability.null_space,
                          state->parameters);
  if (Status s = SolveRewhitened(options.solver, &problem, &est.summary, &est); !s.ok()) return s;
  state->parameters = problem.Parameters();
  // The prior is not a measurement: Information() and the residuals leave it
  // out, and the partial covariance comes from the information.
  return Analyze(session, options, &problem, state);
}

namespace {

// A prior the fit leaves further from its value than the outlier test
// allows a measurement: many measurements can hide one bad prior in the
// residual RMS, so each is tested on its own.
Status CheckPriors(const Session& session, const JointEstimatorOptions& options,
                   const CalibrationProblem& problem) {
  const auto& height = session.priors.sensor_height;
  if (!height) return Status::Ok();
  const double limit = std::sqrt(ChiSquareQuantile(1, 1.0 - options.outlier_probability));
  const BlockVectors residuals = problem.BlockResiduals();
  for (size_t b = 0; b < problem.blocks().size(); ++b) {
    if (!problem.blocks()[b].prior || residuals[b].norm() <= limit) continue;
    const double z = problem.Parameters().base_from_sensor.translation.z();
    return Status::NotConverged(
        std::string(MethodOf(options)) +
        ": the sensor_height prior does not fit: with it the fit puts the " + "sensor at z = " +
        FormatNumber("%.3f", z) + " mm, " + FormatNumber("%.1f", residuals[b].norm()) +
        " sigma from the prior's " + FormatNumber("%.3f", height->value) + " +- " +
        FormatNumber("%.3g", height->sigma) + " mm: check priors.sensor_height");
  }
  return Status::Ok();
}

}  // namespace

Status CheckFit(const Session& session, const JointEstimatorOptions& options, JointState* state) {
  const JointEstimate& est = state->estimate;
  if (est.summary.termination_type != ceres::CONVERGENCE &&
      est.summary.termination_type != ceres::USER_SUCCESS) {
    return Status::NotConverged("the solver did not converge after " +
                                std::to_string(est.summary.iterations.size()) +
                                " iterations: " + est.summary.message);
  }
  if (Status s = CheckPriors(session, options, *state->fit); !s.ok()) return s;
  if (!est.sigma_known) return Status::Ok();
  const double rms = std::sqrt(est.variance_factor);
  const double max_rms = MaxFitRms(options, state->num_residuals - state->fit->num_tangent());
  if (rms > max_rms)
    return MisfitStatus(MethodOf(options), session, state->parameters, state->InlierOptions(),
                        options.solver, rms, max_rms);
  return Status::Ok();
}

Status ComputeJointCovariance(const Session&, const JointEstimatorOptions&, JointState* state) {
  JointEstimate& est = state->estimate;
  CalibrationProblem& problem = *state->fit;
  StatusOr<Eigen::MatrixXd> covariance =
      ParameterCovariance(problem, state->information, est.observability);
  if (!covariance.ok()) return covariance.status();
  est.covariance = *covariance * (est.sigma_known ? 1.0 : est.variance_factor);
  est.labels = problem.labels();
  est.parameters = state->parameters;
  est.sigma_tcp = state->problem.sigma_tcp;
  est.sigma_edge = state->problem.sigma_edge;
  return Status::Ok();
}

CalibrationResult JointResult(const Session& session, const JointEstimatorOptions& options,
                              JointState* state) {
  JointEstimate& est = state->estimate;
  CalibrationProblem& problem = *state->fit;
  const CalibrationParameters& parameters = state->parameters;
  CalibrationResult result;
  const BlockVectors residuals = problem.BlockResiduals();
  const BlockVectors errors = problem.BlockErrorsMm();
  result.residuals = SummarizeResiduals(problem, errors);
  est.cost_per_observation.assign(session.observations.size(), 0.0);
  for (size_t b = 0; b < problem.blocks().size(); ++b)
    if (!problem.blocks()[b].prior && problem.blocks()[b].active)
      est.cost_per_observation[problem.blocks()[b].observation] += 0.5 * residuals[b].squaredNorm();
  for (int i : est.outliers) result.residuals.outliers.push_back(session.observations[i].id);
  // The fit's problem holds every block of the inlier options at
  // `parameters`; with robot noise a left-out block is whitened after its
  // group's active ones, not as in a problem of every block, which is then
  // built.
  result.per_observation =
      problem.has_robot_noise()
          ? ObservationResiduals(session, parameters, state->InlierOptions(), est.outliers)
          : ObservationResiduals(session, parameters, problem, residuals, errors, est.outliers);
  result.warnings =
      WeakDirections(est.covariance, est.observability, problem, session, options.observability);
  AddSessionWarnings(session, options.measurements,
                     state->any_points ? est.sigma_tcp.maxCoeff() : est.sigma_edge, &result);

  result.method = MethodOf(options);
  result.base_from_sensor = parameters.base_from_sensor;
  const std::vector<bool>& determined = est.observability.determined;
  auto sigma_of = [&](int i) -> std::optional<double> {
    if (!determined[i]) return std::nullopt;
    return std::sqrt(std::max(0.0, est.covariance(i, i)));
  };
  for (int i = 0; i < 3; ++i) {
    if (auto s = sigma_of(ParameterLayout::kRotation + i))
      result.sensor_rot_sigma_deg[i] = *s * kRadToDeg;
    result.sensor_p_sigma[i] = sigma_of(ParameterLayout::kPosition + i);
  }
  const ParameterLayout layout = problem.layout();
  const std::vector<int>& offset_tools = problem.offset_tools();
  const std::vector<int>& radius_tools = problem.radius_tools();
  for (size_t k = 0; k < session.tools.size(); ++k) {
    const Tool& tool = session.tools[k];
    ToolResult t;
    t.name = tool.name;
    t.offset = parameters.tcp_in_flange[k];
    const auto offset = std::find(offset_tools.begin(), offset_tools.end(), static_cast<int>(k));
    if (tool.offset) {
      t.reference = true;
      for (auto& s : t.sigma) s = 0.0;
    } else if (offset != offset_tools.end()) {
      const int first = layout.Offset(static_cast<int>(offset - offset_tools.begin()));
      for (int a = 0; a < 3; ++a) t.sigma[a] = sigma_of(first + a);
    } else {
      result.notes.emplace_back("tool " + tool.name, "no observations: not estimated");
      continue;
    }
    const auto radius = std::find(radius_tools.begin(), radius_tools.end(), static_cast<int>(k));
    if (radius != radius_tools.end()) {
      t.radius = parameters.radius[k];
      t.radius_sigma = sigma_of(layout.Radius(static_cast<int>(radius - radius_tools.begin())));
    }
    result.tools.push_back(t);
  }
  result.covariance_labels = est.labels;
  result.covariance = est.covariance;
  result.determined = determined;
  result.rank = est.observability.rank;
  result.unobservable = est.observability.unobservable;
  result.iterations = est.iterations;
  result.termination = ceres::TerminationTypeToString(est.summary.termination_type);
  result.notes.emplace_back("initialization", est.initialization);
  if (layout.edge_lag) {
    char lag[128];
    std::snprintf(lag, sizeof(lag), "%.5f mm +- %.5f mm along each scan (latency x scan speed)",
                  parameters.edge_lag, sigma_of(layout.EdgeLag()).value_or(NAN));
    result.notes.emplace_back("edge_lag", lag);
  }
  if (layout.latency) {
    result.sensor_latency_ms = parameters.latency_ms;
    result.sensor_latency_sigma_ms = sigma_of(layout.Latency());
  }
  if (!est.sigma_known) {
    result.notes.emplace_back("noise",
                              "estimated from the residuals (a-posteriori variance factor " +
                                  std::to_string(est.variance_factor) + ")");
  }
  AddTruthError(session, &result);
  return result;
}

}  // namespace beamcal
