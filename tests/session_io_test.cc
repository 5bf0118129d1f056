#include "core/session_io.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <optional>
#include <sstream>

#include "core/json_reader.h"
#include "core/result_io.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// 17 significant digits: the double itself.
std::string FormatExact(double v) {
  std::ostringstream s;
  s << std::setprecision(17) << v;
  return s.str();
}

TEST(SessionIoTest, ReadsTheFormatExample) {
  const StatusOr<Session> s = ReadSessionFile(TestDataDir() + "/good/format_example.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->sensor.beams_deg, (std::vector<double>{45.0, 135.0}));
  EXPECT_EQ(s->sensor.travel.z.max, 150.0);
  ASSERT_EQ(s->tools.size(), 2u);
  EXPECT_EQ(s->tools[0].name, "torch");  // File order is kept.
  EXPECT_FALSE(s->tools[0].offset.has_value());
  EXPECT_EQ(*s->tools[1].offset, Eigen::Vector3d(0, 0, 250));
  ASSERT_TRUE(s->priors.sensor_height);
  EXPECT_EQ(s->priors.sensor_height->sigma, 0.02);
  ASSERT_EQ(s->observations.size(), 3u);
  const Observation& arc = s->observations[1];
  EXPECT_EQ(arc.id, "arc0-03");
  EXPECT_EQ(arc.stage, "arc");
  // rpy_deg [180, 0, 10] = Rz(10) Rx(180).
  EXPECT_LT(
      RotationErrorDeg(arc.base_from_flange.RotationMatrix(), RotZ(10 * kDegToRad) * RotX(kPi)),
      1e-12);
  ASSERT_EQ(arc.edges.size(), 2u);
  EXPECT_TRUE(arc.edges[0].blocked);
  EXPECT_EQ(arc.edges[0].scan, ScanAxis::kUnknown);
  EXPECT_EQ(arc.edges[1].scan, ScanAxis::kX);
  EXPECT_EQ(arc.edges[1].axes.x, 3.6);
  EXPECT_FALSE(s->observations[2].tcp_in_sensor.has_value());
  ASSERT_TRUE(s->truth);
  EXPECT_EQ(*s->truth->Tool("torch"), Eigen::Vector3d(188.4, -233.4, 288.5));
}

TEST(SessionIoTest, ToolMayBeLeftOutWithOneTool) {
  const std::string text = R"({"format": "beamcal-session", "version": 1,
    "sensor": {"beams_deg": [45, 135]}, "tools": {"pin": {"radius": 1}},
    "observations": [{"id": "a", "flange": {"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0]},
                      "tcp_S": [1, 2, 3]}]})";
  const StatusOr<Session> s = ParseSession(text, "inline.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->observations[0].tool, "pin");
  // Defaults of FORMAT.md where the file is silent.
  EXPECT_EQ(s->sensor.sensing_diameter, 210.0);
  EXPECT_EQ(s->sensor.travel.x.min, -52.5);
  EXPECT_FALSE(s->sensor.sigma_tcp.has_value());
}

// A quaternion's norm must be 1 to 1e-6 (what 7 printed digits hold): just
// outside, 1 +- 2e-6, is refused naming the field; just inside, 1 +- 5e-7,
// is read.
TEST(SessionIoTest, QuaternionNormToleranceIsOneInAMillion) {
  auto session_with_flange_q = [](double scale) {
    char q[128];
    std::snprintf(q, sizeof(q), "[%.10f, %.10f, %.10f, %.10f]", 0.5 * scale, 0.5 * scale,
                  -0.5 * scale, 0.5 * scale);
    return std::string(R"({"format": "beamcal-session", "version": 1,
      "sensor": {"beams_deg": [45, 135]}, "tools": {"pin": {"radius": 1}},
      "observations": [{"id": "a", "flange": {"p": [0, 0, 0], "q_wxyz": )") +
           q + R"(}, "tcp_S": [1, 2, 3]}]})";
  };
  for (double off : {2e-6, -2e-6}) {
    const StatusOr<Session> s = ParseSession(session_with_flange_q(1.0 + off), "q.json");
    ASSERT_FALSE(s.ok()) << "norm 1 + " << off << " was accepted";
    EXPECT_EQ(s.status().code(), StatusCode::kInvalidInput);
    EXPECT_EQ(
        s.status().message().rfind("q.json: observations[0] (id \"a\"): flange.q_wxyz: norm ", 0),
        0u)
        << s.status().message();
    EXPECT_NE(s.status().message().find(" is not 1"), std::string::npos) << s.status().message();
  }
  for (double off : {5e-7, -5e-7}) {
    const StatusOr<Session> s = ParseSession(session_with_flange_q(1.0 + off), "q.json");
    EXPECT_TRUE(s.ok()) << "norm 1 + " << off << ": " << s.status().message();
  }
}

// The byte budget outside the observations is for all of it together, not
// for each top-level member (members of half the budget each used to pass).
TEST(SessionIoTest, OneBudgetForEverythingOutsideTheObservations) {
  auto session_with = [](int members) {
    std::string zeros = "[0";
    for (int i = 1; i < 40; ++i) zeros += ", 0";
    zeros += "]";
    std::string text = R"({"format": "beamcal-session", "version": 1,
      "sensor": {"beams_deg": [45, 135]}, "tools": {"pin": {"radius": 1}},)";
    for (int m = 0; m < members; ++m) text += "\"extra" + std::to_string(m) + "\": " + zeros + ",";
    return text +
           R"("observations": [{"id": "a", "flange": {"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0]},
                                       "tcp_S": [1, 2, 3]}]})";
  };
  ReadOptions options;
  options.max_json_bytes = 3000;  // 40 numbers take about 1,300 bytes in memory.
  const StatusOr<Session> one = ParseSession(session_with(1), "one.json", options);
  EXPECT_TRUE(one.ok()) << one.status().message();
  const StatusOr<Session> three = ParseSession(session_with(3), "three.json", options);
  ASSERT_FALSE(three.ok());
  EXPECT_NE(three.status().message().find(
                "too large: more than 3000 bytes of JSON in the file outside the "
                "observations"),
            std::string::npos)
      << three.status().message();
}

