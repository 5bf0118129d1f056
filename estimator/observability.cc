#include "estimator/observability.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <functional>

#include "core/text.h"
#include "estimator/edge_points.h"
#include "estimator/motion_analysis.h"
#include "glog/logging.h"

namespace beamcal {
namespace {

// A coordinate (or block) moved by less than this share of a unit null
// direction (physical metric) is not involved in it.
constexpr double kInvolved = 1e-3;

std::string Direction(const Eigen::Vector3d& v) {
  Eigen::Vector3d u = v.normalized();
  // A direction has no sign: show the one whose first shown component is
  // positive (not the largest: two of equal size would flip with rounding).
  for (int i = 0; i < 3; ++i)
    if (std::abs(u(i)) >= 5e-4) {
      if (u(i) < 0.0) u = -u;
      break;
    }
  for (int i = 0; i < 3; ++i)
    if (std::abs(u(i)) < 5e-4) u(i) = 0.0;  // No "-0.000".
  return FormatPoint(u);
}

std::string Number(double v) { return FormatNumber("%.3g", v); }

bool IsVertical(const Eigen::Vector3d& v) {
  return std::abs(v.normalized().z()) > std::cos(1.0 * kDegToRad);
}

// Rank of a small block of null vectors (rows of one parameter block).
int BlockRank(const Eigen::MatrixXd& block, double tol) {
  if (block.size() == 0) return 0;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(block);
  int rank = 0;
  for (int i = 0; i < svd.singularValues().size(); ++i) rank += svd.singularValues()(i) > tol;
  return rank;
}

Eigen::Vector3d DominantDirection(const Eigen::MatrixXd& block) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(block, Eigen::ComputeThinU);
  return svd.matrixU().col(0);
}

// The located TCP of each observation in {S}: tcp_S, else fitted to its
// edges, else (edges that do not fix it) where `parameters` put it.
std::vector<Eigen::Vector3d> LocatedTcps(const Session& session,
                                         const CalibrationParameters& parameters) {
  std::vector<Eigen::Vector3d> points;
  for (const Observation& o : session.observations) {
    const Tool* tool = session.FindTool(o.tool);
    std::optional<Eigen::Vector3d> m = o.tcp_in_sensor;
    if (!m) m = FitTcpToEdges(o, session.sensor, tool->radius);
    if (!m) {
      const int k = static_cast<int>(tool - session.tools.data());
      m = parameters.base_from_sensor.Inverse() *
          (o.base_from_flange * parameters.tcp_in_flange[k]);
    }
    points.push_back(*m);
  }
  return points;
}

// Largest distance of the used points from their centroid, and of their
// distance from the line through it along `axis` (unit, in {S}).
double Spread(const Observability& obs, const std::vector<bool>& used,
              const Eigen::Vector3d& axis = Eigen::Vector3d::Zero()) {
  double spread = 0.0;
  for (size_t i = 0; i < obs.points.size(); ++i) {
    if (!used[i]) continue;
    const Eigen::Vector3d d = obs.points[i] - obs.centroid;
    spread = std::max(spread, (d - d.dot(axis) * axis).norm());
  }
  return spread;
}

// Whether the located TCPs scatter about their centre no more than the
// session's sigma_tcp explains (RMS distance at most twice the sqrt(3)
// sigma of noise alone): a pivot whose spread is its noise.
bool PivotWithinNoise(const Observability& obs, const Session& session) {
  const std::optional<Eigen::Vector3d> sigma = session.sensor.TcpSigma();
  if (!sigma || obs.points.empty()) return false;
  double sum = 0.0;
  for (const Eigen::Vector3d& m : obs.points) sum += (m - obs.centroid).squaredNorm();
  return std::sqrt(sum / obs.points.size()) <= 2.0 * sigma->norm();
}

// The words for the sensor rotation directions of the null space
// (`rotations`: 3 x k, full angles, unit columns).
std::string DescribeRotation(const Eigen::MatrixXd& rotations, const Observability& obs,
                             const std::vector<bool>& used, const CalibrationParameters& x) {
  const int num_rot = static_cast<int>(rotations.cols());
  const Eigen::Matrix3d r = x.base_from_sensor.RotationMatrix();
  const Eigen::Vector3d axis_b = rotations.col(0).normalized();
  const std::string about = num_rot == 3 ? "" : " about " + Direction(axis_b) + " in {B}";
  const double spread = Spread(obs, used);
  if (num_rot == 3 || spread == 0.0) {
    std::string text = "sensor rotation" + about +
                       " is undetermined: the TCP was always located at one point of the sensor " +
                       FormatPoint(obs.centroid) + " in {S} (pivot-like";
    if (spread > 0.0) text += ", within " + Number(spread) + " mm";
    text += "); translate the flange so the TCP visits other sensor positions in two directions";
    if (obs.centroid.norm() > 0.0)
      text += "; until then the sensor position is known only through that point, at " +
              FormatPoint(x.base_from_sensor.translation + r * obs.centroid) + " in {B}";
    return text;
  }
  const Eigen::Vector3d axis_s = r.transpose() * axis_b;
  if (num_rot == 1 && Spread(obs, used, axis_s) <= kInvolved * spread)
    return "sensor rotation" + about +
           " is undetermined: the TCP was always located on one line of the sensor, along " +
           Direction(axis_s) + " in {S}; move the TCP to sensor positions off that line";
  return "sensor rotation" + about +
         " is undetermined (it trades off with the tool direction): add pure translations of the "
         "flange in two directions, or rotations at another flange position";
}

// The words for the null space `n` (physical coordinates, orthonormal columns).
std::vector<std::string> Describe(const Eigen::MatrixXd& n, const CalibrationProblem& problem,
                                  const Session& session, const Observability& obs,
                                  const std::vector<bool>& used, const CalibrationParameters& x) {
  std::vector<std::string> words;
  if (n.cols() == 0) return words;
  const MotionSummary motions = AnalyzeMotions(session);

  // Split into directions that rotate the sensor and directions that do not.
  Eigen::JacobiSVD<Eigen::MatrixXd> rot_svd(n.topRows(3), Eigen::ComputeFullV);
  const Eigen::MatrixXd rotated = n * rot_svd.matrixV();
  int num_rot = 0;
  for (int i = 0; i < rot_svd.singularValues().size(); ++i)
    num_rot += rot_svd.singularValues()(i) > kInvolved;
  if (num_rot > 0)
    words.push_back(DescribeRotation(rotated.topLeftCorner(3, num_rot), obs, used, x));
  const Eigen::MatrixXd without_rotation = rotated.rightCols(n.cols() - num_rot);
  // No middleRows below without non-rotating directions: Eigen's middleRows
  // of a matrix without columns offsets a null pointer.

  // Per tool: how many non-rotating null directions involve its offset.
  const auto& offset_tools = problem.offset_tools();
  const ParameterLayout layout = problem.layout();
  for (size_t j = 0; j < offset_tools.size() && without_rotation.cols() > 0; ++j) {
    const Eigen::MatrixXd block = without_rotation.middleRows(layout.Offset(j), 3);
    const int rank = BlockRank(block, kInvolved);
    if (rank == 0) continue;
    const Tool& tool = session.tools[offset_tools[j]];
    const ToolMotions* m = motions.Find(tool.name);
    const size_t axes = m ? m->rotation_axes.size() : 0;
    if (rank >= 2 || axes == 0) {
      words.push_back("tool " + tool.name +
                      ": its offset and the sensor position cannot be separated (the flange never "
                      "rotated while " +
                      tool.name + " was mounted): add rotations about two non-parallel axes");
      continue;
    }
    // The offset direction in {B} at the tool's first observation.
    Eigen::Vector3d direction = DominantDirection(block);
    if (m)
      direction =
          session.observations[m->observations.front()].base_from_flange.rotation * direction;
    std::string text =
        "tool " + tool.name + ": offset along " + Direction(direction) +
        " in {B} and the sensor position along it move together (every rotation of " + tool.name +
        " is about one axis, " + Direction(m->rotation_axes.front()) +
        "): add a rotation about a non-parallel axis (tilt the tool)";
    if (IsVertical(direction)) text += ", or give priors.sensor_height";
    words.push_back(text);
  }
  // Radii (estimated from edges) that the edges cannot separate.
  for (size_t j = 0; j < problem.radius_tools().size() && without_rotation.cols() > 0; ++j) {
    if (BlockRank(without_rotation.middleRows(layout.Radius(j), 1), kInvolved) == 0) continue;
    words.push_back("tool " + session.tools[problem.radius_tools()[j]].name +
                    ": its radius is undetermined from the edges (they do not separate it from the "
                    "TCP position): do not estimate it, or scan the ball from more directions");
  }
  if (problem.estimates_edge_lag() && without_rotation.cols() > 0 &&
      BlockRank(without_rotation.middleRows(layout.EdgeLag(), 1), kInvolved) > 0)
    words.push_back(
        "the edges' lag (beam latency x scan speed) is undetermined: scan each way (two-way) so "
        "that it separates from the TCP");
  if (problem.estimates_latency() && without_rotation.cols() > 0 &&
      BlockRank(without_rotation.middleRows(layout.Latency(), 1), kInvolved) > 0)
    words.push_back(
        "the latency is undetermined: it shifts every edge along its path as a TCP shift does; "
        "pass each beam both ways, or at two speeds");
  // Sensor position directions that no tool explains (e.g. no measurements).
  if (words.empty())
    words.push_back("sensor position along " + Direction(DominantDirection(n.middleRows(3, 3))) +
                    " in {B} is undetermined: the session has too few measurements");
  return words;
}

// The rows of a tall matrix as they come: up to `max_rows` the rows
// themselves, beyond that the R factor of their QR decomposition (n x n,
// R^T R = A^T A: the same singular values and right singular vectors to
// rounding), updated a chunk of rows at a time.
class RowReducer {
 public:
  RowReducer(int n, int max_rows) : n_(n), max_rows_(std::max(max_rows, n)) {}

