// The joint least-squares problem of a session: parameter blocks, residual
// blocks, and the whitened Jacobian. The joint estimate, its covariance and
// the Cramer-Rao bound are all computed through this one class.
#ifndef BEAMCAL_ESTIMATOR_CALIBRATION_PROBLEM_H_
#define BEAMCAL_ESTIMATOR_CALIBRATION_PROBLEM_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ceres/ceres.h"
#include "ceres/manifold.h"
#include "core/geometry.h"
#include "core/session.h"
#include "core/status.h"
#include "residuals/correlated_rows_cost.h"
#include "residuals/edge_error.h"
#include "residuals/robot_shift.h"

namespace beamcal {

// The unknowns: H_S^B and, per session tool (in session order), the offset and
// the ball radius. Reference tools keep their given offset.
struct CalibrationParameters {
  Pose base_from_sensor;
  std::vector<Eigen::Vector3d> tcp_in_flange;
  std::vector<double> radius;
  // The edges' lag along their scan, mm (beam latency x scan speed;
  // BeamEdgeLagError). 0 unless estimated.
  double edge_lag = 0.0;
  // The latency of latched edges (LatchedEdgeError), ms: the session's known
  // latency_ms, or estimated.
  double latency_ms = 0.0;

  // Every tool at the session's values: reference offsets, zero otherwise.
  static CalibrationParameters FromSession(const Session& session);

  // No NaN or infinity in any block (a solve from overflowing data).
  bool AllFinite() const;
};

// Which measurement an observation contributes.
enum class MeasurementKind {
  kPoints,  // The located TCP where there is one, else the edges.
  kEdges,   // The raw edges where there are any, else the located TCP.
};

enum class LossType { kNone, kHuber, kCauchy };

// Rotations are compared with lengths at this lever arm: 1 mrad = 0.1 mm.
constexpr double kLeverArmMm = 100.0;

// Where each estimated unknown sits among the tangent coordinates of the
// problem (the rows of its information and covariance): the sensor rotation
// (3; tangent d of ceres::EigenQuaternionManifold, half the rotation angle),
// the sensor position (3), per unknown tool its offset (3), per estimated
// radius the radius (1), then the edge lag (1) and the latency (1, ms) if
// estimated.
struct ParameterLayout {
  static constexpr int kRotation = 0;
  static constexpr int kPosition = 3;

  int num_offsets = 0;
  int num_radii = 0;
  bool edge_lag = false;
  bool latency = false;
  // The latched edges' RMS flange speed, mm/ms: what one ms of latency moves
  // an edge (its metric for the observability analysis).
  double latency_mm_per_ms = 0.0;

  // First coordinate of the j-th offset / radius block, of the lag and of
  // the latency.
  int Offset(int j) const { return 6 + 3 * j; }
  int Radius(int j) const { return 6 + 3 * num_offsets + j; }
  int EdgeLag() const { return 6 + 3 * num_offsets + num_radii; }
  int Latency() const { return EdgeLag() + (edge_lag ? 1 : 0); }
  int size() const { return Latency() + (latency ? 1 : 0); }

  // Per coordinate, tangent to physical units: the full rotation angle
  // dtheta = 2 d (rad), lengths as they are (mm).
  Eigen::VectorXd TangentToPhysical() const;
  // Per coordinate, tangent to the metric where the observability analysis
  // draws its line: a rotation tangent d is worth 2 d kLeverArmMm mm.
  Eigen::VectorXd TangentToMetric() const;
};

struct ProblemOptions {
  MeasurementKind measurements = MeasurementKind::kPoints;
  LossType loss = LossType::kNone;
  // Scale of the robust loss, in units of the whitened residual (sigma).
  double loss_scale = 2.0;
  // Estimate each (non-reference) tool's ball radius from the edges.
  bool estimate_radius = false;
  // Estimate the edges' lag (one for the session) from the edges.
  bool estimate_edge_lag = false;
  // Estimate the latency of the latched edges (those with a flange velocity)
  // rather than hold it at the session's latency_ms.
  bool estimate_latency = false;
  // Noise of a located TCP per axis of {S} and of an edge position, mm.
  Eigen::Vector3d sigma_tcp = Eigen::Vector3d::Constant(0.01);
  double sigma_edge = 0.01;
  // Add the session's robot pose noise (Session::RobotNoiseOf) to each
  // located TCP's noise. Off where the sensor's noise is to be estimated
  // (one variance factor cannot split the two).
  bool robot_noise = true;
  // Residual blocks left out (outliers): per observation, the point and each
  // edge. Empty means none.
  std::vector<bool> drop_point;
  std::vector<std::vector<bool>> drop_edge;
  // Optional prior (TangentPriorError) holding the estimated blocks near
  // `tangent_prior_anchor` along the columns of `tangent_prior_directions`
  // (tangent coordinates, rows as CalibrationProblem::labels(), scaled by the
  // prior's inverse sigma). Not a measurement: left out of blocks(),
  // BlockResiduals() and Information().
  Eigen::MatrixXd tangent_prior_directions;
  std::optional<CalibrationParameters> tangent_prior_anchor;