// Every file of tests/data/bad is refused with InvalidInput and a message
// that starts with the file name and contains the listed fragment.
TEST(SessionIoTest, MalformedCorpusGivesTheExpectedMessages) {
  const std::string dir = TestDataDir() + "/bad";
  std::ifstream manifest(dir + "/expected.tsv");
  ASSERT_TRUE(manifest) << "no manifest in " << dir;
  std::string line;
  int cases = 0;
  while (std::getline(manifest, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t tab = line.find('\t');
    ASSERT_NE(tab, std::string::npos) << line;
    const std::string file = dir + "/" + line.substr(0, tab);
    const std::string fragment = line.substr(tab + 1);
    const StatusOr<Session> s = ReadSessionFile(file);
    ASSERT_FALSE(s.ok()) << file << " was accepted";
    EXPECT_EQ(s.status().code(), StatusCode::kInvalidInput) << file;
    EXPECT_EQ(s.status().message().rfind(file, 0), 0u) << s.status().message();
    EXPECT_NE(s.status().message().find(fragment), std::string::npos)
        << file << "\n  message: " << s.status().message() << "\n  expected: " << fragment;
    ++cases;
  }
  EXPECT_GE(cases, 20);
}

TEST(SessionIoTest, MalformedJsonReportsLineAndColumn) {
  const StatusOr<Session> s =
      ParseSession("{\n  \"format\": \"beamcal-session\",\n  \"version\" 1\n}", "x.json");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().message().rfind("x.json:3:13: malformed JSON", 0), 0u)
      << s.status().message();
}

TEST(SessionIoTest, MissingAndNonRegularFiles) {
  EXPECT_NE(ReadSessionFile("/nonexistent/s.json").status().message().find("no such file"),
            std::string::npos);
  EXPECT_NE(ReadSessionFile("/tmp").status().message().find("not a regular file"),
            std::string::npos);
  ReadOptions small;
  small.max_file_bytes = 10;
  EXPECT_NE(ReadSessionFile(TestDataDir() + "/good/format_example.json", small)
                .status()
                .message()
                .find("larger than the 10-byte limit"),
            std::string::npos);
}

