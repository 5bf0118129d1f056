// Every method checks its fit against the session's noise (exit 4 with the
// residual RMS in sigmas and the likely cause), and reports its residual per
// observation and its warnings (FORMAT.md, Additions).
#include "estimator/fit_report.h"

#include <gtest/gtest.h>

#include "bench/monte_carlo.h"
#include "bench/simulation.h"
#include "estimator/estimate.h"

namespace beamcal {
namespace {

const Method kAllMethods[] = {Method::kJoint, Method::kJointEdges, Method::kClosedForm,
                              Method::kClosedFormHyper, Method::kLinear};

Session Simulated(const std::string& scenario, PlanKind plan, uint64_t seed) {
  SimulationOptions o;
  o.scenario = scenario;
  o.procedure.plan = plan;
  o.seed = seed;
  StatusOr<TrialSession> t = SimulateTrial(o);
  EXPECT_TRUE(t.ok()) << t.status().message();
  return t->session;
}

StatusOr<CalibrationResult> EstimateWith(const Session& s, Method method) {
  EstimateOptions options;
  options.method = method;
  return Estimate(s, options);
}

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(FitReportTest, LinearAnswerOffTheDataIsRefusedWithItsRmsInSigmas) {
  // Issue 12's case: the minimal plan on a random cell, where the linear
  // estimate is 0.9 mm and 2 deg off with a residual RMS of 0.15 mm against
  // sigma_tcp 0.005 mm. The data are fine: the joint estimate fits them.
  const Session s = Simulated("random", PlanKind::kMinimal, 11544461598889397628ull);
  const StatusOr<CalibrationResult> linear = EstimateWith(s, Method::kLinear);
  ASSERT_FALSE(linear.ok());
  EXPECT_EQ(linear.status().code(), StatusCode::kNotConverged);
  EXPECT_TRUE(Has(linear.status().message(), "residual RMS is")) << linear.status().message();
  EXPECT_TRUE(Has(linear.status().message(), "the estimate is off")) << linear.status().message();
  EXPECT_TRUE(EstimateWith(s, Method::kJoint).ok());
}

TEST(FitReportTest, DeclaredNoiseTooSmallIsRefusedByEveryMethodNamingTheImpliedLevel) {
  Session s = Simulated("paper", PlanKind::kPaper, 5);
  ASSERT_TRUE(s.sensor.TcpSigma().has_value());
  for (Method method : kAllMethods) ASSERT_TRUE(EstimateWith(s, method).ok()) << MethodName(method);
  // Declared 30 times too small: every method sees 30 sigma or more.
  if (s.sensor.sigma_tcp_xyz) *s.sensor.sigma_tcp_xyz /= 30.0;
  if (s.sensor.sigma_tcp) *s.sensor.sigma_tcp /= 30.0;
  *s.sensor.sigma_edge /= 30.0;
  for (Method method : kAllMethods) {
    const StatusOr<CalibrationResult> r = EstimateWith(s, method);
    ASSERT_FALSE(r.ok()) << MethodName(method);
    EXPECT_EQ(r.status().code(), StatusCode::kNotConverged) << r.status().message();
    EXPECT_TRUE(Has(r.status().message(), "the residuals imply noise of about"))
        << r.status().message();
  }
}

TEST(FitReportTest, AWrongHeightPriorIsNamed) {
  Session s = Simulated("paper", PlanKind::kPaper, 6);
  // 1 mm off at sigma 0.01 mm: 100 sigma.
  s.priors.sensor_height = HeightPrior{s.truth->base_from_sensor.translation.z() + 1.0, 0.01};
  const StatusOr<CalibrationResult> r = EstimateWith(s, Method::kJoint);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotConverged);
  EXPECT_TRUE(Has(r.status().message(), "the sensor_height prior does not fit"))
      << r.status().message();
}

TEST(FitReportTest, AWrongReferenceToolIsNamed) {
  Session s = Simulated("paper", PlanKind::kPaper, 7);
  // The mounted tool declared as a reference with an offset 0.5 mm off.
  s.tools[0].offset = s.truth->tcp_in_flange[0].second + Eigen::Vector3d(0.5, 0.0, 0.0);
  const StatusOr<CalibrationResult> r = EstimateWith(s, Method::kJoint);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotConverged);
  EXPECT_TRUE(Has(r.status().message(), "the reference tool " + s.tools[0].name + " does not fit"))
      << r.status().message();
}

