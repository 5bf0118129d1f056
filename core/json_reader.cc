#include "core/json_reader.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iomanip>
#include <limits>
#include <sstream>

namespace beamcal {
namespace json {
namespace {

constexpr size_t kMaxSuggestedKeyLength = 64;
// No robot's flange moves faster (mm/s).
constexpr double kMaxFlangeSpeedMmPerS = 10000.0;

// A norm near 1 needs enough digits to show how far it is from 1.
std::string FormatNorm(double norm) {
  std::ostringstream s;
  s << std::setprecision(std::abs(norm - 1.0) >= 1e-2 ? 3 : 10) << norm;
  return s.str();
}

// "edges[2].axes" -> "edges[].axes".
std::string WithoutIndices(const std::string& path) {
  std::string out;
  bool in_index = false;
  for (char c : path) {
    if (c == ']') in_index = false;
    if (!in_index) out += c;
    if (c == '[') in_index = true;
  }
  return out;
}

}  // namespace

std::string FormatNumber(double v) {
  std::ostringstream s;
  s << std::setprecision(6) << v;
  return s.str();
}

std::string Join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}
std::string Index(const std::string& path, size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

size_t EditDistance(const std::string& a, const std::string& b) {
  // d[i][j]: distance between the first i bytes of a and the first j of b.
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t substitution = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + substitution});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[a.size()][b.size()];
}

std::string NearestKey(const std::string& key, std::initializer_list<const char*> known) {
  // Far longer than any known key: no typo of one (and the distance's table
  // would grow with the key).
  if (key.size() > kMaxSuggestedKeyLength) return std::string();
  std::string nearest;
  size_t best = std::numeric_limits<size_t>::max();
  for (const char* k : known) {
    const size_t d = EditDistance(key, k);
    if (d < best) {
      best = d;
      nearest = k;
    }
  }
  return best <= std::max<size_t>(2, key.size() / 3) ? nearest : std::string();
}

void UnknownKeys::Add(const std::string& where, const std::string& generic, const std::string& path,
                      const std::string& suggestion) {
  const auto it = index_.find(generic);
  if (it != index_.end()) {
    ++entries_[it->second].count;
    return;
  }
  if (entries_.size() == kMaxUnknownKeyWarnings) {
    ++more_;
    return;
  }
  index_.emplace(generic, entries_.size());
  std::string printable = path;
  // Control bytes of the input must not reach the terminal.
  for (char& c : printable)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  std::string message = where + printable + ": unknown key, ignored";
  if (!suggestion.empty()) message += "; did you mean \"" + suggestion + "\"?";
  entries_.push_back(Entry{message, 1});
}

std::vector<std::string> UnknownKeys::Warnings() const {
  std::vector<std::string> out;
  for (const Entry& e : entries_) {
    out.push_back(e.message);
    if (e.count > 1) out.back() += " (and " + std::to_string(e.count - 1) + " more times)";
  }
  if (more_ > 0) out.push_back("and " + std::to_string(more_) + " more unknown keys, also ignored");
  return out;
}

Status Context::Error(const std::string& path, const std::string& what) const {
  std::string m = file + ": ";
  if (!scope.empty()) m += scope + ": ";
  if (!path.empty()) m += path + ": ";
  return Status::InvalidInput(m + what);
}

void Context::CheckKeys(const Json& obj, const std::string& path,
                        std::initializer_list<const char*> known) const {
  if (!unknown || !obj.is_object()) return;
  for (const auto& [key, value] : obj.items()) {
    bool found = false;
    for (const char* k : known) found = found || key == k;
    if (found) continue;
    const std::string where = file + ": " + (scope.empty() ? "" : scope + ": ");
    // One warning per place ("observations[].flange.x") for all observations.
    const std::string generic = Join(scope_place, WithoutIndices(Join(path, key)));
    unknown->Add(where, generic, Join(path, key), NearestKey(key, known));
  }
}

Status ExpectType(const Json& v, Json::value_t type, const char* what, const std::string& path,
                  const Context& ctx) {
  if (v.type() == type) return Status::Ok();
  return ctx.Error(path, std::string("expected ") + what + ", got " + v.type_name());
}

Status ExpectObject(const Json& v, const std::string& path, const Context& ctx) {
  return ExpectType(v, Json::value_t::object, "an object", path, ctx);
}