Session FullSession() {
  Session s;
  s.sensor.beams_deg = {30.0, 120.0, 75.0};
  s.sensor.beam_width = 0.05;
  s.sensor.travel.z = {-10.0, 100.0};
  s.sensor.sigma_tcp = 0.02;
  s.sensor.sigma_tcp_xyz = Eigen::Vector3d(0.004, 0.005, 0.007);
  s.sensor.sigma_edge = 0.01;
  s.tools = {{"b_tool", 0.6, std::nullopt}, {"a_ref", 3.0, Eigen::Vector3d(1.0 / 3.0, 0, 250)}};
  s.priors.sensor_height = HeightPrior{250.125, 0.02};
  s.robot = RobotNoise{0.02, 0.005};
  std::mt19937 rng(1);
  for (int i = 0; i < 4; ++i) {
    Observation o;
    o.id = "obs-" + std::to_string(i);
    o.tool = i == 3 ? "a_ref" : "b_tool";
    o.stage = i == 0 ? "" : "arc";
    o.base_from_flange = Pose(RandomRotation(&rng), Eigen::Vector3d(600.1 + i, 150.0 / 7.0, 701.5));
    if (i != 2) o.tcp_in_sensor = Eigen::Vector3d(0.1 * i, -0.2, 40.0 + 1e-9 * i);
    if (i >= 1) o.axes = SensorAxes{1.0 * i, -2.0, 40.5, 15.0};
    if (i == 1) o.robot = RobotNoise{0.0, 1.0 / 3.0};
    if (i >= 2) {
      o.edges.push_back(Edge{2, true, SensorAxes{2.7, -2.0, 40.5, 15.0}, ScanAxis::kY, std::nullopt,
                             std::nullopt});
      o.edges.push_back(Edge{0, false, SensorAxes{3.6, -2.0, 40.5, 15.0}, ScanAxis::kUnknown,
                             std::nullopt, std::nullopt});
    }
    s.observations.push_back(o);
  }
  Truth truth;
  truth.base_from_sensor = Pose(RandomRotation(&rng), Eigen::Vector3d(600, 150, 250));
  truth.tcp_in_flange = {{"b_tool", Eigen::Vector3d(188.4, -233.4, 288.5)}};
  s.truth = truth;
  return s;
}

void ExpectSameSession(const Session& a, const Session& b) {
  EXPECT_EQ(a.sensor.beams_deg, b.sensor.beams_deg);
  EXPECT_EQ(a.sensor.beam_width, b.sensor.beam_width);
  EXPECT_EQ(a.sensor.travel.z.min, b.sensor.travel.z.min);
  EXPECT_EQ(a.sensor.sigma_tcp, b.sensor.sigma_tcp);
  EXPECT_EQ(*a.sensor.sigma_tcp_xyz, *b.sensor.sigma_tcp_xyz);
  EXPECT_EQ(a.sensor.sigma_edge, b.sensor.sigma_edge);
  ASSERT_EQ(a.tools.size(), b.tools.size());
  for (size_t i = 0; i < a.tools.size(); ++i) {
    EXPECT_EQ(a.tools[i].name, b.tools[i].name);
    EXPECT_EQ(a.tools[i].radius, b.tools[i].radius);
    EXPECT_EQ(a.tools[i].offset, b.tools[i].offset);
  }
  EXPECT_EQ(a.priors.sensor_height->value, b.priors.sensor_height->value);
  EXPECT_EQ(a.robot.has_value(), b.robot.has_value());
  ASSERT_EQ(a.observations.size(), b.observations.size());
  for (size_t i = 0; i < a.observations.size(); ++i) {
    const Observation& x = a.observations[i];
    const Observation& y = b.observations[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.tool, y.tool);
    EXPECT_EQ(x.stage, y.stage);
    // Doubles are written with round-trip precision: equality is exact.
    EXPECT_EQ(x.base_from_flange.rotation.coeffs(), y.base_from_flange.rotation.coeffs());
    EXPECT_EQ(x.base_from_flange.translation, y.base_from_flange.translation);
    EXPECT_EQ(x.tcp_in_sensor, y.tcp_in_sensor);
    EXPECT_EQ(x.axes.has_value(), y.axes.has_value());
    EXPECT_EQ(x.robot.has_value(), y.robot.has_value());
    EXPECT_EQ(a.RobotNoiseOf(x).sigma_p, b.RobotNoiseOf(y).sigma_p);
    EXPECT_EQ(a.RobotNoiseOf(x).sigma_rot_deg, b.RobotNoiseOf(y).sigma_rot_deg);
    ASSERT_EQ(x.edges.size(), y.edges.size());
    for (size_t k = 0; k < x.edges.size(); ++k) {
      EXPECT_EQ(x.edges[k].beam, y.edges[k].beam);
      EXPECT_EQ(x.edges[k].blocked, y.edges[k].blocked);
      EXPECT_EQ(x.edges[k].axes.x, y.edges[k].axes.x);
      EXPECT_EQ(x.edges[k].axes.theta_deg, y.edges[k].axes.theta_deg);
      EXPECT_EQ(x.edges[k].scan, y.edges[k].scan);
    }
  }
  ASSERT_TRUE(b.truth);
  EXPECT_EQ(a.truth->base_from_sensor.translation, b.truth->base_from_sensor.translation);
  EXPECT_EQ(*a.truth->Tool("b_tool"), *b.truth->Tool("b_tool"));
}

