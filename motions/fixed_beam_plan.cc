#include "motions/fixed_beam_plan.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <utility>

#include "core/geometry.h"
#include "core/option_check.h"
#include "estimator/fixed_beam_classic.h"
#include "estimator/observability.h"
#include "motions/planning_model.h"

namespace beamcal {
namespace {

// The tool offset's rows in the problem's tangent coordinates (one unknown
// tool: rotation 0-2, position 3-5, offset 6-8, then the latency).
constexpr int kToolRow = ParameterLayout::kPosition + 3;

// Information whose Jacobi-scaled smallest eigenvalue is below this part of
// its largest leaves a direction undetermined (double arithmetic keeps
// about 1e-16 of it; the margin is for the sums of many passes).
constexpr double kMinScaledEigenvalue = 1e-10;

// The greedy choice's ridge, relative to each coordinate's information.
constexpr double kRidge = 1e-8;

// The joint estimate's observability analysis calls a direction
// undetermined when the whitened Jacobian's singular value along it, in
// the physical metric, is below this part of the largest
// (ObservabilityOptions::null_tolerance): the planner holds its passes to
// the same, as eigenvalues of the information (its square).
const double kNullTolerance = ObservabilityOptions().null_tolerance;

// The smallest eigenvalue of `information` in `metric`, and its ratio to
// the largest.
double SmallestInMetric(const Eigen::MatrixXd& information, const Eigen::VectorXd& metric,
                        double* ratio = nullptr) {
  const Eigen::VectorXd inverse = metric.cwiseInverse();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(
      inverse.asDiagonal() * information * inverse.asDiagonal(), Eigen::EigenvaluesOnly);
  const Eigen::VectorXd values = eigen.eigenvalues();
  if (ratio) *ratio = values.maxCoeff() > 0.0 ? values.minCoeff() / values.maxCoeff() : 0.0;
  return values.minCoeff();
}

// A shank direction in {S}: tilted by tilt_deg from z towards azimuth_deg.
Eigen::Vector3d ShankAt(double tilt_deg, double azimuth_deg) {
  const double tilt = tilt_deg * kDegToRad, azimuth = azimuth_deg * kDegToRad;
  return Eigen::Vector3d(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth),
                         std::cos(tilt));
}

// The azimuth (deg, in the xy-plane of {S}) to tilt the seed's second shank
// towards: as far from every beam's direction as it gets. A shank tilted in
// the plane of a beam and z of {S} leaves that beam's plane of crossing
// centres the same at both orientations, and its line undetermined.
double SeedTiltAzimuthDeg(const SensorSpec& sensor) {
  double best = 0.0, best_sine = -1.0;
  for (int step = 0; step < 180; ++step) {
    const double azimuth = step * kDegToRad;
    const Eigen::Vector3d tilt(std::cos(azimuth), std::sin(azimuth), 0.0);
    double sine = 1.0;
    for (int k = 0; k < sensor.NumBeams(); ++k) {
      const Eigen::Vector3d d = sensor.Beam(k).direction;
      const Eigen::Vector3d horizontal(d.x(), d.y(), 0.0);
      if (horizontal.norm() < 1e-9) continue;
      sine = std::min(sine, tilt.cross(horizontal.normalized()).norm());
    }
    if (sine > best_sine) {
      best_sine = sine;
      best = step;
    }
  }
  return best;
}

StatusOr<std::vector<PlannedPass>> PassesAt(const SearchPattern& pattern, const Scenario& cell) {
  if (cell.tools.empty()) return Status::InvalidInput("the planner's cell has no tool");
  return SearchPatternPasses(pattern, cell.sensor, cell.base_from_sensor,
                             cell.tools.front().tcp_in_flange);
}

// What the greedy choice lowers: the variances of the targets not yet met
// (the tool offset's trace; the sensor rotation's, full angles; the sensor
// position's), each over its aim squared, from the inverse of
// `information` (full rank) by LDLT: it is evaluated for every candidate.
struct Objective {
  double tool = 0.0, rotation = 0.0, position = 0.0;  // Weights; 0: met or no target.