  // A row expression (a template: a row of a column-major matrix as an
  // Eigen::RowVectorXd argument was a heap copy per row).
  template <typename Row>
  void Add(const Eigen::MatrixBase<Row>& row) {
    ++num_rows_;
    if (!reduced_) {
      if (dense_rows_ == dense_.rows())
        dense_.conservativeResize(std::max<Eigen::Index>(64, 2 * dense_.rows()), n_);
      dense_.row(dense_rows_++) = row;
      if (dense_rows_ > max_rows_) Reduce();
      return;
    }
    chunk_.row(chunk_rows_++) = row;
    if (chunk_rows_ == chunk_.rows()) Reduce();
  }
  // Every row added so far, or their R.
  Eigen::MatrixXd Rows() {
    if (reduced_) {
      Reduce();
      return r_;
    }
    return dense_.topRows(dense_rows_);
  }
  int num_rows() const { return num_rows_; }

 private:
  static constexpr int kChunk = 1024;

  // R of [R; the rows not yet in it].
  void Reduce() {
    Eigen::MatrixXd stacked;
    if (!reduced_) {
      stacked = Rows();
      dense_.resize(0, n_);
      dense_rows_ = 0;
      reduced_ = true;
      chunk_.resize(kChunk, n_);
    } else {
      if (chunk_rows_ == 0) return;
      stacked.resize(n_ + chunk_rows_, n_);
      stacked << r_, chunk_.topRows(chunk_rows_);
      chunk_rows_ = 0;
    }
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(stacked);
    r_ = qr.matrixQR().topRows(n_).triangularView<Eigen::Upper>();
  }

