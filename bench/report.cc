#include "bench/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "core/session_io.h"
#include "sim/scenario.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;

std::string Num(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// CSV numbers: round-trip precision, empty for NaN.
std::string Csv(double v) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::string CsvText(std::string s) {
  for (char& c : s)
    if (c == '"' || c == '\n' || c == '\r') c = '\'';
  return "\"" + s + "\"";
}

const MethodSummary* Find(const BenchResult& r, const std::string& scenario,
                          const std::string& method) {
  for (const MethodSummary& s : r.summary)
    if (s.scenario == scenario && s.method == method) return &s;
  return nullptr;
}

// The paper's simulation results (Tables II and III).
constexpr double kPaperTheta[3] = {0.05, 0.08, 30.0};
constexpr double kPaperThetaError[3] = {0.004, 0.002, -0.308};
constexpr double kPaperBefore[4] = {1.223, 1.193, 0.045, 1.709};
constexpr double kPaperAfter[4] = {0.016, 0.024, 0.072, 0.078};

void PaperTables(const BenchResult& r, std::ostringstream& out) {
  const char* methods[] = {"closed-form", "closed-form-hyper", "joint", "joint-edges"};
  out << "\n### Table II beside ours: z-x-z angle errors of R_S^B (deg)\n\n"
         "The paper gives one simulated run; ours are the mean error and (in brackets) the RMS "
         "error over the trials.\n\n"
         "| angle | theoretical | paper error |";
  for (const char* m : methods) out << " " << m << " |";
  out << "\n|---|---|---|";
  for (size_t i = 0; i < 4; ++i) out << "---|";
  out << "\n";
  const char* names[] = {"alpha", "beta", "gamma"};
  for (int a = 0; a < 3; ++a) {
    out << "| " << names[a] << " | " << Num(kPaperTheta[a], 2) << " | "
        << Num(kPaperThetaError[a], 3) << " |";
    for (const char* m : methods) {
      const MethodSummary* s = Find(r, "paper", m);
      out << " "
          << (s && s->trials
                  ? Num(s->mean_zxz_error_deg(a), 4) + " (" + Num(s->rmse_zxz_error_deg(a), 4) + ")"
                  : "-")
          << " |";
    }
    out << "\n";
  }
  out << "\nalpha and gamma are poorly separated when beta is small (0.08 deg here): their sum is "
         "well determined, each alone is not, so their individual errors are large and opposite; "
         "the rotation error (angle of R_est^T R_true) in the main table is the meaningful "
         "number.\n";

  out << "\n### Table III beside ours: errors of t^B = R_F t (mm)\n\n"
         "Ours: mean absolute error and (in brackets) RMS over the trials. Before iteration: "
         "the first (20-degree) arc; after: the small full circle with the tool vertical. "
         "The joint estimate has no stages; its row is its final error in the same frame.\n\n"
         "| | paper before | closed-form before | closed-form-hyper before | paper after | "
         "closed-form after | "
         "closed-form-hyper after | joint |\n|---|---|---|---|---|---|---|---|\n";
  const MethodSummary* kasa = Find(r, "paper", "closed-form");
  const MethodSummary* hyper = Find(r, "paper", "closed-form-hyper");
  const MethodSummary* joint = Find(r, "paper", "joint");
  auto cell = [](const MethodSummary* s, bool before, int axis) -> std::string {
    if (!s || s->stage_trials == 0) return "-";
    const Eigen::Vector3d& mean = before ? s->mean_abs_before_mm : s->mean_abs_after_mm;
    const Eigen::Vector3d& rmse = before ? s->rmse_before_mm : s->rmse_after_mm;
    if (axis == 3) return Num(rmse.norm(), 4) + " (RMS norm)";
    return Num(mean(axis), 4) + " (" + Num(rmse(axis), 4) + ")";
  };
  const char* axes[] = {"t_x^B", "t_y^B", "t_z^B", "norm"};
  for (int a = 0; a < 4; ++a) {
    out << "| " << axes[a] << " | " << Num(kPaperBefore[a], 3) << " | " << cell(kasa, true, a)
        << " | " << cell(hyper, true, a) << " | " << Num(kPaperAfter[a], 3) << " | "
        << cell(kasa, false, a) << " | " << cell(hyper, false, a) << " | ";
    if (joint && joint->trials)
      out << (a < 3 ? Num(joint->rmse_tool_in_base_mm(a), 4) + " (RMS)"
                    : Num(joint->rmse_tool_mm, 4) + " (RMS norm)");
    else
      out << "-";
    out << " |\n";
  }
}

}  // namespace