  double operator()(const Eigen::MatrixXd& information) const {
    const int n = static_cast<int>(information.rows());
    Eigen::MatrixXd unit = Eigen::MatrixXd::Zero(n, kToolRow + 3);
    unit.topRows(kToolRow + 3).setIdentity();
    const Eigen::VectorXd variances =
        information.ldlt().solve(unit).topRows(kToolRow + 3).diagonal();
    // The rotation tangent is half the angle.
    return tool * variances.segment<3>(kToolRow).sum() +
           rotation * 4.0 * variances.segment<3>(ParameterLayout::kRotation).sum() +
           position * variances.segment<3>(ParameterLayout::kPosition).sum();
  }
};

Objective ObjectiveFor(const FixedBeamPlanOptions& options, const FixedBeamPrecision& now) {
  const double f = options.aim_fraction;
  const auto weight = [&](double target, double sigma) {
    return target > 0.0 && sigma > f * target ? 1.0 / (f * f * target * target) : 0.0;
  };
  Objective o;
  o.tool = weight(options.target_mm, now.tool_p95_mm);
  o.rotation =
      weight(options.sensor_rotation_sigma_deg * kDegToRad, now.sensor_rotation_sigma.maxCoeff());
  o.position = weight(options.sensor_position_sigma_mm, now.sensor_position_sigma.maxCoeff());
  // Every target met (a pass asked for all the same): the tool's.
  if (o.tool == 0.0 && o.rotation == 0.0 && o.position == 0.0)
    o.tool = 1.0 / (options.target_mm * options.target_mm);
  return o;
}

// Seconds the cell spends on `pass` after one that ended at `last_end`
// (nullptr: the first pass, no approach).
double PassSeconds(const PlannedPass& pass, const Eigen::Vector3d* last_end,
                   const FixedBeamCellOptions& timing) {
  double s =
      timing.settle_s + (pass.to.translation - pass.from.translation).norm() / pass.speed_mm_s;
  if (last_end) s += (pass.from.translation - *last_end).norm() / timing.approach_speed_mm_s;
  return s;
}

}  // namespace

Eigen::VectorXd PlannerMetric(const FixedBeamPlanOptions& options, int n) {
  ParameterLayout layout;
  layout.num_offsets = 1;
  layout.latency = n > kToolRow + 3;
  layout.latency_mm_per_ms = options.speed_mm_s * 1e-3;
  return layout.TangentToMetric();
}

Status FixedBeamPlanOptions::Check() const {
  Status s = OptionCheck("FixedBeamPlanOptions")
                 .Greater("target_mm", target_mm, 0.0)
                 .Greater("aim_fraction", aim_fraction, 0.0)
                 .AtMost("aim_fraction", aim_fraction, 1.0)
                 .Greater("speed_mm_s", speed_mm_s, 0.0)
                 .AtLeast("sensor_rotation_sigma_deg", sensor_rotation_sigma_deg, 0.0)
                 .AtLeast("sensor_position_sigma_mm", sensor_position_sigma_mm, 0.0)
                 .Greater("grid.span_mm", grid.span_mm, 0.0)
                 .AtLeast("grid.tip_travel_mm", grid.tip_travel_mm, 0.0);
  if (!s.ok()) return s;
  if (max_passes < 1) return Status::InvalidInput("FixedBeamPlanOptions: max_passes below 1");
  if (grid.azimuths < 1) return Status::InvalidInput("FixedBeamPlanOptions: grid.azimuths below 1");
  if (grid.tilts_deg.empty() || grid.spins_deg.empty() || grid.depths_mm.empty() ||
      grid.offsets_mm.empty())
    return Status::InvalidInput("FixedBeamPlanOptions: an empty candidate grid");
  return timing.Check();
}

CalibrationParameters NominalParameters(const Scenario& cell) {
  CalibrationParameters p = CalibrationParameters::FromSession(cell.SessionSkeleton());
  p.base_from_sensor = cell.base_from_sensor;
  for (size_t i = 0; i < cell.tools.size(); ++i) p.tcp_in_flange[i] = cell.tools[i].tcp_in_flange;
  p.latency_ms = cell.sensor.latency_ms.value_or(0.0);
  return p;
}