// A session of one located observation; `flange` and `sensor` are spliced in.
std::string OneObservation(const std::string& flange,
                           const std::string& sensor = R"("beams_deg": [45, 135])",
                           const std::string& tcp = "[1, 2, 3]") {
  return R"({"format": "beamcal-session", "version": 1, "sensor": {)" + sensor +
         R"(}, "tools": {"pin": {"radius": 1}}, "observations": [{"id": "a", "flange": )" + flange +
         R"(, "tcp_S": )" + tcp + "}]}";
}

std::string ReadError(const std::string& text) {
  const StatusOr<Session> s = ParseSession(text, "m.json");
  return s.ok() ? std::string() : s.status().message();
}

// FORMAT.md: a pose may be the 4x4 homogeneous matrix H_F^B, row-major.
TEST(SessionIoTest, ReadsPosesAsMatrices) {
  // Rz(90 deg) and p = (10, 20, 30).
  const StatusOr<Session> s = ParseSession(
      OneObservation(R"({"matrix": [[0, -1, 0, 10], [1, 0, 0, 20], [0, 0, 1, 30], [0, 0, 0, 1]]})"),
      "m.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  const Pose& pose = s->observations[0].base_from_flange;
  EXPECT_THAT(pose, PoseNear(Pose(RotZ(kPi / 2), Eigen::Vector3d(10, 20, 30)), 1e-12, 0.0));
}

TEST(SessionIoTest, RefusesBadMatrices) {
  const struct {
    const char* matrix;
    const char* message;
  } cases[] = {
      // Orthonormal to within 1e-6: 1e-7 off is accepted below, 1e-5 refused.
      {"[[1.00001, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
       "flange.matrix: the rotation is not orthonormal"},
      {"[[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
       "flange.matrix: the rotation has determinant -1 (a reflection"},
      {"[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1e-9, 1]]",
       "flange.matrix[3]: the last row must be exactly 0 0 0 1"},
      {"[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]", "flange.matrix: expected 4 rows of 4 numbers"},
      {"[[1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
       "flange.matrix[0]: expected 4 numbers, got 3"},
  };
  for (const auto& c : cases)
    EXPECT_THAT(ReadError(OneObservation(std::string(R"({"matrix": )") + c.matrix + "}")),
                HasSubstr(c.message))
        << c.matrix;
  EXPECT_EQ(ReadError(OneObservation(
                R"({"matrix": [[1.0000001, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]})")),
            "");
  // Exactly one of q_wxyz, rpy_deg, matrix.
  EXPECT_THAT(
      ReadError(OneObservation(
          R"({"p": [0, 0, 0], "matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]})")),
      HasSubstr("flange: has both matrix and p"));
  EXPECT_THAT(
      ReadError(OneObservation(
          R"({"q_wxyz": [1, 0, 0, 0], "matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]})")),
      HasSubstr("flange: has both matrix and q_wxyz"));
}

// The quaternion norm tolerance is 1e-6: 1 +- 5e-7 is read, 1 +- 2e-6 refused.
TEST(SessionIoTest, QuaternionNormToleranceIsOneMillionth) {
  for (const double d : {5e-7, -5e-7})
    EXPECT_EQ(ReadError(OneObservation(R"({"p": [0, 0, 0], "q_wxyz": [)" + FormatExact(1.0 + d) +
                                       ", 0, 0, 0]}")),
              "");
  for (const double d : {2e-6, -2e-6})
    EXPECT_THAT(ReadError(OneObservation(R"({"p": [0, 0, 0], "q_wxyz": [)" + FormatExact(1.0 + d) +
                                         ", 0, 0, 0]}")),
                ::testing::AllOf(HasSubstr("flange.q_wxyz: norm "), HasSubstr(" is not 1")));
}

