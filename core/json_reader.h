// Field helpers of the file readers (session_io.cc, result_io.cc): each reads
// one JSON value into a typed field and reports a problem as InvalidInput
// naming the file, the scope (an observation) and the field's path:
//   s.json: observations[3] (id "arc0-03"): flange.q_wxyz: norm 0.906 is not 1
// Needs nlohmann-json.
#ifndef BEAMCAL_CORE_JSON_READER_H_
#define BEAMCAL_CORE_JSON_READER_H_

#include <Eigen/Core>
#include <cstdint>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "core/geometry.h"
#include "core/session.h"
#include "core/status.h"

namespace beamcal {
namespace json {

using Json = nlohmann::ordered_json;

// Numbers beyond this (1000 km, or a million turns) are not a cell's; they
// would overflow the estimators' squares (1e200^2 is inf) into NaN.
constexpr double kMaxMagnitude = 1e9;
// Noise levels below this (a picometre) would blow up the whitened residuals.
constexpr double kMinSigma = 1e-9;
constexpr double kQuaternionNormTolerance = 1e-6;
constexpr double kMatrixTolerance = 1e-6;

// Field paths: Join("sensor", "travel") is "sensor.travel", Index("edges", 2)
// is "edges[2]".
std::string Join(const std::string& path, const std::string& key);
std::string Index(const std::string& path, size_t i);
// A number in a message, 6 significant digits.
std::string FormatNumber(double v);

// Unknown keys a reader met, one warning per key and place: an unknown key
// in many observations is one warning naming the first and the count. After
// kMaxUnknownKeyWarnings places the rest are counted in one more warning.
class UnknownKeys {
 public:
  static constexpr size_t kMaxUnknownKeyWarnings = 20;

  // `where` is the message prefix up to the key ("s.json: observations[3]
  // (id \"a\"): "), `generic` the key's place without the observation
  // ("observations[].flange.qwxyz"), `path` its path in the scope.
  void Add(const std::string& where, const std::string& generic, const std::string& path,
           const std::string& suggestion);
  // One sentence per unknown key, in the order met.
  std::vector<std::string> Warnings() const;

 private:
  struct Entry {
    std::string message;
    size_t count = 0;
  };
  std::vector<Entry> entries_;
  std::unordered_map<std::string, size_t> index_;
  size_t more_ = 0;  // Unknown keys at places beyond the first kMaxUnknownKeyWarnings.
};

// The optimal string alignment distance (Levenshtein with adjacent
// transpositions): "sensor_hieght" is 1 from "sensor_height".
size_t EditDistance(const std::string& a, const std::string& b);
// The known key nearest `key`, if it is near enough to be a typo of it
// (within a third of its length, at least 2 edits); empty otherwise.
std::string NearestKey(const std::string& key, std::initializer_list<const char*> known);

// Where the reader is: the file, the observation (if any), and builds the
// messages of FORMAT.md from a field path.
struct Context {
  Context() = default;
  explicit Context(std::string file_name, std::string scope_text = "")
      : file(std::move(file_name)), scope(std::move(scope_text)) {}

  std::string file;
  std::string scope;        // "observations[3] (id \"a\")", or empty.
  std::string scope_place;  // The scope without index and id: "observations[]".
  // Where unknown keys go (none: they are ignored).
  UnknownKeys* unknown = nullptr;

  Status Error(const std::string& path, const std::string& what) const;
  // Each member of the object `obj` (at `path`) not in `known` goes to
  // `unknown`, with the nearest known key.
  void CheckKeys(const Json& obj, const std::string& path,
                 std::initializer_list<const char*> known) const;
};

Status ExpectType(const Json& v, Json::value_t type, const char* what, const std::string& path,
                  const Context& ctx);
Status ExpectObject(const Json& v, const std::string& path, const Context& ctx);

// Finds obj[key]; *out is null when absent. A present null counts as absent
// only for optional fields.
Status Member(const Json& obj, const char* key, bool required, const std::string& path,
              const Context& ctx, const Json** out);

// obj[key], required, read by `read(value, path, ctx, out)`.
template <typename T, typename Reader>
Status Required(const Json& obj, const char* key, const std::string& path, const Context& ctx,
                Reader read, T* out) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(obj, key, true, path, ctx, &m));
  return read(*m, Join(path, key), ctx, out);
}

// A finite number of at most kMaxMagnitude.
Status Number(const Json& v, const std::string& path, const Context& ctx, double* out);
Status PositiveNumber(const Json& v, const std::string& path, const Context& ctx, double* out);
Status NonNegativeNumber(const Json& v, const std::string& path, const Context& ctx, double* out);
// A 1-sigma noise level, mm: positive and at least kMinSigma.
Status Sigma(const Json& v, const std::string& path, const Context& ctx, double* out);
Status String(const Json& v, const std::string& path, const Context& ctx, std::string* out);
Status Boolean(const Json& v, const std::string& path, const Context& ctx, bool* out);
// An integer in [min, max].
Status Integer(const Json& v, const std::string& path, const Context& ctx, std::int64_t min,
               std::int64_t max, int* out);
// An array of strings.
Status Strings(const Json& v, const std::string& path, const Context& ctx,
               std::vector<std::string>* out);

using NumberReader = Status (*)(const Json&, const std::string&, const Context&, double*);

// An array of exactly n numbers, each read by `read`.
Status Numbers(const Json& v, size_t n, const std::string& path, const Context& ctx, double* out,
               NumberReader read = Number);
Status Vector3(const Json& v, const std::string& path, const Context& ctx, Eigen::Vector3d* out);

// A pose of FORMAT.md: p and a unit q_wxyz, p and rpy_deg, or a 4x4
// homogeneous `matrix` (rotation orthonormal with determinant +1 to
// kMatrixTolerance, last row exactly 0 0 0 1).
Status ReadPose(const Json& v, const std::string& path, const Context& ctx, Pose* pose);

// Sensor axes {"x", "y", "z", "theta_deg"}, each inside `travel`.
Status ReadAxes(const Json& v, const std::string& path, const Travel& travel, const Context& ctx,
                SensorAxes* axes);
// An edge {"beam", "blocked", "axes", optional "scan"} of `sensor`: the beam
// exists, the axes are inside the travel.
Status ReadEdge(const Json& v, const std::string& path, const SensorSpec& sensor,
                const Context& ctx, Edge* edge);

// The document is an object with "format": `format` and "version": 1.
Status CheckHeader(const Json& doc, const char* format, const Context& ctx);

}  // namespace json
}  // namespace beamcal

#endif  // BEAMCAL_CORE_JSON_READER_H_