StatusOr<std::vector<PlannedPass>> FixedBeamSeedPasses(const FixedBeamPlanOptions& options,
                                                       const Scenario& cell) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  // Two orientations give the tool axis and the beam lines (the second
  // tilted away from every beam, SeedTiltAzimuthDeg); the classic method
  // needs crossings at 3 places not on one line at each (a plane of
  // crossing centres per beam): two depths on one side, one between them on
  // the other. A third orientation, tilted across the second and crossing
  // once, makes the flange's rotations turn about two axes (the joint
  // estimate's observability). Each is turned about the shank too, so that
  // the offset is seen from several sides.
  const double azimuth = SeedTiltAzimuthDeg(cell.sensor);
  const Eigen::Vector3d shanks[3] = {ShankAt(0.0, 0.0), ShankAt(20.0, azimuth),
                                     ShankAt(20.0, azimuth + 90.0)};
  const double spins_deg[3] = {0.0, 90.0, 200.0};
  const int places[3] = {3, 3, 1};
  const double depths_mm[3] = {8.0, 20.0, 14.0};
  const double offsets_mm[3] = {-3.0, -3.0, 4.0};
  std::vector<PlannedPass> seed;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < places[i]; ++j) {
      SearchPattern pattern;
      pattern.shanks_in_sensor = {shanks[i]};
      pattern.spins_deg = {spins_deg[i]};
      pattern.depths_mm = {depths_mm[j]};
      pattern.offsets_mm = {offsets_mm[j]};
      pattern.span_mm = options.grid.span_mm;
      pattern.speeds_mm_s = {options.speed_mm_s};
      // One-way crossings leave the latency along with the sensor's
      // position along the pass direction: the first orientation's cross
      // back too.
      pattern.two_way = options.estimate_latency && i == 0;
      pattern.tip_travel_mm = 0.0;
      StatusOr<std::vector<PlannedPass>> passes = PassesAt(pattern, cell);
      if (!passes.ok()) return passes.status();
      seed.insert(seed.end(), passes->begin(), passes->end());
    }
  }
  // Last, one tip pass at the first orientation gives the tool's length
  // (RunFixedBeamPlan re-aims it from the crossings: AimTipPass).
  SearchPattern tip;
  tip.shanks_in_sensor = {shanks[0]};
  tip.spins_deg = {spins_deg[0]};
  tip.depths_mm = {depths_mm[0]};
  tip.offsets_mm = {0.0};
  tip.speeds_mm_s = {options.speed_mm_s};
  tip.tip_travel_mm = options.grid.tip_travel_mm > 0.0 ? options.grid.tip_travel_mm : 15.0;
  StatusOr<std::vector<PlannedPass>> passes = PassesAt(tip, cell);
  if (!passes.ok()) return passes.status();
  seed.push_back(passes->back());
  return seed;
}