// Only edges need the beams: a session of located TCPs may leave beams_deg out.
TEST(SessionIoTest, BeamsAreNeededOnlyByEdges) {
  const StatusOr<Session> s = ParseSession(
      OneObservation(R"({"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0]})", R"("sigma_tcp": 0.5)"),
      "m.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_TRUE(s->sensor.beams_deg.empty());
  // Written back without beams, read back the same.
  const StatusOr<std::string> text = SessionToJson(*s);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->find("beams_deg"), std::string::npos);
  ASSERT_TRUE(ParseSession(*text, "back.json").ok());
  const std::string with_edge =
      R"({"format": "beamcal-session", "version": 1, "sensor": {}, "tools": {"pin": {"radius": 1}},
          "observations": [{"id": "a", "flange": {"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0]},
          "edges": [{"beam": 0, "blocked": true, "axes": {"x": 0, "y": 0, "z": 0, "theta_deg": 0}}]}]})";
  EXPECT_THAT(ReadError(with_edge),
              HasSubstr("observations[0] (id \"a\"): edges[0]: an edge needs the sensor's beams: "
                        "sensor.beams_deg is missing"));
}

// nominal (a fixed-beam run's aim): read, written back the same, validated
// like truth (known tools, unit quaternions); no warning.
TEST(SessionIoTest, ReadsAndWritesTheNominalCell) {
  const std::string head =
      R"({"format": "beamcal-session", "version": 1, "sensor": {"sigma_tcp": 0.01},
          "tools": {"pin": {"radius": 1}}, "observations": [], "nominal": )";
  const StatusOr<Session> s =
      ParseSession(head + R"({"sensor": {"p": [850, -120, 310], "q_wxyz": [0, 1, 0, 0]},
                 "tools": {"pin": [3, -2, 160]}}})",
                   "n.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_TRUE(s->warnings.empty());
  ASSERT_TRUE(s->nominal && s->nominal->base_from_sensor);
  EXPECT_EQ(s->nominal->base_from_sensor->translation, Eigen::Vector3d(850, -120, 310));
  ASSERT_TRUE(s->nominal->Tool("pin"));
  EXPECT_EQ(*s->nominal->Tool("pin"), Eigen::Vector3d(3, -2, 160));
  // The tool stays one to estimate.
  EXPECT_FALSE(s->tools.front().offset);
  const StatusOr<std::string> text = SessionToJson(*s);
  ASSERT_TRUE(text.ok());
  const StatusOr<Session> back = ParseSession(*text, "back.json");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(*back->nominal->Tool("pin"), Eigen::Vector3d(3, -2, 160));
  EXPECT_EQ(back->nominal->base_from_sensor->rotation.coeffs(),
            s->nominal->base_from_sensor->rotation.coeffs());
  EXPECT_THAT(ReadError(head + R"({"tools": {"torch": [0, 0, 1]}}})"),
              HasSubstr("nominal.tools.torch: unknown tool"));
  EXPECT_THAT(ReadError(head + R"({"sensor": {"p": [0, 0, 0], "q_wxyz": [0, 1.1, 0, 0]}}})"),
              HasSubstr("nominal.sensor.q_wxyz: norm 1.1 is not 1"));
}