TEST(FitReportTest, EveryMethodReportsEachObservationsResidual) {
  Session s = Simulated("paper", PlanKind::kPaper, 8);
  s.tools.push_back(Tool{"spare", 1.0, std::nullopt});
  s.warnings.push_back("priors.sensor_hieght: unknown key (did you mean sensor_height?)");
  for (Method method : {Method::kJoint, Method::kJointEdges, Method::kLinear}) {
    const StatusOr<CalibrationResult> r = EstimateWith(s, method);
    ASSERT_TRUE(r.ok()) << MethodName(method) << ": " << r.status().message();
    ASSERT_EQ(r->per_observation.size(), s.observations.size()) << MethodName(method);
    const Pose sensor_from_base = r->base_from_sensor.Inverse();
    for (size_t i = 0; i < s.observations.size(); ++i) {
      const Observation& o = s.observations[i];
      const ObservationResidual& res = r->per_observation[i];
      EXPECT_EQ(res.id, o.id);
      ASSERT_TRUE(res.tcp_mm.has_value());
      // Measured minus predicted, in {S}.
      const Eigen::Vector3d predicted =
          sensor_from_base * (o.base_from_flange * r->tools[0].offset);
      EXPECT_LT((*res.tcp_mm - (*o.tcp_in_sensor - predicted)).norm(), 1e-9);
      EXPECT_EQ(res.edges_mm.size(), method == Method::kJointEdges ? o.edges.size() : 0u);
      // Whitened: located points by sigma_tcp per axis, edges by sigma_edge.
      if (method != Method::kJointEdges) {
        const Eigen::Vector3d sigma = *s.sensor.TcpSigma();
        EXPECT_NEAR(res.whitened, res.tcp_mm->cwiseQuotient(sigma).norm(), 1e-9);
      }
      EXPECT_FALSE(res.outlier);
    }
    auto warned = [&](const std::string& part) {
      for (const std::string& w : r->warnings)
        if (Has(w, part)) return true;
      return false;
    };
    EXPECT_TRUE(warned("sensor_hieght")) << MethodName(method);
    EXPECT_TRUE(warned("tool spare is declared but has no observations")) << MethodName(method);
  }
  // The closed forms refuse a tool without observations (the paper's stages
  // need its motions).
  for (Method method : {Method::kClosedForm, Method::kClosedFormHyper}) {
    EXPECT_EQ(EstimateWith(s, method).status().code(), StatusCode::kUnobservable);
    Session without = s;
    without.tools.pop_back();
    const StatusOr<CalibrationResult> r = EstimateWith(without, method);
    ASSERT_TRUE(r.ok()) << MethodName(method) << ": " << r.status().message();
    ASSERT_EQ(r->per_observation.size(), s.observations.size());
    for (size_t i = 0; i < s.observations.size(); ++i) EXPECT_TRUE(r->per_observation[i].tcp_mm);
  }
}

TEST(FitReportTest, AnOutlierIsMarkedAndTheUnknownNoiseIsAWarningWithItsValue) {
  Session s = Simulated("paper", PlanKind::kPaper, 9);
  *s.observations[5].tcp_in_sensor += Eigen::Vector3d(0.4, 0.0, 0.0);
  const StatusOr<CalibrationResult> r = EstimateWith(s, Method::kJoint);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(r->per_observation[5].outlier);
  // 0.4 mm against sigma_tcp of a few micrometres.
  EXPECT_GT(r->per_observation[5].whitened, 20.0);
  s.sensor.sigma_tcp.reset();
  s.sensor.sigma_tcp_xyz.reset();
  s.sensor.sigma_edge.reset();
  const StatusOr<CalibrationResult> unknown = EstimateWith(s, Method::kJoint);
  ASSERT_TRUE(unknown.ok()) << unknown.status().message();
  bool warned = false;
  for (const std::string& w : unknown->warnings)
    warned = warned || Has(w, "estimated from the residuals as");
  EXPECT_TRUE(warned);
}

}  // namespace
}  // namespace beamcal