  Status Check() const;

  // The session's noise levels, 0.01 mm (the default sigma_edge) where it
  // gives none: for analyses at a given point (observability, bounds,
  // residuals); the joint estimate finds unknown levels from the data.
  static ProblemOptions WithNoiseOf(const Session& session);
};

// One vector per block (BlockResiduals(), BlockErrorsMm()) in one buffer:
// a million blocks' residuals without a million allocations, which cost
// more than their evaluation and stayed in the heap beside the problem.
class BlockVectors {
 public:
  BlockVectors() = default;
  // Room for `num_blocks` vectors of `num_values` values in all.
  void Reserve(size_t num_blocks, size_t num_values) {
    begin_.reserve(num_blocks + 1);
    values_.reserve(num_values);
  }
  // Appends a vector of `size` values, each `value`.
  void Append(int size, double value) {
    values_.insert(values_.end(), size, value);
    begin_.push_back(values_.size());
  }
  size_t size() const { return begin_.size() - 1; }
  bool empty() const { return size() == 0; }
  Eigen::Map<const Eigen::VectorXd> operator[](size_t b) const {
    return {values_.data() + begin_[b], static_cast<Eigen::Index>(begin_[b + 1] - begin_[b])};
  }
  Eigen::Map<Eigen::VectorXd> operator[](size_t b) {
    return {values_.data() + begin_[b], static_cast<Eigen::Index>(begin_[b + 1] - begin_[b])};
  }

 private:
  std::vector<double> values_;
  std::vector<size_t> begin_{0};
};

// The problem owns its cost functions and one loss shared by every
// measurement block, so that the robust pass, the outlier rounds and the
// analysis reuse one problem: SetLoss() switches the loss, SetOutliers() leaves
// blocks out or puts them back, without a cost function built twice.
class CalibrationProblem {
 public:
  // One residual block and what it measures.
  struct Block {
    ceres::ResidualBlockId id = nullptr;  // nullptr while left out.
    int observation = 0;
    int edge = -1;          // -1 for a located TCP.
    int tool = -1;          // Session tool index; -1 for a prior.
    int size = 0;           // 3 for a point, 1 for an edge or a prior.
    double sigma_mm = 0.0;  // For edges and priors; points are per axis of sigma_tcp.
    bool prior = false;
    // A latched edge (LatchedEdgeError): it depends on the sensor rotation
    // through more than the predicted TCP (the flange origin, the path).
    bool latched = false;
    bool active = true;  // In the problem: false for a left-out outlier.
    // The measurement's residual, whitened by the sensor's noise; and the
    // block's cost in the problem: the same, or with robot pose noise its
    // rows of the group that shares the robot's error (CorrelatedRowsCost).
    // Both owned by the problem.
    ceres::CostFunction* measurement = nullptr;
    ceres::CostFunction* cost = nullptr;
    // With robot pose noise: the group (of robot_groups()) and the logged
    // flange position the robot's error is about; -1 for none.
    int robot_group = -1;
    Eigen::Vector3d flange_position = Eigen::Vector3d::Zero();
    // The cost's parameter blocks (the measurement's first, then a robot
    // shift's u where the block has one).
    std::array<double*, 6> parameters{};
    int num_parameters = 0;
    // The edge's own cost where it is one (not a latched edge, no robot
    // group): blocks of one observation with these join one residual block
    // in a plain least-squares solve (EdgeGroupCost). Owned by the problem.
    const BeamEdgeError* plain_edge = nullptr;
    const BeamEdgeLagError* lag_edge = nullptr;
  };