std::string MarkdownReport(const BenchResult& r, const std::vector<BenchScenario>& scenarios,
                           const std::vector<ArcSweepRow>& arc_sweep, int trials) {
  std::ostringstream out;
  out << "# beamcal benchmark\n\n"
      << trials << " trials per scenario; the same simulated sessions go to "
      << "every method. Tool error = |t_est - t_true|; CRLB = Cramer-Rao bound of each session for "
         "the "
      << "method's measurements (located TCPs, or edges for joint-edges), RMS over the trials; "
         "NEES = mean "
      << "e^T C^-1 e with the reported covariance (its dof in brackets).\n";
  for (const BenchScenario& scenario : scenarios) {
    out << "\n## Scenario " << scenario.name << "\n\n"
        << "| method | ok | tool RMSE mm | p95 mm | max mm | rot RMSE deg | sensor p RMSE mm | "
           "CRLB mm | "
           "RMSE/CRLB | NEES | median us | robot poses | locates | cycle s |\n"
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const MethodSummary& s : r.summary) {
      if (s.scenario != scenario.name) continue;
      out << "| " << s.method << " | " << s.trials << "/" << (s.trials + s.failures) << " | "
          << Num(s.rmse_tool_mm, 4) << " | " << Num(s.p95_tool_mm, 4) << " | "
          << Num(s.max_tool_mm, 4) << " | " << Num(s.rmse_rot_deg, 5) << " | "
          << Num(s.rmse_sensor_p_mm, 4) << " | " << Num(s.crlb_rmse_tool_mm, 4) << " | "
          << Num(s.ratio_to_bound, 3) << " | "
          << (std::isfinite(s.nees_mean) ? Num(s.nees_mean, 2) + " (" + Num(s.nees_dof, 0) + ")"
                                         : "-")
          << " | " << Num(s.median_time_us, 0) << " | " << Num(s.robot_poses, 1) << " | "
          << Num(s.locates, 1) << " | " << Num(s.cycle_time_s, 1) << " |\n";
    }
    // The most common failure of each method that failed.
    std::map<std::string, std::map<std::string, int>> reasons;
    for (const TrialRecord& t : r.trials)
      if (t.scenario == scenario.name && !t.ok) ++reasons[t.method][t.error];
    for (const auto& [method, counts] : reasons) {
      auto best = counts.begin();
      for (auto it = counts.begin(); it != counts.end(); ++it)
        if (it->second > best->second) best = it;
      out << "\n" << method << " failed " << best->second << " time(s): " << best->first << "\n";
    }
    if (scenario.name == "paper") PaperTables(r, out);
  }
  if (!arc_sweep.empty()) {
    out << "\n## The paper's Fig. 12: planar error of one travel-limited arc versus its radius\n\n"
        << "Centre error of the circle fit; predicted sigma from the fit's first-order covariance; "
           "inside = "
           "share of trials within the predicted 3-sigma ellipse (0.989 if the prediction "
           "holds).\n\n"
           "| radius mm | span deg | fit | predicted sigma mm | RMSE mm | 99.73% mm | bias mm | "
           "inside 3 sigma |\n"
           "|---|---|---|---|---|---|---|---|\n";
    for (const ArcSweepRow& row : arc_sweep) {
      out << "| " << Num(row.radius_mm, 0) << " | " << Num(row.span_deg, 1) << " | "
          << CircleFitMethodName(row.method) << " | " << Num(row.predicted_sigma_mm, 4) << " | "
          << Num(row.rmse_mm, 4) << " | " << Num(row.p997_mm, 4) << " | "
          << Num(row.mean_error_mm.norm(), 4) << " | " << Num(row.within_3sigma, 4) << " |\n";
    }
  }
  return out.str();
}