PlannedPass AimTipPass(const Session& session, const PlannedPass& tip) {
  const FixedBeamEdges edges = PairLatchedEdges(session, FixedBeamClassicOptions());
  // Per beam 0 and 1, the plane of the flange positions where the tool's
  // axis meets the beam's line (through the crossing centres at the tip's
  // orientation): the tip pass runs along the line both planes share.
  Eigen::Vector3d normals[2], centroids[2];
  for (int k = 0; k < 2; ++k) {
    std::vector<Eigen::Vector3d> centres;
    for (const BeamCrossing& c : edges.crossings)
      if (c.beam == k &&
          RotationErrorDeg(Eigen::Quaterniond(c.flange_rotation), tip.from.rotation) < 0.5)
        centres.push_back(c.centre);
    if (centres.size() < 3) return tip;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& c : centres) centroid += c / centres.size();
    Eigen::MatrixXd spread(centres.size(), 3);
    for (size_t i = 0; i < centres.size(); ++i) spread.row(i) = (centres[i] - centroid).transpose();
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(spread, Eigen::ComputeFullV);
    // Centres on one line (or one point) give no plane.
    if (!(svd.singularValues()(1) > 0.1)) return tip;
    normals[k] = svd.matrixV().col(2);
    centroids[k] = centroid;
  }
  Eigen::Vector3d along = normals[0].cross(normals[1]);
  if (!(along.norm() > 0.05)) return tip;  // Planes within 3 deg: no line.
  along.normalize();
  const Eigen::Vector3d planned = tip.to.translation - tip.from.translation;
  if (along.dot(planned) < 0.0) along = -along;
  // The point of the line nearest the planned pass' middle:
  // m + [n0 n1] lambda on both planes.
  const Eigen::Vector3d middle = 0.5 * (tip.from.translation + tip.to.translation);
  Eigen::Matrix<double, 3, 2> n;
  n << normals[0], normals[1];
  const Eigen::Vector2d offsets(normals[0].dot(centroids[0] - middle),
                                normals[1].dot(centroids[1] - middle));
  const Eigen::Vector3d point = middle + n * (n.transpose() * n).ldlt().solve(offsets);
  PlannedPass aimed = tip;
  aimed.from.translation = point - 0.5 * planned.norm() * along;
  aimed.to.translation = point + 0.5 * planned.norm() * along;
  return aimed;
}

StatusOr<std::vector<PlannedPass>> FixedBeamCandidatePasses(const FixedBeamPlanOptions& options,
                                                            const Scenario& cell) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  const FixedBeamCandidateGrid& grid = options.grid;
  SearchPattern pattern;
  pattern.shanks_in_sensor.clear();
  pattern.spins_deg.clear();
  for (double tilt : grid.tilts_deg) {
    const int azimuths = tilt > 0.0 ? grid.azimuths : 1;
    for (int a = 0; a < azimuths; ++a)
      for (double spin : grid.spins_deg) {
        pattern.shanks_in_sensor.push_back(ShankAt(tilt, 360.0 * a / azimuths));
        pattern.spins_deg.push_back(spin);
      }
  }
  pattern.depths_mm = grid.depths_mm;
  pattern.offsets_mm = grid.offsets_mm;
  pattern.span_mm = grid.span_mm;
  pattern.speeds_mm_s = {options.speed_mm_s};
  pattern.two_way = true;
  pattern.tip_travel_mm = grid.tip_travel_mm;
  return PassesAt(pattern, cell);
}

StatusOr<Eigen::MatrixXd> SessionInformation(const Session& session,
                                             const CalibrationParameters& at, bool estimate_latency,
                                             Eigen::VectorXd* metric) {
  ProblemOptions problem_options = ProblemOptions::WithNoiseOf(session);
  problem_options.measurements = MeasurementKind::kEdges;
  problem_options.estimate_latency = estimate_latency;
  CalibrationProblem problem(session, at, problem_options);
  if (metric) *metric = problem.layout().TangentToMetric();
  int residuals = 0;
  return problem.Information(&residuals);
}

StatusOr<std::vector<Eigen::MatrixXd>> PassInformation(const std::vector<PlannedPass>& passes,
                                                       const Scenario& cell, bool estimate_latency,
                                                       const std::optional<RobotNoise>& robot) {
  if (cell.tools.empty()) return Status::InvalidInput("the planner's cell has no tool");
  // The passes noise-free at the cell as known: no jitter, no path noise, its
  // latency; the generator is never drawn from.
  FixedBeamCellOptions cell_options;
  cell_options.latency_ms = cell.sensor.latency_ms.value_or(0.0);
  std::mt19937_64 unused(0);
  StatusOr<std::unique_ptr<FixedBeamCell>> simulated =
      FixedBeamCell::Create(cell, cell_options, &unused);
  if (!simulated.ok()) return simulated.status();
  Session session = cell.SessionSkeleton();
  session.observations.clear();
  session.robot = robot;
  BEAMCAL_RETURN_IF_ERROR(
      RunPasses(passes, cell.tools.front().name, simulated->get(), &session, 0, {}));

  ProblemOptions problem_options = ProblemOptions::WithNoiseOf(session);
  problem_options.measurements = MeasurementKind::kEdges;
  problem_options.estimate_latency = estimate_latency;
  CalibrationProblem problem(session, NominalParameters(cell), problem_options);
  if (problem.has_robot_shifts())
    return Status::InvalidInput("the fixed-beam planner does not plan for robot pose noise");
  StatusOr<Eigen::MatrixXd> jacobian = problem.Jacobian();
  if (!jacobian.ok()) return jacobian.status();
  const int n = problem.num_tangent();
  std::vector<Eigen::MatrixXd> information(passes.size(), Eigen::MatrixXd::Zero(n, n));
  int row = 0;
  for (const CalibrationProblem::Block& b : problem.blocks()) {
    if (!b.active) continue;
    if (b.prior) {  // Of no pass.
      row += b.size;
      continue;
    }
    // RunPasses names observation "p<k>" after pass k.
    const int pass = *PassIndex(session.observations[b.observation].id);
    const Eigen::MatrixXd rows = jacobian->block(row, 0, b.size, n);
    information[pass] += rows.transpose() * rows;
    row += b.size;
  }
  return information;
}