  CalibrationProblem(const Session& session, const CalibrationParameters& initial,
                     const ProblemOptions& options);
  ~CalibrationProblem();

  ceres::Problem& problem() { return *problem_; }
  // Every block the options' measurements give, active or left out.
  const std::vector<Block>& blocks() const { return blocks_; }
  CalibrationParameters Parameters() const;

  // The loss of every measurement block from now on.
  void SetLoss(LossType type, double scale);
  // Leaves out the marked blocks (per observation: the point, each edge; empty:
  // none) and puts back the others. The layout below follows: a tool whose
  // every block is left out is no longer estimated. Removes a tangent prior.
  void SetOutliers(const std::vector<bool>& drop_point,
                   const std::vector<std::vector<bool>>& drop_edge);
  // TangentPriorError holding estimated_blocks() near `anchor` along the
  // columns of `directions` (as ProblemOptions::tangent_prior_directions).
  void AddTangentPrior(const Eigen::MatrixXd& directions, const CalibrationParameters& anchor);

  // The estimated parameter blocks in covariance order: rotation, position,
  // then per unknown tool its offset, then per estimated radius the radius,
  // then the edge lag if estimated.
  const std::vector<double*>& estimated_blocks() const { return estimated_blocks_; }
  // Tangent sizes of estimated_blocks() and their labels (one per tangent
  // coordinate): rot_x, rot_y, rot_z, p_x, p_y, p_z, <tool>.x, ..., <tool>.radius,
  // edge_lag, latency_ms.
  const std::vector<int>& tangent_sizes() const { return tangent_sizes_; }
  const std::vector<std::string>& labels() const { return labels_; }
  int num_tangent() const { return static_cast<int>(labels_.size()); }
  ParameterLayout layout() const {
    return {static_cast<int>(offset_tools_.size()), static_cast<int>(radius_tools_.size()),
            estimates_edge_lag_, estimates_latency_, latency_mm_per_ms_};
  }
  // Session tool index of each tool offset / radius block.
  const std::vector<int>& offset_tools() const { return offset_tools_; }
  const std::vector<int>& radius_tools() const { return radius_tools_; }
  // Whether the edge lag is estimated (the last tangent coordinate).
  bool estimates_edge_lag() const { return estimates_edge_lag_; }
  // Whether the latency is estimated (after the lag).
  bool estimates_latency() const { return estimates_latency_; }

  // Whitened residuals of every block of blocks() (left out or not) without
  // the loss, in blocks() order, at the current values. A block left out of
  // a robot group is whitened as the group's next block after its active
  // ones (its error given theirs).
  BlockVectors BlockResiduals() const;
  // The measurements' errors in mm (predicted - measured: a located TCP per
  // axis of {S}, an edge along its scan or path), in blocks() order; priors
  // in their sigmas.
  BlockVectors BlockErrorsMm() const;
  // J^T J of the whitened residuals of the active blocks without the loss, in
  // the tangent space of estimated_blocks() (rotation tangent = half the
  // rotation angle, as ceres::EigenQuaternionManifold). Also returns the
  // number of residuals. Fails (NotConverged) where a residual or a derivative
  // is not finite: a session built in code may hold numbers that overflow the
  // arithmetic.
  StatusOr<Eigen::MatrixXd> Information(int* num_residuals);
  // The whitened Jacobian itself, dense, without the loss: rows of the active
  // blocks in blocks() order (block.size rows each), columns as
  // Information(). Fails as it.
  StatusOr<Eigen::MatrixXd> Jacobian();

  // The whitened Jacobian of the active blocks without the loss, block by
  // block, without holding it: per block in blocks() order (then, with
  // `shifts`, each robot shift's prior, block nullptr) its `size` rows of
  // `width` values (row-major) in the columns `cols`, ascending: columns and
  // values as EvaluateJacobian(shifts) holds them. Fails
  // as Information().
  using JacobianVisitor = std::function<void(const Block* block, int size, int width,
                                             const int* cols, const double* values)>;
  Status VisitJacobian(bool shifts, const JacobianVisitor& visit) const;

  int num_observations_used() const { return num_observations_used_; }

