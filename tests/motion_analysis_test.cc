#include "estimator/motion_analysis.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "bench/paper_sequence.h"
#include "core/geometry.h"
#include "sim/scenario.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

using ::testing::ElementsAre;

class MotionAnalysisTest : public ::testing::Test {
 protected:
  void SetUp() override { session_.tools.push_back(Tool{"t", 0.6, std::nullopt}); }
  // An observation with the flange at `p`, rotated by `r` from flange-down.
  int Add(const Eigen::Vector3d& p, const Eigen::Matrix3d& r = Eigen::Matrix3d::Identity()) {
    Observation o;
    o.id = "o" + std::to_string(session_.observations.size());
    o.tool = "t";
    o.base_from_flange = Pose(Eigen::Matrix3d(r * RotX(kPi)), p);
    o.tcp_in_sensor = Eigen::Vector3d::Zero();
    session_.observations.push_back(o);
    return static_cast<int>(session_.observations.size()) - 1;
  }
  Session session_;
};

TEST_F(MotionAnalysisTest, TranslationsAreConsecutiveMovesAtOneOrientation) {
  const Eigen::Vector3d p0(500, 0, 600);
  Add(p0);
  Add(p0 + Eigen::Vector3d(0, -30, 40));
  Add(p0 + Eigen::Vector3d(40, -30, 40));
  Add(p0 + Eigen::Vector3d(40, -30, 40));  // A repeated locate: no move.
  const MotionSummary m = AnalyzeMotions(session_);
  ASSERT_EQ(m.tools.size(), 1u);
  const ToolMotions& t = m.tools.front();
  EXPECT_EQ(t.orientation_groups.size(), 1u);
  ASSERT_EQ(t.translations.size(), 2u);
  EXPECT_THAT(t.translations[0].flange_move_in_base,
              VectorNear(Eigen::Vector3d(0, -30, 40), 1e-12));
  EXPECT_THAT(t.translations[1].flange_move_in_base, VectorNear(Eigen::Vector3d(40, 0, 0), 1e-12));
  EXPECT_TRUE(t.arcs.empty());
  EXPECT_EQ(t.families, 0);
}

TEST_F(MotionAnalysisTest, FullCircleBeyond180Degrees) {
  const Eigen::Vector3d p(600, 100, 700);
  for (int k = 0; k < 8; ++k) Add(p, RotZ(k * 45.0 * kDegToRad));
  const MotionSummary m = AnalyzeMotions(session_);
  const ToolMotions& t = m.tools.front();
  ASSERT_EQ(t.arcs.size(), 1u);
  const Arc& arc = t.arcs.front();
  EXPECT_TRUE(arc.vertical);
  EXPECT_NEAR(arc.span_deg, 315.0, 1e-9);
  ASSERT_EQ(arc.angles_deg.size(), 8u);
  for (int k = 0; k < 8; ++k) EXPECT_NEAR(arc.angles_deg[k], 45.0 * k, 1e-9);
  EXPECT_THAT(arc.axis_in_base, VectorNear(Eigen::Vector3d::UnitZ(), 1e-12));
  EXPECT_EQ(arc.family, 0);
}

// A pose same_orientation_deg from the first (a repeat or a distinct
// orientation only by round-off) and the arc's ends at equal angles from its
// middle: decisions the arc search's fast rotations leave to LogSO3's. The
// arc is the same either way.
TEST_F(MotionAnalysisTest, DecisionsAtTheToleranceKeepTheArc) {
  const Eigen::Vector3d p(600, 100, 700);
  const MotionOptions options;
  for (double deg : {0.0, options.same_orientation_deg, 10.0, 20.0, -10.0})
    Add(p, RotZ(deg * kDegToRad));
  const MotionSummary m = AnalyzeMotions(session_, options);
  const ToolMotions& t = m.tools.front();
  ASSERT_EQ(t.arcs.size(), 1u);
  const Arc& arc = t.arcs.front();
  EXPECT_THAT(arc.observations, ElementsAre(4, 0, 1, 2, 3));
  EXPECT_NEAR(arc.span_deg, 30.0, 1e-9);
  EXPECT_NEAR(arc.angles_deg[2], 10.0 + options.same_orientation_deg, 1e-9);
  EXPECT_THAT(arc.axis_in_base, VectorNear(Eigen::Vector3d::UnitZ(), 1e-12));
}

TEST_F(MotionAnalysisTest, UnrelatedPoseAtTheArcPositionDoesNotHideTheArc) {
  // A pose tilted about x_B at the arc's flange position, seen first: the arc
  // about z_B is still found, without it.
  const Eigen::Vector3d p(600, 100, 700);
  const int odd = Add(p, RotX(20.0 * kDegToRad));
  for (double deg : {-10.0, 0.0, 10.0}) Add(p, RotZ(deg * kDegToRad));
  const MotionSummary m = AnalyzeMotions(session_);
  const ToolMotions& t = m.tools.front();
  ASSERT_EQ(t.arcs.size(), 1u);
  EXPECT_THAT(t.arcs.front().observations, ElementsAre(1, 2, 3));
  EXPECT_NE(t.arcs.front().observations.front(), odd);
  EXPECT_NEAR(t.arcs.front().span_deg, 20.0, 1e-9);
}