  int n_, max_rows_;
  int num_rows_ = 0;
  bool reduced_ = false;
  Eigen::MatrixXd dense_;  // Its first dense_rows_ rows are the rows so far.
  Eigen::Index dense_rows_ = 0;
  Eigen::MatrixXd r_, chunk_;
  int chunk_rows_ = 0;
};

// The indices of the column-scaled geometric Jacobian `g` (Driels &
// Pathre), over its first obs->rank singular values.
void SetIndices(const Eigen::MatrixXd& g, Observability* obs) {
  const int n = static_cast<int>(g.cols());
  Eigen::VectorXd column = g.colwise().norm().transpose();
  for (int i = 0; i < n; ++i)
    if (!(column(i) > 0.0)) column(i) = 1.0;
  Eigen::VectorXd s = Eigen::VectorXd::Zero(n);
  if (g.rows() > 0) {
    const Eigen::VectorXd values =
        Eigen::JacobiSVD<Eigen::MatrixXd>(g * column.cwiseInverse().asDiagonal()).singularValues();
    s.head(values.size()) = values;
  }
  obs->scaled_singular_values = s;
  if (obs->rank == 0) return;
  const Eigen::VectorXd observed = s.head(obs->rank);
  obs->e_optimality = observed(obs->rank - 1);
  obs->condition_number = obs->e_optimality > 0.0 ? observed(0) / obs->e_optimality : INFINITY;
  obs->log_d_optimality = observed.array().max(1e-300).log().sum();
}

}  // namespace