FixedBeamPrecision PrecisionOf(const Eigen::MatrixXd& information, const Eigen::VectorXd& metric) {
  FixedBeamPrecision out;
  const int n = static_cast<int>(information.rows());
  if (n < kToolRow + 3) return out;
  if (metric.size() == n) {
    double ratio = 0.0;
    SmallestInMetric(information, metric, &ratio);
    if (!(ratio > kNullTolerance * kNullTolerance)) return out;
  }
  const Eigen::VectorXd diagonal = information.diagonal();
  if (!(diagonal.minCoeff() > 0.0) || !information.allFinite()) return out;
  // Jacobi scaling makes the test scale-free (radians, mm and ms alike).
  const Eigen::VectorXd scale = diagonal.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd scaled = scale.asDiagonal() * information * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(scaled);
  const Eigen::VectorXd values = eigen.eigenvalues();
  if (!(values.minCoeff() > kMinScaledEigenvalue * values.maxCoeff())) return out;
  const Eigen::MatrixXd covariance = scale.asDiagonal() *
                                     (eigen.eigenvectors() * values.cwiseInverse().asDiagonal() *
                                      eigen.eigenvectors().transpose()) *
                                     scale.asDiagonal();
  out.determined = true;
  out.tool_covariance = covariance.block<3, 3>(kToolRow, kToolRow);
  out.tool_p95_mm = NormQuantile95(out.tool_covariance);
  for (int i = 0; i < 3; ++i) {
    // The rotation tangent is half the angle.
    out.sensor_rotation_sigma(i) = 2.0 * std::sqrt(covariance(i, i));
    out.sensor_position_sigma(i) = std::sqrt(covariance(3 + i, 3 + i));
  }
  if (n > kToolRow + 3) out.latency_sigma_ms = std::sqrt(covariance(n - 1, n - 1));
  return out;
}

bool MeetsTargets(const FixedBeamPlanOptions& options, const FixedBeamPrecision& precision,
                  double fraction) {
  const auto meets = [&](double target, double value) {
    return target <= 0.0 || value <= fraction * target;
  };
  return precision.determined && meets(options.target_mm, precision.tool_p95_mm) &&
         meets(options.sensor_rotation_sigma_deg * kDegToRad,
               precision.sensor_rotation_sigma.maxCoeff()) &&
         meets(options.sensor_position_sigma_mm, precision.sensor_position_sigma.maxCoeff());
}

double PredictedCycleSeconds(const std::vector<PlannedPass>& passes,
                             const FixedBeamCellOptions& timing) {
  double s = 0.0;
  for (size_t i = 0; i < passes.size(); ++i)
    s += PassSeconds(passes[i], i > 0 ? &passes[i - 1].to.translation : nullptr, timing);
  return s;
}

