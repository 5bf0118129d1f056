#include "motions/plan_io.h"

#include <algorithm>
#include <cmath>

#include "core/json_writer.h"

namespace beamcal {

using json::AxesJson;
using json::Json;
using json::PoseJson;
using json::Vec;

StatusOr<std::string> PlanToJson(const PlanFile& plan) {
  const ProcedureResult& run = *plan.run;
  const ProcedureOptions& o = plan.options;
  Json steps = Json::array();
  for (const ExecutedStep& s : run.steps) {
    Json step;
    switch (s.kind) {
      case ExecutedStep::Kind::kMoveSensor:
        step = Json{{"op", "move_sensor"}, {"stage", s.stage}, {"axes", AxesJson(s.axes)}};
        break;
      case ExecutedStep::Kind::kMoveFlange:
        step = Json{{"op", "move_flange"}, {"stage", s.stage}, {"flange", PoseJson(s.flange)}};
        break;
      case ExecutedStep::Kind::kLocate:
        step = Json{{"op", "locate"},
                    {"stage", s.stage},
                    {"predicted_tcp_S", Vec(s.predicted_tcp)},
                    {"predicted_sigma", Vec(s.predicted_sigma)},
                    {"located_tcp_S", Vec(s.located_tcp)},
                    {"duration_s", s.duration_s}};
        break;
    }
    steps.push_back(step);
  }
  Json matrix = Json::array();
  for (Eigen::Index i = 0; i < plan.covariance.rows(); ++i) {
    Json row = Json::array();
    for (Eigen::Index j = 0; j < plan.covariance.cols(); ++j) row.push_back(plan.covariance(i, j));
    matrix.push_back(row);
  }
  Json sigma = Json::object();
  for (size_t i = 0; i < plan.labels.size(); ++i)
    sigma[plan.labels[i]] = std::sqrt(std::max(0.0, plan.covariance(i, i)));
  Json doc{{"format", "beamcal-plan"},
           {"version", 1},
           {"plan", PlanKindName(o.plan)},
           {"scenario", plan.scenario},
           {"sigma_edge", plan.sigma_edge},
           {"completed", run.status.ok()},
           {"robot_poses", run.robot_poses},
           {"locates", run.locates},
           {"cycle_time_s", run.cycle_time_s},
           {"constraints",
            {{"sigma_factor", o.sigma_factor},
             {"travel_margin_mm", o.travel_margin_mm},
             {"clearance_mm", o.clearance_mm},
             {"max_tilt_deg", o.max_tilt_deg},
             {"max_search_radius_mm", o.max_search_radius_mm},
             {"max_search_height_mm", o.max_search_height_mm}}},
           {"steps", steps},
           {"predicted",
            {{"tool_p95_mm", json::Optional(plan.tool_p95_mm)},
             {"sigma", sigma},
             {"covariance", {{"order", plan.labels}, {"matrix", matrix}}}}}};
  if (!run.status.ok()) doc["stopped"] = run.status.message();
  StatusOr<std::string> text = json::DumpFinite(doc);
  if (!text.ok()) return Status::Failed("the plan is not written: " + text.status().message());
  return text;
}

}  // namespace beamcal
