#include "residuals/edge_group_cost.h"

#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <vector>

#include "ceres/crs_matrix.h"
#include "ceres/manifold.h"
#include "ceres/problem.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

// The edges of one random flange pose around the TCP at random parameters:
// beams at several angles, the TCP 0.2-1.6 mm from the line (ball radius 1)
// and up to 0.9 above the beam plane, every scan axis; with sigma_edge 0.5
// their residuals range over a few sigma, inside and beyond a Huber scale of
// 2, through each branch of BeamEdgeError (the root, no root, the gain
// floor, no scan axis).
struct EdgesOfOnePose {
  double q[4];
  double p[3];
  double t[3];
  double r[1] = {1.0};
  double lag[1] = {0.2};
  Eigen::Quaterniond flange;
  Eigen::Vector3d flange_position;
  std::vector<std::unique_ptr<BeamEdgeError>> edges;
  std::vector<std::unique_ptr<BeamEdgeLagError>> lagged;

  explicit EdgesOfOnePose(std::mt19937_64* rng) {
    std::uniform_real_distribution<double> u(-1.0, 1.0), unit(0.0, 1.0);
    Eigen::Map<Eigen::Quaterniond>{q} = RandomRotation(rng);
    for (int i = 0; i < 3; ++i) {
      p[i] = 300.0 * u(*rng);
      t[i] = 100.0 * u(*rng);
    }
    flange = RandomRotation(rng);
    flange_position = Eigen::Vector3d(300 * u(*rng), 300 * u(*rng), 300 * u(*rng));
    const Eigen::Vector3d tcp_in_sensor = Eigen::Map<Eigen::Quaterniond>(q).conjugate() *
                                          (flange * Eigen::Map<Eigen::Vector3d>(t) +
                                           flange_position - Eigen::Map<Eigen::Vector3d>(p));
    const ScanAxis scans[] = {ScanAxis::kX, ScanAxis::kY, ScanAxis::kZ, ScanAxis::kUnknown};
    for (int e = 0; e < 12; ++e) {
      const double b = (45.0 + 90.0 * unit(*rng)) * kDegToRad;
      const Eigen::Vector3d normal(-std::sin(b), std::cos(b), 0.0),
          along(std::cos(b), std::sin(b), 0.0);
      // theta 0: the beam frame is the sensor's, moved by the axes.
      const Eigen::Vector3d tcp_in_beam = (0.2 + 1.4 * unit(*rng)) * normal +
                                          5.0 * u(*rng) * along +
                                          Eigen::Vector3d(0, 0, 0.9 * unit(*rng));
      const Eigen::Vector3d axes = tcp_in_sensor - tcp_in_beam;
      const SensorAxes at{axes.x(), axes.y(), axes.z(), 0.0};
      const ScanAxis scan = scans[e % 4];
      edges.push_back(std::make_unique<BeamEdgeError>(
          flange, flange_position, at, BeamLineAtDeg(b * kRadToDeg), 0.0, scan, 0.5));
      lagged.push_back(std::make_unique<BeamEdgeLagError>(
          flange, flange_position, at, BeamLineAtDeg(b * kRadToDeg), 0.0, scan, e % 2 == 0, 0.5));
    }
  }
  std::vector<const BeamEdgeError*> Edges() const {
    std::vector<const BeamEdgeError*> out;
    for (const auto& e : edges) out.push_back(e.get());
    return out;
  }
  std::vector<const BeamEdgeLagError*> Lagged() const {
    std::vector<const BeamEdgeLagError*> out;
    for (const auto& e : lagged) out.push_back(e.get());
    return out;
  }
};

// Each row of the group, its residual and its Jacobian rows, is the edge's
// own evaluation, bit for bit (the same arithmetic on the shared rotation).
TEST(EdgeGroupCostTest, RowsAreTheEdgesOwnEvaluationsExactly) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    EdgesOfOnePose x(&rng);
    const ceres::LossFunction* none = nullptr;
    for (bool lag : {false, true}) {
      std::unique_ptr<EdgeGroupCost> group =
          lag ? std::make_unique<EdgeGroupCost>(x.Lagged(), &none)
              : std::make_unique<EdgeGroupCost>(x.Edges(), &none);
      const int n = static_cast<int>(x.edges.size());
      ASSERT_EQ(group->num_residuals(), n);
      const double* parameters[] = {x.q, x.p, x.t, x.r, x.lag};
      std::vector<double> residuals(n), jq(4 * n), jp(3 * n), jt(3 * n), jr(n), jl(n);
      double* jacobians[] = {jq.data(), jp.data(), jt.data(), jr.data(), jl.data()};
      ASSERT_TRUE(group->Evaluate(parameters, residuals.data(), jacobians));
      double sum_sq = 0.0;
      for (int e = 0; e < n; ++e) {
        const ceres::CostFunction& own =
            lag ? static_cast<const ceres::CostFunction&>(*x.lagged[e]) : *x.edges[e];
        double r, q[4], p[3], t[3], rr, l;
        double* own_jacobians[] = {q, p, t, &rr, &l};
        ASSERT_TRUE(own.Evaluate(parameters, &r, own_jacobians));
        EXPECT_EQ(residuals[e], r) << "edge " << e;
        for (int c = 0; c < 4; ++c) EXPECT_EQ(jq[4 * e + c], q[c]);
        for (int c = 0; c < 3; ++c) {
          EXPECT_EQ(jp[3 * e + c], p[c]);
          EXPECT_EQ(jt[3 * e + c], t[c]);
        }
        EXPECT_EQ(jr[e], rr);
        if (lag) {
          EXPECT_EQ(jl[e], l);
        }
        sum_sq += r * r;
      }
      EXPECT_DOUBLE_EQ(group->last_cost(), sum_sq);
    }
  }
}

