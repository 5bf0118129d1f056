// What every estimation method reports about its fit, the same way: the
// residual of each observation, whether the fit is consistent with the
// session's noise (and if not, the likely cause), and the warnings that hold
// a result back without refusing it (FORMAT.md, Additions).
#ifndef BEAMCAL_ESTIMATOR_FIT_REPORT_H_
#define BEAMCAL_ESTIMATOR_FIT_REPORT_H_

#include <string>
#include <vector>

#include "ceres/ceres.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"

namespace beamcal {

// residuals.per_observation at `parameters`, in session order, for the
// measurements `options` selects (its drops and loss ignored: an outlier
// gets its residual too). tcp_mm is measured minus predicted located TCP in
// {S} wherever the observation has one; edges_mm are the residuals along
// their scan of the edges the fit used; whitened is the root of the
// whitened squared residual the fit used.
std::vector<ObservationResidual> ObservationResiduals(const Session& session,
                                                      const CalibrationParameters& parameters,
                                                      const ProblemOptions& options,
                                                      const std::vector<int>& outliers);
// The same from the fit itself: `problem` holds every block of those options
// (left out or not) at `parameters`, and `residuals` and `errors` are its
// BlockResiduals() and BlockErrorsMm(). Only without robot noise
// (!problem.has_robot_noise()): there each block's residual is its own, so a
// left-out block's is what a problem of every block gives it, and no second
// problem of a million blocks is built.
std::vector<ObservationResidual> ObservationResiduals(const Session& session,
                                                      const CalibrationParameters& parameters,
                                                      const CalibrationProblem& problem,
                                                      const BlockVectors& residuals,
                                                      const BlockVectors& errors,
                                                      const std::vector<int>& outliers);

// Whether the session gives the noise of every measurement kind `options`
// selects (sigma_tcp for located TCPs, sigma_edge for edges).
bool SessionGivesNoise(const Session& session, MeasurementKind measurements);

// The refusal of a fit whose whitened residual RMS (`rms_sigma`, in sigmas
// of the session's noise) is too large, naming the likely cause, each found
// by a plain least-squares fit from `parameters` that fits within
// `max_rms_sigma`: the estimate itself (the same data fit: an algebraic
// answer that is off), a sensor_height prior or a reference tool the data
// alone put elsewhere (fit without it); else the noise level the residuals
// imply against the declared one. `what` starts the message.
Status MisfitStatus(const std::string& what, const Session& session,
                    const CalibrationParameters& parameters, const ProblemOptions& options,
                    const ceres::Solver::Options& solver, double rms_sigma, double max_rms_sigma);

// "robot pose noise is the usual cause: ..." with the robot.sigma_p, or the
// robot.sigma_rot_deg on an arm of `arm_mm` (0: none), that would add
// `excess_mm` per axis at the TCP.
std::string RobotNoiseCause(double excess_mm, double arm_mm);

// Sqrt(sum of squared whitened residuals / (count - num_parameters)) of the
// measurement and prior blocks of `problem` (its a-posteriori factor's root).
double WhitenedRms(CalibrationProblem* problem, int num_parameters);

// The warnings every method gives: the reader's (session.warnings), tools
// declared without observations, and the noise level estimated from the
// residuals where the session gives none (`residual_rms_mm`).
void AddSessionWarnings(const Session& session, MeasurementKind measurements,
                        double residual_rms_mm, CalibrationResult* result);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_FIT_REPORT_H_