namespace {

// Calls `take` with each active block of the problem and its Jacobian rows
// (size x num_tangent, dense, in a buffer reused between blocks).
using BlockRows = std::function<void(const CalibrationProblem::Block&, Eigen::MatrixXd*)>;
using RowSource = std::function<Status(const BlockRows& take)>;

StatusOr<Observability> AnalyzeRows(CalibrationProblem& problem, const Session& session,
                                    const ObservabilityOptions& options, const RowSource& source);

}  // namespace

StatusOr<Observability> AnalyzeObservability(CalibrationProblem& problem, const Session& session,
                                             const ObservabilityOptions& options,
                                             const CalibrationProblem::JacobianVisitor& also) {
  // The rows as they are evaluated: no Jacobian of a million measurements
  // held beside the problem.
  const int n = problem.num_tangent();
  return AnalyzeRows(problem, session, options, [&](const BlockRows& take) {
    Eigen::MatrixXd g;
    return problem.VisitJacobian(false, [&](const CalibrationProblem::Block* b, int size, int width,
                                            const int* cols, const double* values) {
      if (also) also(b, size, width, cols, values);
      g.setZero(size, n);
      for (int i = 0; i < size; ++i)
        for (int a = 0; a < width; ++a) g(i, cols[a]) = values[i * width + a];
      take(*b, &g);
    });
  });
}

