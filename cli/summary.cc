#include "cli/summary.h"

#include <map>
#include <sstream>

#include "cli/format_util.h"

namespace beamcal::cli {
namespace {

// Whether tangent coordinate `label` is determined: the covariance's labels
// where the result has them, the layout's first six (rot_x .. p_z) else.
bool Determined(const CalibrationResult& r, const std::string& label, int layout_index) {
  if (r.unobservable.empty()) return true;
  for (size_t i = 0; i < r.covariance_labels.size(); ++i)
    if (r.covariance_labels[i] == label) return i >= r.determined.size() || r.determined[i];
  if (r.covariance_labels.empty() && layout_index >= 0 &&
      static_cast<size_t>(layout_index) < r.determined.size())
    return r.determined[layout_index];
  return true;
}

// "(a, b, c) UNIT", each undetermined component as "undetermined".
std::string Values(const Eigen::Vector3d& v, const bool (&known)[3], int digits,
                   const std::string& unit) {
  std::string out = "(";
  for (int i = 0; i < 3; ++i)
    out += (i ? ", " : "") + (known[i] ? Fixed(v(i), digits) : std::string("undetermined"));
  return out + ") " + unit;
}

// " +- (a, b, c) UNIT" where a sigma is known ("-" where not); "" when none is.
std::string Sigmas(const std::optional<double> (&s)[3], int digits, const std::string& unit) {
  if (!s[0] && !s[1] && !s[2]) return "";
  std::string out = " +- (";
  for (int i = 0; i < 3; ++i) out += (i ? ", " : "") + (s[i] ? Fixed(*s[i], digits) : "-");
  return out + ") " + unit;
}

const char* kAxes[] = {"x", "y", "z"};

}  // namespace

std::string ResultSummary(const std::string& name, const CalibrationResult& r) {
  std::ostringstream out;
  out << name << ": " << r.method
      << (r.method == "joint" ? " (the default method" : " (the default method is joint")
      << ": every measurement refined together, with a covariance and an outlier test), "
      << r.residuals.count << " residuals, " << r.residuals.outliers.size() << " outliers";
  if (!r.covariance_labels.empty()) out << ", rank " << r.rank << "/" << r.covariance_labels.size();
  out << ", " << Fixed(r.time_ms, 2) << " ms\n";
  bool p_known[3], rotation_known = true;
  for (int i = 0; i < 3; ++i) {
    p_known[i] = Determined(r, std::string("p_") + kAxes[i], 3 + i);
    rotation_known = rotation_known && Determined(r, std::string("rot_") + kAxes[i], i);
  }
  out << "  sensor p " << Values(r.base_from_sensor.translation, p_known, 3, "mm")
      << Sigmas(r.sensor_p_sigma, 4, "mm") << " in {B}\n";
  const Eigen::Matrix3d rotation = r.base_from_sensor.RotationMatrix();
  if (rotation_known) {
    out << "  sensor rpy " << Vec3(RpyDegFromRotation(rotation), 4) << " deg (Rz Ry Rx), zxz "
        << Vec3(ZxzDegFromRotation(rotation), 4) << " deg (the paper's angles)\n";
  } else {
    out << "  sensor rotation undetermined (rpy and zxz not shown)\n";
  }
  const std::string rot_sigma = Sigmas(r.sensor_rot_sigma_deg, 5, "deg");
  if (!rot_sigma.empty())
    out << "  sensor rotation 1-sigma about x, y, z of {B}" << rot_sigma.substr(3) << "\n";
  std::map<std::string, bool> tool_known;  // Every component of the offset.
  for (const ToolResult& t : r.tools) {
    bool known[3];
    for (int i = 0; i < 3; ++i)
      known[i] = t.reference || Determined(r, t.name + "." + kAxes[i], -1);
    tool_known[t.name] = known[0] && known[1] && known[2];
    out << "  tool " << t.name << (t.reference ? " (reference)" : "") << " offset in {F} "
        << Values(t.offset, known, 4, "mm") << (t.reference ? "" : Sigmas(t.sigma, 4, "mm"))
        << "\n";
  }
  out << "  residual rms " << Fixed(r.residuals.rms, 4) << " mm, max " << Fixed(r.residuals.max, 4)
      << " mm";
  if (!r.residuals.outliers.empty()) {
    out << "; outliers:";
    for (const auto& id : r.residuals.outliers) out << " " << id;
  }
  out << "\n";
  for (const auto& [key, note] : r.notes)
    if (key == "noise_components") out << "  noise " << note << "\n";
  for (const auto& u : r.unobservable) out << "  unobservable: " << u << "\n";
  for (const auto& w : r.warnings) out << "  warning: " << w << "\n";
  if (r.truth_error) {
    // An undetermined value is where the gauge held it, not an estimate:
    // its error says nothing.
    auto error = [](bool known, double value, int digits, const char* unit) {
      return known ? Fixed(value, digits) + " " + unit : std::string("undetermined");
    };
    out << "  truth error:";
    for (const auto& [tool, d] : r.truth_error->tool_offset_mm)
      out << " tool " << tool << " " << error(tool_known[tool], d.norm(), 4, "mm") << ",";
    out << " sensor p "
        << error(p_known[0] && p_known[1] && p_known[2], r.truth_error->sensor_p_mm, 4, "mm")
        << ", rot " << error(rotation_known, r.truth_error->sensor_rot_deg, 5, "deg") << "\n";
  }
  return out.str();
}

}  // namespace beamcal::cli