std::string SummaryCsv(const BenchResult& r) {
  std::ostringstream out;
  out << "scenario,method,trials,rmse_tool_mm,p95_tool_mm,max_tool_mm,rmse_rot_deg,rmse_sensor_p_"
         "mm,"
         "crlb_rmse_tool_mm,nees_mean,median_time_us,robot_moves,failures,mean_tool_mm,ratio_to_"
         "bound,"
         "nees_dof,rmse_tool_x_mm,rmse_tool_y_mm,rmse_tool_z_mm,mean_alpha_err_deg,mean_beta_err_"
         "deg,"
         "mean_gamma_err_deg,locates,cycle_time_s\n";
  for (const MethodSummary& s : r.summary) {
    out << s.scenario << "," << s.method << "," << s.trials << "," << Csv(s.rmse_tool_mm) << ","
        << Csv(s.p95_tool_mm) << "," << Csv(s.max_tool_mm) << "," << Csv(s.rmse_rot_deg) << ","
        << Csv(s.rmse_sensor_p_mm) << "," << Csv(s.crlb_rmse_tool_mm) << "," << Csv(s.nees_mean)
        << "," << Csv(s.median_time_us) << "," << Csv(s.robot_poses) << "," << s.failures << ","
        << Csv(s.mean_tool_mm) << "," << Csv(s.ratio_to_bound) << "," << Csv(s.nees_dof) << ","
        << Csv(s.rmse_tool_xyz_mm.x()) << "," << Csv(s.rmse_tool_xyz_mm.y()) << ","
        << Csv(s.rmse_tool_xyz_mm.z()) << "," << Csv(s.mean_zxz_error_deg.x()) << ","
        << Csv(s.mean_zxz_error_deg.y()) << "," << Csv(s.mean_zxz_error_deg.z()) << ","
        << Csv(s.locates) << "," << Csv(s.cycle_time_s) << "\n";
  }
  return out.str();
}

std::string TrialsCsv(const BenchResult& r) {
  std::ostringstream out;
  out << "scenario,method,trial,seed,ok,exit_code,tool_err_x_mm,tool_err_y_mm,tool_err_z_mm,tool_"
         "err_mm,"
         "rot_err_deg,sensor_p_err_mm,alpha_err_deg,beta_err_deg,gamma_err_deg,crlb_tool_rmse_mm,"
         "nees,"
         "nees_dof,time_us,outliers,robot_poses,locates,cycle_time_s,error\n";
  for (const TrialRecord& t : r.trials) {
    out << t.scenario << "," << t.method << "," << t.trial << "," << t.seed << "," << (t.ok ? 1 : 0)
        << "," << t.exit_code << ",";
    if (t.ok) {
      out << Csv(t.tool_error_mm.x()) << "," << Csv(t.tool_error_mm.y()) << ","
          << Csv(t.tool_error_mm.z()) << "," << Csv(t.tool_error_norm_mm) << ","
          << Csv(t.rot_error_deg) << "," << Csv(t.sensor_p_error_mm) << ","
          << Csv(t.zxz_error_deg.x()) << "," << Csv(t.zxz_error_deg.y()) << ","
          << Csv(t.zxz_error_deg.z()) << ",";
    } else {
      out << ",,,,,,,,,";
    }
    out << Csv(t.crlb_tool_rmse_mm) << "," << Csv(t.nees) << "," << t.nees_dof << ","
        << Csv(t.time_us) << "," << t.outliers << "," << t.robot_poses << "," << t.locates << ","
        << Csv(t.cycle_time_s) << "," << (t.ok ? "" : CsvText(t.error)) << "\n";
  }
  return out.str();
}