namespace {

StatusOr<Observability> AnalyzeRows(CalibrationProblem& problem, const Session& session,
                                    const ObservabilityOptions& options, const RowSource& source) {
  BEAMCAL_CHECK_OPTIONS(options);
  const int n = problem.num_tangent();
  const CalibrationParameters x = problem.Parameters();
  Observability obs;
  obs.num_parameters = n;

  // The lever arms: located TCPs, centred on their centroid so that the
  // rotation columns hold only the spread of the points (the rest of a
  // rotation is a translation of the sensor, already a column).
  obs.points = LocatedTcps(session, x);
  std::vector<bool> used(session.observations.size(), false);
  int num_used = 0;
  for (const CalibrationProblem::Block& b : problem.blocks())
    if (b.active && !b.prior && !used[b.observation]) {
      used[b.observation] = true;
      obs.centroid += obs.points[b.observation];
      ++num_used;
    }
  if (num_used > 0) obs.centroid /= num_used;

  // The geometric Jacobian in coordinates (d, p_c, t, radius): d the
  // rotation tangent (half angle, Exp(2 d) R), p_c the sensor point at the
  // centroid, p_c = p + R c. A block's residual depends on the predicted TCP
  // in {S}, R^T (y - p), through some G, so its p columns are J_p = -G R^T
  // and, with the measured lever arm R (m - c) in place of y - p - R c, its
  // rotation columns are G R^T [R (m - c)]_x 2 = -2 J_p [R (m - c)]_x.
  // A latched edge has no measured lever arm (its pose moves with each edge):
  // its own rotation columns, moved to the centroid (p = p_c - R c adds
  // 2 J_p [R c]_x), are already geometric, the model's edge lying on the
  // measured path. The Jacobian's rows are the active blocks' (a left-out
  // outlier has none); the measurements' rows go to `rows` (all of them or
  // their R), the priors' (a few) are kept.
  const Eigen::Matrix3d r = x.base_from_sensor.RotationMatrix();
  RowReducer rows(n, options.max_dense_rows);
  std::vector<Eigen::RowVectorXd> prior_rows;
  const Status evaluated =
      source([&](const CalibrationProblem::Block& b, Eigen::MatrixXd* rows_of) {
        Eigen::MatrixXd& g = *rows_of;
        if (b.latched)
          g.block(0, 0, b.size, 3) += 2.0 * g.block(0, 3, b.size, 3) * Skew(r * obs.centroid);
        else if (!b.prior)
          g.block(0, 0, b.size, 3) = -2.0 * g.block(0, 3, b.size, 3) *
                                     Skew(r * (obs.points[b.observation] - obs.centroid));
        for (int i = 0; i < b.size; ++i)
          if (b.prior)
            prior_rows.push_back(g.row(i));
          else
            rows.Add(g.row(i));
      });
  if (!evaluated.ok()) return evaluated;
  const Eigen::MatrixXd measured = rows.Rows();
  const int num_total = rows.num_rows() + static_cast<int>(prior_rows.size());
  // The measurements' rows, then the priors' (blocks() order: the prior last).
  Eigen::MatrixXd g(measured.rows() + prior_rows.size(), n);
  g.topRows(measured.rows()) = measured;
  for (size_t i = 0; i < prior_rows.size(); ++i) g.row(measured.rows() + i) = prior_rows[i];

  // The judgement, in the physical metric (rotations about the centroid as
  // mm at kLeverArmMm, lengths in mm), where every column says how far the
  // measurements move per mm: a direction is undetermined when a unit move
  // along it shifts them by less than null_tolerance of what the best
  // direction of the measurements does. A prior is a constraint of the
  // geometry whatever its sigma: its rows count at that reference weight
  // (its sigma shows in the covariance). A common factor on every sigma
  // scales all singular values alike: no rank change. (R D is the R of the
  // rows scaled by D.)
  const Eigen::VectorXd metric = problem.layout().TangentToMetric();
  Eigen::MatrixXd g_phys = g * metric.cwiseInverse().asDiagonal();
  const int num_measured = static_cast<int>(measured.rows());
  Eigen::VectorXd s = Eigen::VectorXd::Zero(n);
  Eigen::MatrixXd v = Eigen::MatrixXd::Identity(n, n);
  auto decompose = [&] {
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(g_phys, Eigen::ComputeFullV);
    s.head(svd.singularValues().size()) = svd.singularValues();
    v = svd.matrixV();
  };
  // Without prior rows the reference is the largest singular value of the
  // same decomposition: one SVD.
  double reference = 1.0;
  if (g_phys.rows() == num_measured) {
    if (num_measured > 0) {
      decompose();
      reference = s(0);
    }
  } else {
    if (num_measured > 0)
      reference =
          Eigen::JacobiSVD<Eigen::MatrixXd>(g_phys.topRows(num_measured)).singularValues()(0);
    for (int i = num_measured; i < g_phys.rows(); ++i)
      if (g_phys.row(i).norm() > 0.0) g_phys.row(i) *= reference / g_phys.row(i).norm();
    if (num_total > 0) decompose();
  }
  while (obs.rank < n && s(obs.rank) > options.null_tolerance * reference) ++obs.rank;
  if (!options.rank_only) SetIndices(g, &obs);

  // Null directions back to the problem's tangent coordinates (p = p_c -
  // R c: dp = dp_c + 2 [R c]_x d), then orthonormal in the physical metric.
  const int num_null = n - obs.rank;
  // Without null directions, no row blocks at all: Eigen's middleRows of a
  // matrix without columns offsets a null pointer.
  Eigen::MatrixXd null_phys(n, 0);
  if (num_null > 0) {
    Eigen::MatrixXd null_tangent = metric.cwiseInverse().asDiagonal() * v.rightCols(num_null);
    null_tangent.middleRows(3, 3) += 2.0 * Skew(r * obs.centroid) * null_tangent.topRows(3);
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(metric.asDiagonal() * null_tangent, Eigen::ComputeThinU);
    null_phys = svd.matrixU();
  }
  obs.null_space = metric.cwiseInverse().asDiagonal() * null_phys;
  obs.determined.assign(n, true);
  for (int i = 0; i < n && num_null > 0; ++i)
    obs.determined[i] = null_phys.row(i).norm() <= kInvolved;
  if (!options.rank_only) obs.unobservable = Describe(null_phys, problem, session, obs, used, x);
  return obs;
}

}  // namespace