std::vector<int> GreedyPasses(const FixedBeamPlanOptions& options,
                              const std::vector<PlannedPass>& candidates,
                              const std::vector<Eigen::MatrixXd>& candidate_information,
                              Eigen::MatrixXd information, const PlannedPass* last, int max_new,
                              int min_new) {
  std::vector<int> chosen;
  Eigen::Vector3d last_end = last ? last->to.translation : Eigen::Vector3d::Zero();
  const Eigen::VectorXd metric = PlannerMetric(options, static_cast<int>(information.rows()));
  while (static_cast<int>(chosen.size()) < max_new) {
    const FixedBeamPrecision now = PrecisionOf(information, metric);
    if (now.determined && MeetsTargets(options, now, options.aim_fraction) &&
        static_cast<int>(chosen.size()) >= min_new)
      break;
    // Undetermined as the estimate's analysis sees it: the pass that most
    // raises the smallest eigenvalue (E-optimal) per second; else the one
    // that most lowers the tool's variance.
    const double smallest = now.determined ? 0.0 : SmallestInMetric(information, metric);
    // A ridge of 1e-8 of each coordinate's information keeps undetermined
    // directions finite (and large): a pass that determines one gains most.
    const Eigen::MatrixXd ridged =
        information + Eigen::MatrixXd(kRidge * information.diagonal().asDiagonal());
    const Objective objective = ObjectiveFor(options, now);
    const double before = objective(ridged);
    int best = -1;
    double best_score = 0.0;
    for (size_t c = 0; c < candidates.size(); ++c) {
      if (candidate_information[c].isZero(0.0)) continue;  // Meets no beam.
      const double gain =
          now.determined
              ? before - objective(ridged + candidate_information[c])
              : SmallestInMetric(information + candidate_information[c], metric) - smallest;
      const double cost =
          options.per_second
              ? PassSeconds(candidates[c], last || !chosen.empty() ? &last_end : nullptr,
                            options.timing)
              : 1.0;
      if (gain / cost > best_score) {
        best_score = gain / cost;
        best = static_cast<int>(c);
      }
    }
    if (best < 0) break;  // No candidate adds anything.
    information += candidate_information[best];
    last_end = candidates[best].to.translation;
    chosen.push_back(best);
  }
  return chosen;
}

StatusOr<FixedBeamPlan> PlanFixedBeam(const FixedBeamPlanOptions& options,
                                      const Scenario& nominal) {
  StatusOr<std::vector<PlannedPass>> seed = FixedBeamSeedPasses(options, nominal);
  if (!seed.ok()) return seed.status();
  StatusOr<std::vector<PlannedPass>> candidates = FixedBeamCandidatePasses(options, nominal);
  if (!candidates.ok()) return candidates.status();
  StatusOr<std::vector<Eigen::MatrixXd>> seed_information =
      PassInformation(*seed, nominal, options.estimate_latency);
  if (!seed_information.ok()) return seed_information.status();
  StatusOr<std::vector<Eigen::MatrixXd>> candidate_information =
      PassInformation(*candidates, nominal, options.estimate_latency);
  if (!candidate_information.ok()) return candidate_information.status();

  FixedBeamPlan plan;
  plan.passes = *seed;
  plan.seed_passes = static_cast<int>(seed->size());
  Eigen::MatrixXd information = seed_information->front();
  for (size_t i = 1; i < seed_information->size(); ++i) information += (*seed_information)[i];
  const Eigen::VectorXd metric = PlannerMetric(options, static_cast<int>(information.rows()));
  if (!PrecisionOf(information, metric).determined)
    return Status::Unobservable("the fixed-beam seed passes do not determine every unknown here");
  const std::vector<int> chosen =
      GreedyPasses(options, *candidates, *candidate_information, information, &seed->back(),
                   options.max_passes - plan.seed_passes);
  for (int c : chosen) {
    plan.passes.push_back((*candidates)[c]);
    information += (*candidate_information)[c];
  }
  plan.predicted = PrecisionOf(information, metric);
  plan.predicted_cycle_time_s = PredictedCycleSeconds(plan.passes, options.timing);
  plan.reaches_target =
      plan.predicted.determined && MeetsTargets(options, plan.predicted, options.aim_fraction);
  return plan;
}

}  // namespace beamcal