namespace {

Status Write(const fs::path& path, const std::string& text) {
  return WriteFileAtomically(path.string(), text);
}

}  // namespace

Status RunGnuplot(const fs::path& dir, const std::string& name, const std::string& script) {
  BEAMCAL_RETURN_IF_ERROR(Write(dir / (name + ".gp"), script));
  const std::string command =
      "cd '" + dir.string() + "' && gnuplot '" + name + ".gp' >/dev/null 2>&1";
  if (std::system(command.c_str()) != 0)
    return Status::Failed("gnuplot failed on " + (dir / (name + ".gp")).string());
  return Status::Ok();
}

namespace {

Status ErrorCdfPlot(const BenchResult& r, const std::string& scenario, const fs::path& dir) {
  std::map<std::string, std::vector<double>> errors;
  for (const TrialRecord& t : r.trials)
    if (t.scenario == scenario && t.ok && t.tool_error_norm_mm > 0.0)
      errors[t.method].push_back(t.tool_error_norm_mm);
  if (errors.empty()) return Status::Ok();
  std::string plot = "set terminal pngcairo size 900,600\nset output 'error_cdf_" + scenario +
                     ".png'\nset logscale x\nset xlabel 'tool offset error |t_{est} - t| (mm)'\n"
                     "set ylabel 'fraction of trials'\nset key bottom right\nset grid\n"
                     "set title 'Tool offset error distribution, scenario " +
                     scenario + "'\nplot ";
  bool first = true;
  for (auto& [method, e] : errors) {
    std::sort(e.begin(), e.end());
    std::ostringstream data;
    for (size_t i = 0; i < e.size(); ++i)
      data << Csv(e[i]) << " " << Csv((i + 1.0) / e.size()) << "\n";
    const std::string file = "error_cdf_" + scenario + "_" + method + ".dat";
    BEAMCAL_RETURN_IF_ERROR(Write(dir / file, data.str()));
    plot += std::string(first ? "" : ", ") + "'" + file + "' using 1:2 with steps lw 2 title '" +
            method + "'";
    first = false;
  }
  return RunGnuplot(dir, "error_cdf_" + scenario, plot + "\n");
}

// The points are the scenarios of the paper's cell without droplets: the
// paper scenario and the noise sweep. A dotted vertical marks the paper's
// noise level.
Status RatioVsNoisePlot(const BenchResult& r, const std::vector<BenchScenario>& scenarios,
                        const fs::path& dir) {
  std::vector<const BenchScenario*> noise;
  for (const BenchScenario& s : scenarios)
    if (s.name == "paper" || s.name.rfind("noise-", 0) == 0) noise.push_back(&s);
  std::sort(noise.begin(), noise.end(), [](const BenchScenario* a, const BenchScenario* b) {
    return a->sigma_edge < b->sigma_edge;
  });
  if (noise.size() < 2) return Status::Ok();
  std::set<std::string> methods;
  for (const MethodSummary& s : r.summary) methods.insert(s.method);
  const std::string paper = Csv(kPaperSigmaEdgeMm);
  std::string plot =
      "set terminal pngcairo size 900,600\nset output 'ratio_vs_noise.png'\nset logscale xy\n"
      "set xlabel 'sigma_{edge} (mm)'\nset ylabel 'tool RMSE / Cramer-Rao bound'\nset grid\n"
      "set key top left\nset title 'Efficiency versus noise (paper scenario)'\n"
      "set arrow from " +
      paper + ", graph 0 to " + paper +
      ", graph 1 nohead dt 3 lw 2 lc rgb 'gray40'\n"
      "set label \"the paper's noise\\nsigma_{edge} " +
      paper + " mm\" at " + paper + ", graph 0.25 offset 1,0 tc rgb 'gray40'\nplot ";
  bool first = true;
  for (const std::string& m : methods) {
    std::ostringstream data;
    for (const BenchScenario* s : noise)
      if (const MethodSummary* ms = Find(r, s->name, m))
        if (std::isfinite(ms->ratio_to_bound))
          data << Csv(s->sigma_edge) << " " << Csv(ms->ratio_to_bound) << "\n";
    const std::string file = "ratio_vs_noise_" + m + ".dat";
    BEAMCAL_RETURN_IF_ERROR(Write(dir / file, data.str()));
    plot += std::string(first ? "" : ", ") + "'" + file +
            "' using 1:2 with linespoints lw 2 title '" + m + "'";
    first = false;
  }
  return RunGnuplot(dir, "ratio_vs_noise",
                    plot + ", 1 with lines dt 2 lc rgb 'black' title 'bound'\n");
}

Status ArcSweepPlot(const std::vector<ArcSweepRow>& rows, const fs::path& dir) {
  if (rows.empty()) return Status::Ok();
  std::map<std::string, std::pair<std::ostringstream, std::ostringstream>>
      data;  // samples, envelope
  for (const ArcSweepRow& row : rows) {
    auto& [samples, envelope] = data[CircleFitMethodName(row.method)];
    for (double e : row.samples_mm) samples << Csv(row.radius_mm) << " " << Csv(e) << "\n";
    envelope << Csv(row.radius_mm) << " " << Csv(3.0 * row.predicted_sigma_mm) << " "
             << Csv(row.p997_mm) << "\n";
  }
  std::string plot =
      "set terminal pngcairo size 900,600\nset output 'fig12_arc_sweep.png'\nset logscale y\n"
      "set xlabel 'arc radius R (mm), arc as long as the +-52.5 mm travel allows'\n"
      "set ylabel 'planar centre error (mm)'\nset grid\nset key top left\n"
      "set title 'Planar error of one arc versus its radius (paper Fig. 12)'\nplot ";
  bool first = true;
  int color = 1;
  for (auto& [method, streams] : data) {
    const std::string samples = "fig12_" + method + "_samples.dat",
                      envelope = "fig12_" + method + "_envelope.dat";
    BEAMCAL_RETURN_IF_ERROR(Write(dir / samples, streams.first.str()));
    BEAMCAL_RETURN_IF_ERROR(Write(dir / envelope, streams.second.str()));
    plot += std::string(first ? "" : ", ") + "'" + samples + "' using ($1+" +
            std::to_string(4 * (color - 1)) + "):2 with dots lc " + std::to_string(color) +
            " title '" + method + " trials', '" + envelope + "' using 1:2 with lines lw 2 lc " +
            std::to_string(color) + " title '" + method + " predicted 3 sigma', '" + envelope +
            "' using 1:3 with points pt 7 lc " + std::to_string(color) + " title '" + method +
            " observed 99.73%'";
    first = false;
    ++color;
  }
  return RunGnuplot(dir, "fig12_arc_sweep", plot + "\n");
}

}  // namespace

Status WriteBenchOutputs(const BenchResult& result, const std::vector<BenchScenario>& scenarios,
                         const std::vector<ArcSweepRow>& arc_sweep, const std::string& markdown,
                         const std::string& dir, bool plots) {
  const fs::path out(dir);
  BEAMCAL_RETURN_IF_ERROR(Write(out / "summary.csv", SummaryCsv(result)));
  BEAMCAL_RETURN_IF_ERROR(Write(out / "trials.csv", TrialsCsv(result)));
  BEAMCAL_RETURN_IF_ERROR(Write(out / "report.md", markdown));
  if (!plots) return Status::Ok();
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0)
    return Status::Failed("gnuplot is not installed: CSV and report written, no plots");
  for (const BenchScenario& s : scenarios)
    BEAMCAL_RETURN_IF_ERROR(ErrorCdfPlot(result, s.name, out));
  BEAMCAL_RETURN_IF_ERROR(RatioVsNoisePlot(result, scenarios, out));
  return ArcSweepPlot(arc_sweep, out);
}

}  // namespace beamcal