Status Member(const Json& obj, const char* key, bool required, const std::string& path,
              const Context& ctx, const Json** out) {
  *out = nullptr;
  const auto it = obj.find(key);
  if (it == obj.end() || it->is_null()) {
    if (required) return ctx.Error(Join(path, key), "missing");
    return Status::Ok();
  }
  *out = &*it;
  return Status::Ok();
}

Status Number(const Json& v, const std::string& path, const Context& ctx, double* out) {
  if (!v.is_number())
    return ctx.Error(path, std::string("expected a number, got ") + v.type_name());
  *out = v.get<double>();
  if (!std::isfinite(*out)) return ctx.Error(path, "is not a finite number");
  if (std::abs(*out) > kMaxMagnitude)
    return ctx.Error(path, FormatNumber(*out) + " is out of range (at most " +
                               FormatNumber(kMaxMagnitude) +
                               " in magnitude; lengths are mm, angles degrees)");
  return Status::Ok();
}

Status PositiveNumber(const Json& v, const std::string& path, const Context& ctx, double* out) {
  BEAMCAL_RETURN_IF_ERROR(Number(v, path, ctx, out));
  if (!(*out > 0.0)) return ctx.Error(path, FormatNumber(*out) + " is not positive");
  return Status::Ok();
}

Status Sigma(const Json& v, const std::string& path, const Context& ctx, double* out) {
  BEAMCAL_RETURN_IF_ERROR(PositiveNumber(v, path, ctx, out));
  if (*out < kMinSigma)
    return ctx.Error(path, FormatNumber(*out) + " mm is below " + FormatNumber(kMinSigma) + " mm");
  return Status::Ok();
}

Status NonNegativeNumber(const Json& v, const std::string& path, const Context& ctx, double* out) {
  BEAMCAL_RETURN_IF_ERROR(Number(v, path, ctx, out));
  if (*out < 0.0) return ctx.Error(path, FormatNumber(*out) + " is negative");
  return Status::Ok();
}

Status String(const Json& v, const std::string& path, const Context& ctx, std::string* out) {
  BEAMCAL_RETURN_IF_ERROR(ExpectType(v, Json::value_t::string, "a string", path, ctx));
  *out = v.get<std::string>();
  return Status::Ok();
}

Status Boolean(const Json& v, const std::string& path, const Context& ctx, bool* out) {
  BEAMCAL_RETURN_IF_ERROR(ExpectType(v, Json::value_t::boolean, "true or false", path, ctx));
  *out = v.get<bool>();
  return Status::Ok();
}

Status Integer(const Json& v, const std::string& path, const Context& ctx, std::int64_t min,
               std::int64_t max, int* out) {
  if (!v.is_number_integer())
    return ctx.Error(path, std::string("expected an integer, got ") + v.type_name());
  // Unsigned values above INT64_MAX read as negative; compare as unsigned first.
  if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(max))
    return ctx.Error(path, v.dump() + " is out of range [" + std::to_string(min) + ", " +
                               std::to_string(max) + "]");
  const std::int64_t value = v.get<std::int64_t>();
  if (value < min || value > max)
    return ctx.Error(path, std::to_string(value) + " is out of range [" + std::to_string(min) +
                               ", " + std::to_string(max) + "]");
  *out = static_cast<int>(value);
  return Status::Ok();
}

Status Strings(const Json& v, const std::string& path, const Context& ctx,
               std::vector<std::string>* out) {
  BEAMCAL_RETURN_IF_ERROR(ExpectType(v, Json::value_t::array, "an array of strings", path, ctx));
  out->resize(v.size());
  for (size_t i = 0; i < v.size(); ++i)
    BEAMCAL_RETURN_IF_ERROR(String(v[i], Index(path, i), ctx, &(*out)[i]));
  return Status::Ok();
}

Status Numbers(const Json& v, size_t n, const std::string& path, const Context& ctx, double* out,
               NumberReader read) {
  if (!v.is_array())
    return ctx.Error(
        path, "expected an array of " + std::to_string(n) + " numbers, got " + v.type_name());
  if (v.size() != n)
    return ctx.Error(path,
                     "expected " + std::to_string(n) + " numbers, got " + std::to_string(v.size()));
  for (size_t i = 0; i < n; ++i) BEAMCAL_RETURN_IF_ERROR(read(v[i], Index(path, i), ctx, &out[i]));
  return Status::Ok();
}