std::vector<std::string> WeakDirections(const Eigen::MatrixXd& covariance,
                                        const Observability& observability,
                                        const CalibrationProblem& problem, const Session& session,
                                        const ObservabilityOptions& options) {
  const int n = problem.num_tangent();
  CHECK_EQ(covariance.rows(), n);
  // Full angles to the physical metric; leave out the undetermined directions.
  Eigen::VectorXd metric = Eigen::VectorXd::Ones(n);
  metric.head<3>().setConstant(kLeverArmMm);
  const Eigen::MatrixXd null_phys =
      problem.layout().TangentToMetric().asDiagonal() * observability.null_space;
  const Eigen::MatrixXd project =
      Eigen::MatrixXd::Identity(n, n) - null_phys * null_phys.transpose();
  const Eigen::MatrixXd cov =
      project * metric.asDiagonal() * covariance * metric.asDiagonal() * project;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (cov + cov.transpose()));
  std::vector<std::string> words;
  for (int k = n - 1; k >= 0; --k) {
    const double sigma = std::sqrt(std::max(0.0, eig.eigenvalues()(k)));
    if (!(sigma > options.weak_sigma_mm)) break;
    const Eigen::VectorXd u = eig.eigenvectors().col(k);
    // The block that moves most along this direction names it.
    int best = 0;  // 0 rotation, 1 position, 2 + j tool j, then radii.
    double best_share = u.head<3>().norm();
    if (u.segment<3>(3).norm() > best_share) best = 1, best_share = u.segment<3>(3).norm();
    const auto& tools = problem.offset_tools();
    for (size_t j = 0; j < tools.size(); ++j)
      if (u.segment<3>(6 + 3 * j).norm() > best_share)
        best = 2 + static_cast<int>(j), best_share = u.segment<3>(6 + 3 * j).norm();
    const double part = sigma * best_share;
    if (best == 0) {
      const double spread =
          Spread(observability, std::vector<bool>(observability.points.size(), true));
      words.push_back("sensor rotation about " + Direction(u.head<3>()) +
                      " in {B} is weakly determined: 1-sigma " +
                      Number(part / kLeverArmMm * kRadToDeg) + " deg (" +
                      (PivotWithinNoise(observability, session)
                           ? "pivot-like: the located TCPs lie within " + Number(spread) +
                                 " mm of their centre in {S}, no more than their noise alone "
                                 "spreads them; translate the flange so the TCP visits other "
                                 "sensor positions in two directions)"
                           : "the located TCPs lie within " + Number(spread) +
                                 " mm of their centre in {S}; TCP positions farther apart "
                                 "determine it better)"));
    } else if (best == 1) {
      words.push_back("sensor position along " + Direction(u.segment<3>(3)) +
                      " in {B} is weakly determined: 1-sigma " + Number(part) + " mm");
    } else {
      const int j = best - 2;
      words.push_back("tool " + session.tools[tools[j]].name + ": offset along " +
                      Direction(u.segment<3>(6 + 3 * j)) +
                      " in {F} is weakly determined: 1-sigma " + Number(part) + " mm");
    }
  }
  return words;
}

}  // namespace beamcal