TEST_F(MotionAnalysisTest, TwoArcsAboutDifferentAxesAtOnePosition) {
  // Three orientations about z_B, then three about x_B from a base pitched
  // 30 deg about y_B (so no member of one arc continues the other).
  const Eigen::Vector3d p(600, 100, 700);
  for (double deg : {0.0, 10.0, 20.0}) Add(p, RotZ(deg * kDegToRad));
  for (double deg : {0.0, 15.0, 30.0}) Add(p, RotX(deg * kDegToRad) * RotY(30.0 * kDegToRad));
  const MotionSummary m = AnalyzeMotions(session_);
  const ToolMotions& t = m.tools.front();
  ASSERT_EQ(t.arcs.size(), 2u);
  EXPECT_THAT(t.arcs[0].observations, ElementsAre(0, 1, 2));
  EXPECT_TRUE(t.arcs[0].vertical);
  EXPECT_THAT(t.arcs[1].observations, ElementsAre(3, 4, 5));
  EXPECT_FALSE(t.arcs[1].vertical);
  EXPECT_EQ(t.arcs[1].family, -1);
  EXPECT_LT(t.arcs[1].axis_in_base.cross(Eigen::Vector3d::UnitX()).norm(), 1e-9);
  EXPECT_NEAR(t.arcs[1].span_deg, 30.0, 1e-9);
}

// The hash-grid grouping must give exactly the groups of the plain scan
// "join the first group whose first member is within the tolerance". Poses
// are drawn in clumps a few tolerances wide, so that many pairs sit near the
// tolerance and the grid's neighbour search matters.
TEST_F(MotionAnalysisTest, GroupingEqualsTheQuadraticScan) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const MotionOptions options;
  for (int i = 0; i < 600; ++i) {
    const int clump = i % 7;
    const Eigen::Vector3d p =
        Eigen::Vector3d(500 + 40 * clump, 0, 600) +
        3.0 * options.same_position_mm * Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Vector3d w =
        (clump * 5.0 * kDegToRad) * Eigen::Vector3d::UnitX() +
        3.0 * options.same_orientation_deg * kDegToRad * Eigen::Vector3d(u(rng), u(rng), u(rng));
    Add(p, ExpSO3(w));
  }
  const MotionSummary m = AnalyzeMotions(session_, options);
  ASSERT_EQ(m.tools.size(), 1u);
  std::vector<std::vector<int>> expected;
  for (size_t i = 0; i < session_.observations.size(); ++i) {
    bool placed = false;
    for (auto& g : expected) {
      if (RotationErrorDeg(session_.observations[g.front()].base_from_flange.rotation,
                           session_.observations[i].base_from_flange.rotation) <=
          options.same_orientation_deg) {
        g.push_back(static_cast<int>(i));
        placed = true;
        break;
      }
    }
    if (!placed) expected.push_back({static_cast<int>(i)});
  }
  EXPECT_GT(expected.size(), 50u);
  EXPECT_EQ(m.tools[0].orientation_groups, expected);
}

TEST(MotionAnalysisPaperTest, PaperSequenceHasTwoFamiliesAndOneReorientation) {
  std::mt19937_64 rng(4);
  const Scenario scenario = PaperScenario();
  const Session session = PaperSequenceSession(scenario, PaperSequenceOptions(), &rng);
  const MotionSummary m = AnalyzeMotions(session);
  ASSERT_EQ(m.tools.size(), 1u);
  const ToolMotions& t = m.tools.front();
  EXPECT_EQ(t.translations.size(), 2u);
  ASSERT_EQ(t.arcs.size(), 2u);
  EXPECT_EQ(t.arcs[0].observations.size(), 5u);  // start and four more.
  EXPECT_NEAR(t.arcs[0].span_deg, 20.0, 1e-9);
  EXPECT_EQ(t.arcs[1].observations.size(), 8u);
  EXPECT_NEAR(t.arcs[1].span_deg, 315.0, 1e-9);
  EXPECT_EQ(t.families, 2);
  EXPECT_EQ(t.arcs[0].family, 0);
  EXPECT_EQ(t.arcs[1].family, 1);
  ASSERT_EQ(t.reorientations.size(), 1u);
  const Reorientation& r = t.reorientations.front();
  EXPECT_EQ(r.from_arc, 0);
  EXPECT_EQ(r.to_arc, 1);
  // Noise-free, the tool is turned from t^B to hang vertical: the tilt is the
  // angle between t^B = (188.426, 233.443, -288.541) and -z_B, 46.1 deg,
  // about a horizontal axis.
  const double tilt = std::acos(-kPaperToolInBase.normalized().z()) * kRadToDeg;
  EXPECT_NEAR(r.tilt_deg, tilt, 1e-9);
  EXPECT_NEAR(r.angle_deg, tilt, 1e-9);
  EXPECT_NEAR(r.axis_in_base.z(), 0.0, 1e-12);
}

TEST(MotionAnalysisPaperTest, LabelsAreNotUsed) {
  std::mt19937_64 rng(4);
  PaperSequenceOptions seq;
  seq.stage_labels = false;
  Session session = PaperSequenceSession(PaperScenario(), seq, &rng);
  std::shuffle(session.observations.begin(), session.observations.end(), rng);
  const MotionSummary m = AnalyzeMotions(session);
  const ToolMotions& t = m.tools.front();
  EXPECT_EQ(t.translations.size(), 2u);
  EXPECT_EQ(t.arcs.size(), 2u);
  EXPECT_EQ(t.families, 2);
  EXPECT_EQ(t.reorientations.size(), 1u);
}

}  // namespace
}  // namespace beamcal
