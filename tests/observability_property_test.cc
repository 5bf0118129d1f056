// Property: whether the data determine an unknown is a matter of their
// geometry, not of the declared noise (FORMAT.md, Additions). For sessions
// of every kind the bench makes, and for the partial sessions a procedure
// holds on the way (the first k locates, where most are undetermined), the
// rank and the `unobservable` words are the same with every sigma of the
// session multiplied by 1e-3 ... 10, for the located points and the edges.
#include <gtest/gtest.h>

#include "bench/monte_carlo.h"
#include "bench/simulation.h"
#include "estimator/joint_estimator.h"
#include "estimator/observability.h"

namespace beamcal {
namespace {

struct Kind {
  const char* name;
  const char* scenario;
  PlanKind plan;
  double sigma_edge;
  double spurious;
};

// The bench's scenarios (cli/bench.cc).
const Kind kKinds[] = {{"paper", "paper", PlanKind::kPaper, 0.01, 0.0},
                       {"noise-0.003", "paper", PlanKind::kPaper, 0.003, 0.0},
                       {"noise-0.03", "paper", PlanKind::kPaper, 0.03, 0.0},
                       {"random", "random", PlanKind::kPaper, 0.01, 0.0},
                       {"random-minimal", "random", PlanKind::kMinimal, 0.01, 0.0},
                       {"spurious", "paper", PlanKind::kPaper, 0.01, 0.05}};
constexpr int kSessionsPerKind = 100;
const double kScales[] = {1e-3, 1e-2, 0.1, 10.0};

Session Scaled(const Session& s, double factor) {
  Session scaled = s;
  if (scaled.sensor.sigma_tcp) *scaled.sensor.sigma_tcp *= factor;
  if (scaled.sensor.sigma_tcp_xyz) *scaled.sensor.sigma_tcp_xyz *= factor;
  if (scaled.sensor.sigma_edge) *scaled.sensor.sigma_edge *= factor;
  if (scaled.priors.sensor_height) scaled.priors.sensor_height->sigma *= factor;
  return scaled;
}

struct Judgement {
  int rank = -1;
  std::vector<std::string> unobservable;
};

// As validate and estimate judge it: at the initial estimate (the truth when
// the session holds too little for one), with the session's noise.
Judgement Judge(const Session& s, MeasurementKind kind) {
  std::string how;
  StatusOr<CalibrationParameters> x = InitialEstimate(s, JointEstimatorOptions(), &how);
  ProblemOptions options = ProblemOptions::WithNoiseOf(s);
  options.measurements = kind;
  CalibrationProblem problem(s, x.ok() ? *x : TruthOf(s), options);
  const StatusOr<Observability> obs = AnalyzeObservability(problem, s);
  EXPECT_TRUE(obs.ok()) << obs.status().message();
  if (!obs.ok()) return {};
  return {obs->rank, obs->unobservable};
}

TEST(ObservabilityPropertyTest, RankAndWordsDoNotDependOnTheDeclaredNoise) {
  int sessions = 0, deficient = 0;
  for (const Kind& kind : kKinds) {
    for (int trial = 0; trial < kSessionsPerKind; ++trial) {
      SimulationOptions o;
      o.scenario = kind.scenario;
      o.seed = TrialSeed(7, kind.name, trial);
      o.sigma_edge = kind.sigma_edge;
      o.procedure.plan = kind.plan;
      o.cell.spurious_probability = kind.spurious;
      const StatusOr<TrialSession> t = SimulateTrial(o);
      ASSERT_TRUE(t.ok()) << kind.name << " " << trial << ": " << t.status().message();
      // The whole session and its first k locates.
      Session prefix = t->session;
      prefix.observations.resize(1 + trial % t->session.observations.size());
      for (const Session* s : std::initializer_list<const Session*>{&t->session, &prefix}) {
        for (MeasurementKind m : {MeasurementKind::kPoints, MeasurementKind::kEdges}) {
          const Judgement base = Judge(*s, m);
          ++sessions;
          deficient += base.rank < 9;
          for (double scale : kScales) {
            const Judgement scaled = Judge(Scaled(*s, scale), m);
            ASSERT_EQ(scaled.rank, base.rank) << kind.name << " trial " << trial << " scale "
                                              << scale << ", " << s->observations.size() << " obs";
            ASSERT_EQ(scaled.unobservable, base.unobservable) << kind.name << " trial " << trial;
          }
        }
      }
    }
  }
  // The property is tested on both sides: determined and undetermined.
  EXPECT_GT(deficient, sessions / 10);
  EXPECT_LT(deficient, sessions);
}

}  // namespace
}  // namespace beamcal