Status Vector3(const Json& v, const std::string& path, const Context& ctx, Eigen::Vector3d* out) {
  return Numbers(v, 3, path, ctx, out->data());
}

namespace {

Status ReadMatrix(const Json& v, const std::string& path, const Context& ctx, Pose* pose) {
  if (!v.is_array() || v.size() != 4)
    return ctx.Error(path, "expected 4 rows of 4 numbers (a 4x4 homogeneous matrix)");
  Eigen::Matrix4d h;
  for (int i = 0; i < 4; ++i) {
    double row[4];
    BEAMCAL_RETURN_IF_ERROR(Numbers(v[i], 4, Index(path, i), ctx, row));
    for (int j = 0; j < 4; ++j) h(i, j) = row[j];
  }
  if (h.row(3) != Eigen::RowVector4d(0, 0, 0, 1))
    return ctx.Error(Index(path, 3), "the last row must be exactly 0 0 0 1");
  const Eigen::Matrix3d r = h.topLeftCorner<3, 3>();
  const double orthonormality =
      (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthonormality > kMatrixTolerance)
    return ctx.Error(path, "the rotation is not orthonormal (R^T R differs from I by " +
                               FormatNumber(orthonormality) + ", more than " +
                               FormatNumber(kMatrixTolerance) + ")");
  const double det = r.determinant();
  if (std::abs(det - 1.0) > kMatrixTolerance)
    return ctx.Error(path, "the rotation has determinant " + FormatNumber(det) +
                               (det < 0 ? " (a reflection, not a rotation)" : ", not 1"));
  pose->rotation = Eigen::Quaterniond(r).normalized();
  pose->translation = h.topRightCorner<3, 1>();
  return Status::Ok();
}

}  // namespace

Status ReadPose(const Json& v, const std::string& path, const Context& ctx, Pose* pose) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path, {"p", "q_wxyz", "rpy_deg", "matrix"});
  const Json *p, *q, *rpy, *matrix;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "matrix", false, path, ctx, &matrix));
  if (matrix) {
    for (const char* key : {"p", "q_wxyz", "rpy_deg"})
      if (v.contains(key))
        return ctx.Error(path, std::string("has both matrix and ") + key +
                                   "; a matrix is the whole pose: give exactly one of q_wxyz, "
                                   "rpy_deg, matrix");
    return ReadMatrix(*matrix, Join(path, "matrix"), ctx, pose);
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "p", true, path, ctx, &p));
  BEAMCAL_RETURN_IF_ERROR(Vector3(*p, Join(path, "p"), ctx, &pose->translation));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "q_wxyz", false, path, ctx, &q));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "rpy_deg", false, path, ctx, &rpy));
  if (q && rpy)
    return ctx.Error(path,
                     "has both q_wxyz and rpy_deg; give exactly one of q_wxyz, rpy_deg, matrix");
  if (!q && !rpy)
    return ctx.Error(path, "needs a rotation: q_wxyz or rpy_deg (or a 4x4 matrix for the pose)");
  if (q) {
    double w[4];
    BEAMCAL_RETURN_IF_ERROR(Numbers(*q, 4, Join(path, "q_wxyz"), ctx, w));
    const double norm = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]);
    if (std::abs(norm - 1.0) > kQuaternionNormTolerance)
      return ctx.Error(Join(path, "q_wxyz"), "norm " + FormatNorm(norm) + " is not 1");
    pose->rotation = Eigen::Quaterniond(w[0], w[1], w[2], w[3]);
  } else {
    Eigen::Vector3d a;
    BEAMCAL_RETURN_IF_ERROR(Vector3(*rpy, Join(path, "rpy_deg"), ctx, &a));
    pose->rotation = Eigen::Quaterniond(RotationFromRpyDeg(a));
  }
  return Status::Ok();
}

