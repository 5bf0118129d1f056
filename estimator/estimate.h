// One entry point for every estimation method of FORMAT.md.
#ifndef BEAMCAL_ESTIMATOR_ESTIMATE_H_
#define BEAMCAL_ESTIMATOR_ESTIMATE_H_

#include <string>
#include <vector>

#include "core/option_check.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/joint_estimator.h"
#include "estimator/observability.h"

namespace beamcal {

enum class Method {
  kJoint,            // Ceres, located TCPs (edges where an observation has no TCP).
  kJointEdges,       // Ceres, raw edges (TCPs where an observation has no edges).
  kClosedForm,       // The paper's stages with the Kasa fit, as the paper.
  kClosedFormHyper,  // The paper's stages with the Hyper fit.
  kLinear,           // The algebraic initializer on its own.
  kClassic,          // Fixed-beam units: the classic method (fixed_beam_classic.h).
};

// FORMAT.md's method names: joint, joint-edges, closed-form, closed-form-hyper, linear;
// and classic.
const char* MethodName(Method method);
StatusOr<Method> ParseMethod(const std::string& name);

struct EstimateOptions {
  Method method = Method::kJoint;
  // For the joint methods; its measurements field is set from `method`.
  // allow_partial also applies to linear.
  JointEstimatorOptions joint;
  // The algebraic methods (closed forms, linear) are refused (kNotConverged)
  // when their whitened residual RMS exceeds this. Not the joint's
  // max_whitened_rms: an algebraic estimate is not the least-squares minimum,
  // so its residuals also carry its own error (RMS^2 about 1 + its squared
  // error in sigmas per residual). The closed form, about 8 times the
  // Cramer-Rao bound on the paper's sequence, gives 2 to 4.5 sigma there; a
  // wrong answer such as the minimal plan's linear estimate 0.9 mm off gives
  // about 50.
  double max_algebraic_whitened_rms = 10.0;
  // The joint methods: the robot's pose noise estimated from the residuals
  // (EstimateJointWithNoiseComponents) rather than declared.
  bool estimate_robot_noise = false;

  Status Check() const {
    return OptionCheck("EstimateOptions")
        .Greater("max_algebraic_whitened_rms", max_algebraic_whitened_rms, 0.0)
        .Member("joint", joint.Check());
  }
};

// The weak directions (observability.h's WeakDirections) of the covariance
// the data give at `problem`'s values, with the session's noise; none where
// the information or the covariance cannot be formed.
std::vector<std::string> WeakDirectionsAt(CalibrationProblem* problem,
                                          const Observability& observability,
                                          const Session& session,
                                          const ObservabilityOptions& options);

// Estimates `session` with options.method. Results carry truth_error when the
// session has a truth. Every method reports its residuals per observation,
// judges observability from the data's geometry and checks its fit against
// the session's noise. Algebraic methods (closed-form, linear) give no
// covariance: their sigma entries are null and a note says why. For the
// closed-form methods `stages` (if given) receives the stage outputs.
StatusOr<CalibrationResult> Estimate(const Session& session, const EstimateOptions& options,
                                     struct ClosedFormStages* stages = nullptr);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_ESTIMATE_H_