// Unknown keys are read past (a newer version's file), each a warning with
// the nearest known key; one warning for the same key in every observation.
TEST(SessionIoTest, UnknownKeysAreWarningsNamingTheNearestKnownOne) {
  const std::string text =
      R"({"format": "beamcal-session", "version": 1, "sensor": {"beams_deg": [45, 135],
          "sigma_tcpp": 0.01}, "tools": {"pin": {"radius": 1, "ofset": [0, 0, 1]}},
          "observations": [
            {"id": "a", "flange": {"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0], "speed": 3}, "tcp_S": [1, 2, 3]},
            {"id": "b", "flange": {"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0], "speed": 3}, "tcp_S": [1, 2, 3]},
            {"id": "c", "flange": {"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0], "speed": 3}, "tcp_S": [1, 2, 3]}],
          "priors": {"sensor_hieght": {"value": 250, "sigma": 0.1}}})";
  const StatusOr<Session> s = ParseSession(text, "u.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_FALSE(s->priors.sensor_height.has_value());
  EXPECT_FALSE(s->tools[0].offset.has_value());
  EXPECT_THAT(
      s->warnings,
      ::testing::UnorderedElementsAre(
          "u.json: sensor.sigma_tcpp: unknown key, ignored; did you mean \"sigma_tcp\"?",
          "u.json: tools.pin.ofset: unknown key, ignored; did you mean \"offset\"?",
          "u.json: observations[0] (id \"a\"): flange.speed: unknown key, ignored (and 2 more "
          "times)",
          "u.json: priors.sensor_hieght: unknown key, ignored; did you mean \"sensor_height\"?"));
  // Distinct unknown keys beyond 20 are counted in one warning.
  std::string many = R"({"format": "beamcal-session", "version": 1, "sensor": {)";
  for (int k = 0; k < 25; ++k) many += "\"extra" + std::to_string(k) + "\": 0, ";
  many += R"("sigma_tcp": 0.1}, "tools": {"pin": {}}, "observations": [{"id": "a",
    "flange": {"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0]}, "tcp_S": [1, 2, 3]}]})";
  const StatusOr<Session> capped = ParseSession(many, "many.json");
  ASSERT_TRUE(capped.ok()) << capped.status().message();
  ASSERT_EQ(capped->warnings.size(), 21u);
  EXPECT_EQ(capped->warnings.back(), "and 5 more unknown keys, also ignored");
  // A file without unknown keys has no warnings.
  const StatusOr<Session> good = ReadSessionFile(TestDataDir() + "/good/format_example.json");
  ASSERT_TRUE(good.ok());
  EXPECT_TRUE(good->warnings.empty());
}

TEST(SessionIoTest, EditDistanceCountsTranspositionsOnce) {
  EXPECT_EQ(json::EditDistance("sensor_hieght", "sensor_height"), 1u);
  EXPECT_EQ(json::EditDistance("", "abc"), 3u);
  EXPECT_EQ(json::EditDistance("kitten", "sitting"), 3u);
  EXPECT_EQ(json::NearestKey("sigma", {"sigma_tcp", "value"}), "");
  EXPECT_EQ(json::NearestKey("tcp_s", {"tcp_S", "stage"}), "tcp_S");
}

// A located TCP the sensor cannot see is bad input naming the observation.
TEST(SessionIoTest, LocatedTcpOutsideWhatTheSensorSeesIsRefused) {
  const std::string flange = R"({"p": [0, 0, 0], "q_wxyz": [1, 0, 0, 0]})";
  const std::string sensor = R"("beams_deg": [45, 135], "sensing_diameter": 100)";
  // Travel x, y +-52.5, z 0..150; sensing radius 50 mm; ball radius 1, margin 1 mm.
  EXPECT_EQ(ReadError(OneObservation(flange, sensor, "[101, 0, 40]")), "");
  EXPECT_THAT(ReadError(OneObservation(flange, sensor, "[106, 0, 40]")),
              HasSubstr("observations[0] (id \"a\"): tcp_S: [106, 0, 40] is 53.5 mm from the "
                        "travel in x-y: outside what the sensor can see"));
  EXPECT_EQ(ReadError(OneObservation(flange, sensor, "[0, 0, -1.9]")), "");
  EXPECT_THAT(ReadError(OneObservation(flange, sensor, "[0, 0, 152.5]")),
              HasSubstr("tcp_S: [0, 0, 152.5]: z is outside what the sensor can see"));
}

TEST(SessionIoTest, WriteReadRoundTripIsExact) {
  const Session original = FullSession();
  const std::string dir = MakeTempDir();
  const std::string path = dir + "/s.json";
  ASSERT_TRUE(WriteSessionFile(original, path).ok());
  const StatusOr<Session> back = ReadSessionFile(path);
  ASSERT_TRUE(back.ok()) << back.status().message();
  ExpectSameSession(original, *back);
  // Only the target is left: the temporary file was renamed.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  fs::remove_all(dir);
}

TEST(SessionIoTest, WriterRefusesNonFiniteNumbersAndLeavesTheOldFile) {
  const std::string dir = MakeTempDir();
  const std::string path = dir + "/s.json";
  Session s = FullSession();
  ASSERT_TRUE(WriteSessionFile(s, path).ok());
  const std::string before = ReadAll(path);
  s.observations[1].tcp_in_sensor->y() = std::numeric_limits<double>::quiet_NaN();
  const Status status = WriteSessionFile(s, path);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("non-finite number at observations[1].tcp_S[1]"),
            std::string::npos)
      << status.message();
  EXPECT_EQ(ReadAll(path), before);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  fs::remove_all(dir);
}

TEST(SessionIoTest, WriteIntoAMissingFolderFailsCleanly) {
  const Status status = WriteSessionFile(FullSession(), "/nonexistent/dir/s.json");
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("/nonexistent/dir/s.json"), std::string::npos);
}

}  // namespace
}  // namespace beamcal