Status ReadAxes(const Json& v, const std::string& path, const Travel& travel, const Context& ctx,
                SensorAxes* axes) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path, {"x", "y", "z", "theta_deg"});
  const struct {
    const char* key;
    double* value;
    const AxisRange* range;
  } fields[] = {{"x", &axes->x, &travel.x},
                {"y", &axes->y, &travel.y},
                {"z", &axes->z, &travel.z},
                {"theta_deg", &axes->theta_deg, &travel.theta_deg}};
  for (const auto& f : fields) {
    const Json* m;
    BEAMCAL_RETURN_IF_ERROR(Member(v, f.key, true, path, ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(Number(*m, Join(path, f.key), ctx, f.value));
    if (!f.range->Contains(*f.value))
      return ctx.Error(Join(path, f.key), FormatNumber(*f.value) + " is outside the travel [" +
                                              FormatNumber(f.range->min) + ", " +
                                              FormatNumber(f.range->max) + "]");
  }
  return Status::Ok();
}

Status ReadEdge(const Json& v, const std::string& path, const SensorSpec& sensor,
                const Context& ctx, Edge* edge) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path, {"beam", "blocked", "axes", "scan", "flange", "flange_velocity"});
  if (sensor.NumBeams() == 0)
    return ctx.Error(
        path, "an edge needs the sensor's beams: sensor.beams_deg is missing (or sensor.beams)");
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "beam", true, path, ctx, &m));
  const std::string beam_path = Join(path, "beam");
  if (!m->is_number_integer())
    return ctx.Error(beam_path, std::string("expected a beam index, got ") + m->type_name());
  const auto beam = m->get<std::int64_t>();
  if (beam < 0 || beam >= sensor.NumBeams())
    return ctx.Error(beam_path, "beam " + std::to_string(beam) +
                                    " does not exist (the sensor has " +
                                    std::to_string(sensor.NumBeams()) + " beams)");
  edge->beam = static_cast<int>(beam);
  BEAMCAL_RETURN_IF_ERROR(Member(v, "blocked", true, path, ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(
      ExpectType(*m, Json::value_t::boolean, "true or false", Join(path, "blocked"), ctx));
  edge->blocked = m->get<bool>();
  // A sensor without travel has no axes: absent axes mean q = 0.
  BEAMCAL_RETURN_IF_ERROR(Member(v, "axes", sensor.has_travel, path, ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadAxes(*m, Join(path, "axes"), sensor.travel, ctx, &edge->axes));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "scan", false, path, ctx, &m));
  if (m) {
    std::string scan;
    BEAMCAL_RETURN_IF_ERROR(String(*m, Join(path, "scan"), ctx, &scan));
    if (scan == "x")
      edge->scan = ScanAxis::kX;
    else if (scan == "y")
      edge->scan = ScanAxis::kY;
    else if (scan == "z")
      edge->scan = ScanAxis::kZ;
    else if (scan == "theta")
      edge->scan = ScanAxis::kTheta;
    else
      return ctx.Error(Join(path, "scan"), "\"" + scan + "\" is not one of x, y, z, theta");
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "flange", false, path, ctx, &m));
  if (m) {
    Pose flange;
    BEAMCAL_RETURN_IF_ERROR(ReadPose(*m, Join(path, "flange"), ctx, &flange));
    edge->base_from_flange = flange;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "flange_velocity", false, path, ctx, &m));
  if (m) {
    const std::string velocity_path = Join(path, "flange_velocity");
    if (!edge->base_from_flange)
      return ctx.Error(velocity_path,
                       "a velocity without a latched flange pose: give this edge's \"flange\"");
    Eigen::Vector3d velocity;
    BEAMCAL_RETURN_IF_ERROR(Vector3(*m, velocity_path, ctx, &velocity));
    // Faster than any robot's flange: a unit mistake (um/s?), not a speed.
    if (velocity.norm() > kMaxFlangeSpeedMmPerS)
      return ctx.Error(velocity_path, "speed " + FormatNumber(velocity.norm()) +
                                          " mm/s is beyond any robot's (10000 mm/s): is it in "
                                          "mm/s?");
    edge->flange_velocity = velocity;
  }
  return Status::Ok();
}

Status CheckHeader(const Json& doc, const char* format, const Context& ctx) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(doc, "", ctx));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "format", true, "", ctx, &m));
  std::string f;
  BEAMCAL_RETURN_IF_ERROR(String(*m, "format", ctx, &f));
  if (f != format) return ctx.Error("format", "\"" + f + "\" is not \"" + format + "\"");
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "version", true, "", ctx, &m));
  if (!m->is_number_integer() || m->get<std::int64_t>() != 1)
    return ctx.Error("version", m->dump() + " is not supported (only version 1)");
  return Status::Ok();
}

}  // namespace json
}  // namespace beamcal