// A robust loss stays per edge: a problem of the group with its GroupLoss has
// the cost, residuals, gradient and Jacobian of a problem of the edges' own
// blocks, each with the loss (Huber and Cauchy at scale 2, residuals inside
// and beyond it). Without the loss (the pointer at nullptr) it is the plain
// problem's.
TEST(EdgeGroupCostTest, RobustLossStaysPerEdge) {
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 10; ++trial) {
    EdgesOfOnePose x(&rng);
    for (int kind = 0; kind < 3; ++kind) {
      std::unique_ptr<ceres::LossFunction> loss;
      if (kind == 1) loss = std::make_unique<ceres::HuberLoss>(2.0);
      if (kind == 2) loss = std::make_unique<ceres::CauchyLoss>(2.0);
      ceres::Problem::Options options;
      options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
      options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
      options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
      ceres::EigenQuaternionManifold manifold;
      ceres::Problem edges(options), grouped(options);
      for (ceres::Problem* problem : {&edges, &grouped}) {
        problem->AddParameterBlock(x.q, 4, &manifold);
        problem->AddParameterBlock(x.p, 3);
      }
      for (const auto& e : x.edges) edges.AddResidualBlock(e.get(), loss.get(), x.q, x.p, x.t, x.r);
      const ceres::LossFunction* group_loss = loss.get();
      EdgeGroupCost group(x.Edges(), &group_loss);
      GroupLoss hand_over(&group);
      grouped.AddResidualBlock(&group, &hand_over, x.q, x.p, x.t, x.r);

      double cost_edges = 0.0, cost_grouped = 0.0;
      std::vector<double> r_edges, r_grouped, g_edges, g_grouped;
      ceres::CRSMatrix j_edges, j_grouped;
      ceres::Problem::EvaluateOptions evaluate;
      evaluate.parameter_blocks = {x.q, x.p, x.t, x.r};
      ASSERT_TRUE(edges.Evaluate(evaluate, &cost_edges, &r_edges, &g_edges, &j_edges));
      ASSERT_TRUE(grouped.Evaluate(evaluate, &cost_grouped, &r_grouped, &g_grouped, &j_grouped));
      const double tol = 1e-13;
      EXPECT_NEAR(cost_grouped, cost_edges, tol * cost_edges) << "loss " << kind;
      ASSERT_EQ(r_grouped.size(), r_edges.size());
      for (size_t i = 0; i < r_edges.size(); ++i)
        EXPECT_NEAR(r_grouped[i], r_edges[i], tol * (1.0 + std::abs(r_edges[i])));
      ASSERT_EQ(g_grouped.size(), g_edges.size());
      for (size_t i = 0; i < g_edges.size(); ++i)
        EXPECT_NEAR(g_grouped[i], g_edges[i], tol * (1.0 + std::abs(g_edges[i])));
      ASSERT_EQ(j_grouped.values.size(), j_edges.values.size());
      EXPECT_EQ(j_grouped.cols, j_edges.cols);
      for (size_t i = 0; i < j_edges.values.size(); ++i)
        EXPECT_NEAR(j_grouped.values[i], j_edges.values[i],
                    tol * (1.0 + std::abs(j_edges.values[i])));
      if (kind == 1) {
        // The Huber loss acts: some residuals beyond its scale, some inside.
        int beyond = 0;
        for (const auto& e : x.edges) {
          double r;
          const double* parameters[] = {x.q, x.p, x.t, x.r};
          e->Evaluate(parameters, &r, nullptr);
          beyond += std::abs(r) > 2.0;
        }
        EXPECT_GT(beyond, 0);
        EXPECT_LT(beyond, static_cast<int>(x.edges.size()));
      }

      // Without the loss: the plain sum of squares and the rows as they are.
      group_loss = nullptr;
      ceres::Problem::EvaluateOptions plain = evaluate;
      plain.apply_loss_function = false;
      double cost_plain = 0.0;
      std::vector<double> r_plain;
      ASSERT_TRUE(grouped.Evaluate(evaluate, &cost_grouped, &r_grouped, nullptr, nullptr));
      ASSERT_TRUE(edges.Evaluate(plain, &cost_plain, &r_plain, nullptr, nullptr));
      EXPECT_NEAR(cost_grouped, cost_plain, tol * cost_plain);
      for (size_t i = 0; i < r_plain.size(); ++i) EXPECT_EQ(r_grouped[i], r_plain[i]);
    }
  }
}

}  // namespace
}  // namespace beamcal
