// Which parameter combinations a session determines, and in words what to do
// about the others.
#ifndef BEAMCAL_ESTIMATOR_OBSERVABILITY_H_
#define BEAMCAL_ESTIMATOR_OBSERVABILITY_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/option_check.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"

namespace beamcal {

struct ObservabilityOptions {
  // In the physical metric (rotations about the located TCPs' centroid as
  // mm at kLeverArmMm, lengths in mm), a direction along which a unit move
  // shifts the measurements by less than this fraction of what the best
  // direction shifts them is not determined by the geometry of the data:
  // 1e-3 is a spread of the located TCPs under about 0.1 mm for the sensor
  // rotation, flange rotations under about 0.06 deg for a tool offset. No
  // sigma enters, so the rank is the same at any declared noise level.
  double null_tolerance = 1e-3;
  // A determined direction whose 1-sigma exceeds this (mm; rotations count
  // as mm at kLeverArmMm) is weakly determined: a warning with its sigma.
  double weak_sigma_mm = 1.0;
  // Up to this many Jacobian rows the analysis holds them all; beyond, it
  // reduces them as they come to their QR factor R (unknowns x unknowns,
  // the same singular values and right singular vectors to rounding): a
  // session of 100,000 located TCPs no longer holds five dense copies.
  int max_dense_rows = 4096;
  // Only the rank, the null space and `determined`: no indices and no words,
  // for a stage that only asks whether an unknown is determined (another SVD
  // of the Jacobian, and the motion analysis where one is not).
  bool rank_only = false;

  Status Check() const {
    return OptionCheck("ObservabilityOptions")
        .Greater("weak_sigma_mm", weak_sigma_mm, 0.0)
        .Greater("null_tolerance", null_tolerance, 0.0)
        .AtLeast("max_dense_rows", max_dense_rows, 0)
        .Less("null_tolerance", null_tolerance, 1.0);
  }
};

struct Observability {
  int num_parameters = 0;
  int rank = 0;  // Number of determined directions.
  // Indices of the column-scaled geometric Jacobian (Driels & Pathre
  // scaling), over its first `rank` singular values: singular values (descending),
  // condition number, log of their product (D-optimality, Borm & Menq) and
  // the smallest (E-optimality).
  Eigen::VectorXd scaled_singular_values;
  double condition_number = 0.0;
  double log_d_optimality = 0.0;
  double e_optimality = 0.0;
  // Undetermined directions: columns in the tangent coordinates of
  // CalibrationProblem (rotation tangent = half angle), orthonormal in the
  // physical metric (ParameterLayout::TangentToMetric()).
  Eigen::MatrixXd null_space;
  // Per tangent coordinate: false when an undetermined direction moves it.
  std::vector<bool> determined;
  std::vector<std::string> unobservable;  // In words a user can act on.
  // The located TCPs in {S} the analysis took as lever arms (tcp_S, else
  // fitted to the edges, else predicted), one per session observation, and
  // their centroid over the observations the problem uses.
  std::vector<Eigen::Vector3d> points;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();

  bool complete() const { return rank == num_parameters; }
};

// Structural observability of `problem` at its current values, judged from
// the geometry of the data (DESIGN.md, "Joint estimate"): the Jacobian of
// each measurement written in {B}, R m_j + p - (R_Fj t + p_Fj), whose
// rotation lever arm is the located TCP m_j itself, not the prediction. At a
// noisy estimate the prediction differs from m_j by the residual, which would
// otherwise act as a lever arm of its own (a pivot's rotation would look
// determined by its tip residuals). Edges get the same treatment through the
// located TCP of their observation. Priors enter as they are. `also`, where
// given, gets every block's rows as CalibrationProblem::VisitJacobian(false,
// ...) hands them (InformationSum: one evaluation of the Jacobian for both).
StatusOr<Observability> AnalyzeObservability(
    CalibrationProblem& problem, const Session& session, const ObservabilityOptions& options = {},
    const CalibrationProblem::JacobianVisitor& also = nullptr);

// The determined directions whose 1-sigma in `covariance` (mm and full
// angles in problem.labels() order, as ParameterCovariance) exceeds
// options.weak_sigma_mm, each as a sentence with its sigma.
std::vector<std::string> WeakDirections(const Eigen::MatrixXd& covariance,
                                        const Observability& observability,
                                        const CalibrationProblem& problem, const Session& session,
                                        const ObservabilityOptions& options = {});

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_OBSERVABILITY_H_