  // Blocks whose measurements share one robot pose error: the located TCPs
  // and the edges of one stay of the robot (StayLengths); a latched edge
  // alone (each latched at its own moment of the robot's path).
  //
  // A group with edges (not latched) carries the robot's error as an unknown
  // (RobotShiftedCost): the edges respond to it nonlinearly. The others are
  // whitened by its first-order covariance (CorrelatedRowsCost): a located
  // TCP is linear in it, and a latched edge crosses its beam.
  struct RobotShift {
    double u[3] = {0.0, 0.0, 0.0};  // The TCP's displacement is L u in {B}.
    Eigen::Matrix3d sqrt_covariance = Eigen::Matrix3d::Zero();  // L.
    Eigen::Matrix3d flange_rotation;                            // Of the stay.
    double* tcp_in_flange = nullptr;                            // The tool's offset block.
    RobotShiftPrior prior;
    ceres::ResidualBlockId prior_id = nullptr;
  };
  struct RobotGroup {
    std::vector<int> blocks;  // Indices into blocks(), in order.
    RobotNoise noise;
    // Either the members' residuals and their whitening, which the blocks'
    // costs (CorrelatedRowsCost) read, or the robot's error as an unknown.
    std::unique_ptr<CorrelatedGroup> rows;
    std::unique_ptr<RobotShift> shift;
  };
  const std::vector<RobotGroup>& robot_groups() const { return robot_groups_; }
  // Whether some measurement carries robot pose noise: its whitening then
  // depends on the estimate (through the measurement's Jacobian) and
  // Rewhiten() updates it.
  bool has_robot_noise() const { return !robot_groups_.empty(); }
  // Whether some group carries the robot's error as an unknown (a parameter
  // block of 3 per group besides estimated_blocks(): Information() is their
  // Schur complement, Jacobian() holds them where they are).
  bool has_robot_shifts() const;
  // The squared norm of the robot shifts' priors (sum of |u|^2): their share
  // of the problem's chi-square beside BlockResiduals().
  double RobotShiftSquaredNorm() const;
  // Fits the robot shifts with the estimated blocks held (the residuals of a
  // problem built at given values, as a report shows them).
  Status FitRobotShifts();
  // Whitens each robot group at the current values; returns the largest
  // change of a block's weights relative to their norm (0 without robot
  // noise).
  double Rewhiten();
  // The robot's pose error as block b's measurement (sensor-whitened) sees
  // it, to first order at the current values: dr = G (dp, dtheta), for the
  // reached flange pose (Exp(dtheta) R_F, p_F + dp) about the logged one.
  // size x 6.
  Eigen::MatrixXd RobotPoseJacobian(const Block& b) const;

 private:
  // A new ceres::Problem of the active blocks, and the layout they estimate.
  // The active edges of one observation are one EdgeGroupCost: the same
  // residuals and Jacobian rows, in the same order, the loss still per edge,
  // with Ceres' per-block work once per observation.
  void Build();
  // Adds blocks_[begin, end) (active ones) to problem_ as one EdgeGroupCost
  // where they are edges of one observation that can share it; else false.
  bool AddEdgeGroup(size_t begin, size_t end);
  // Sets the whitening of `group` (or the robot shift's L) at the current
  // values; returns its change relative to its norm.
  double WhitenGroup(const RobotGroup& group);
  double UpdateShift(RobotShift* shift, const RobotNoise& noise);
  // The whitened Jacobian of the active blocks over estimated_blocks(),
  // without the loss; with `shifts`, also of the robot shifts' priors, over
  // the shifts' u after them (in robot_groups() order).
  StatusOr<ceres::CRSMatrix> EvaluateJacobian(bool shifts);

