// The benchmark's summary and Markdown table for a method without answers.
#include <gtest/gtest.h>

#include <cmath>

#include "bench/monte_carlo.h"
#include "bench/report.h"

namespace beamcal {
namespace {

TrialRecord Failed(int trial) {
  TrialRecord r;
  r.scenario = "paper";
  r.method = "closed-form";
  r.trial = trial;
  r.error = "the closed form needs pure translations";
  r.exit_code = 3;
  r.robot_poses = 6;
  r.locates = 8;
  r.cycle_time_s = 100.0;
  return r;
}

// Two failures, no answer: every error metric is missing (not zero); the
// cost of the sessions is still their mean.
TEST(BenchReportTest, AMethodWithoutAnswersHasNoMetrics) {
  const MethodSummary s = Summarize({Failed(0), Failed(1)});
  EXPECT_EQ(s.trials, 0);
  EXPECT_EQ(s.failures, 2);
  for (double v : {s.rmse_tool_mm, s.mean_tool_mm, s.p95_tool_mm, s.max_tool_mm, s.rmse_rot_deg,
                   s.rmse_sensor_p_mm, s.crlb_rmse_tool_mm, s.ratio_to_bound, s.nees_mean,
                   s.nees_dof, s.median_time_us})
    EXPECT_TRUE(std::isnan(v));
  EXPECT_TRUE(s.rmse_tool_xyz_mm.array().isNaN().all());
  EXPECT_TRUE(s.mean_zxz_error_deg.array().isNaN().all());
  EXPECT_EQ(s.robot_poses, 6.0);
  EXPECT_EQ(s.locates, 8.0);
}

// Its table row prints '-' for every metric: "0/2" answers, then ten '-'
// (tool RMSE, p95, max, rotation, sensor position, CRLB, ratio, NEES, time),
// then the session's cost.
TEST(BenchReportTest, ARowWithoutAnswersPrintsDashes) {
  BenchResult result;
  result.trials = {Failed(0), Failed(1)};
  result.summary = {Summarize(result.trials)};
  BenchScenario paper;
  paper.name = "paper";
  const std::string md = MarkdownReport(result, {paper}, {}, 2);
  EXPECT_NE(
      md.find("| closed-form | 0/2 | - | - | - | - | - | - | - | - | - | 6.0 | 8.0 | 100.0 |"),
      std::string::npos)
      << md;
  EXPECT_EQ(md.find("0.0000"), std::string::npos) << md;
}

}  // namespace
}  // namespace beamcal