  // Of the session's tools: names and which are references (given offsets).
  std::vector<std::string> tool_names_;
  std::vector<bool> reference_tools_;
  const bool estimate_radius_;
  const bool estimate_edge_lag_;
  const bool estimate_latency_;
  std::vector<std::unique_ptr<ceres::CostFunction>> costs_;
  std::unique_ptr<ceres::LossFunctionWrapper> loss_;
  // The loss the EdgeGroupCosts apply per edge: loss_ where it holds a
  // robust loss, else nullptr. (VisitJacobian evaluates each edge's own
  // cost, never a group.)
  const ceres::LossFunction* group_loss_ = nullptr;
  // The EdgeGroupCosts of the current problem_ and their GroupLosses.
  std::vector<std::unique_ptr<ceres::CostFunction>> group_costs_;
  std::vector<std::unique_ptr<ceres::LossFunction>> group_losses_;
  std::unique_ptr<ceres::CostFunction> tangent_prior_;
  ceres::EigenQuaternionManifold quaternion_manifold_;
  std::unique_ptr<ceres::Problem> problem_;
  // Parameter storage (Ceres keeps pointers into it).
  double rotation_[4];  // x, y, z, w.
  double position_[3];
  std::vector<std::array<double, 3>> offsets_;
  std::vector<double> radii_;
  double edge_lag_ = 0.0;
  bool estimates_edge_lag_ = false;
  double latency_ms_ = 0.0;
  bool estimates_latency_ = false;
  double latency_mm_per_ms_ = 0.0;

  std::vector<Block> blocks_;
  std::vector<RobotGroup> robot_groups_;
  Eigen::Vector3d sigma_tcp_;
  std::vector<double*> estimated_blocks_;
  std::vector<int> tangent_sizes_;
  std::vector<std::string> labels_;
  std::vector<int> offset_tools_;
  std::vector<int> radius_tools_;
  int num_observations_used_ = 0;
};

// The covariance in {S} that robot pose noise adds to a located TCP. The
// reached flange pose is the logged one left-perturbed in {B}, (Exp(dtheta)
// R_F, p_F + dp), dp ~ N(0, sigma_p^2 I), dtheta ~ N(0, sigma_rot^2 I). The
// TCP in {B} then moves to first order by dp + dtheta x a, a = R_F t, so the
// located TCP moves by
//
//   dm = R_S^T (dp - [a]x dtheta),
//
// and its covariance is R_S^T (sigma_p^2 I + sigma_rot^2 [a]x [a]x^T) R_S,
// with [a]x [a]x^T = |a|^2 I - a a^T: the rotation noise acts across the tool
// (a 300 mm tool turns 0.005 deg into 0.026 mm), not along it. The planner
// uses this closed form; the estimator gets the same (and the edges' share)
// from each measurement's Jacobian (CalibrationProblem::RobotPoseJacobian).
Eigen::Matrix3d RobotNoiseCovariance(const RobotNoise& robot,
                                     const Eigen::Matrix3d& sensor_rotation,
                                     const Eigen::Matrix3d& flange_rotation,
                                     const Eigen::Vector3d& tcp_in_flange);

// Per observation, how many observations were taken while the robot stayed
// where it was (the paper's sensor moves its beams about a robot standing
// still): the length of the run of consecutive observations with the same
// tool, the same logged flange pose (bit for bit) and the same robot noise
// that it belongs to. Their located TCPs and edges share one robot error
// (latched edges excepted: each has its own pose).
std::vector<int> StayLengths(const Session& session);

// J^T J of a Jacobian, accumulated row by row (it is tall and stays sparse).
// Columns from `nuisance_begin` on are nuisance unknowns in blocks of 3 that
// no row shares with another (robot shifts): they are eliminated (the Schur
// complement), so that the information is that of the columns before them.
Eigen::MatrixXd InformationFromJacobian(const ceres::CRSMatrix& jacobian, int nuisance_begin = -1);

// The information J^T J of Jacobian rows as CalibrationProblem::VisitJacobian
// hands them, without robot shifts: Information()'s sums, for a caller that
// reduces the same rows otherwise too (the final analysis: one evaluation of
// the Jacobian for the information and the observability).
class InformationSum {
 public:
  explicit InformationSum(int num_tangent)
      : information_(Eigen::MatrixXd::Zero(num_tangent, num_tangent)) {}
  // A block's `size` rows of `width` values in the columns `cols`.
  void Add(int size, int width, const int* cols, const double* values);
  int num_rows() const { return num_rows_; }
  // The information; fails as Information() where it is not finite.
  StatusOr<Eigen::MatrixXd> Take();
  // That failure.
  static Status NotFinite();

 private:
  Eigen::MatrixXd information_;
  int num_rows_ = 0;
};

// The observations' measurement kinds as ProblemOptions would use them: true
// where observation i contributes its edges.
std::vector<bool> UsesEdges(const Session& session, MeasurementKind kind);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_CALIBRATION_PROBLEM_H_
