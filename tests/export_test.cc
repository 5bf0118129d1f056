// Controller export: every controller's numbers, turned back into a rotation
// by formulas written here (not core/'s), give the result's rotation to 1e-9
// rad; the texts carry the same numbers; the command reads a result file.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>

#include "core/session_io.h"
#include "export/controller_export.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;

// A double of a 1e-9 rad target: the conversions lose a few ulps only.
constexpr double kRotTolRad = 1e-9;
constexpr double kMmTol = 1e-9;

// Rotations about one axis, written out (the test's own, not core/geometry).
Eigen::Matrix3d Rx(double a) {
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return r;
}
Eigen::Matrix3d Ry(double a) {
  Eigen::Matrix3d r;
  r << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return r;
}
Eigen::Matrix3d Rz(double a) {
  Eigen::Matrix3d r;
  r << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return r;
}
double Rad(double deg) { return deg * M_PI / 180.0; }

// The angle of R_a^T R_b, from its trace, good to ~1e-8 only near 0: use the
// Frobenius norm of the difference instead (= 2 sqrt(2) sin(angle / 2)).
double AngleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return 2.0 * std::asin(std::min(1.0, (a - b).norm() / (2.0 * std::sqrt(2.0))));
}

// Unit quaternion (w, x, y, z) to a rotation matrix, the textbook formula.
Eigen::Matrix3d FromWxyz(double w, double x, double y, double z) {
  Eigen::Matrix3d r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),   //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return r;
}

// Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2 for the unit axis k.
Eigen::Matrix3d FromRotationVector(double rx, double ry, double rz) {
  const double a = std::sqrt(rx * rx + ry * ry + rz * rz);
  if (a == 0.0) return Eigen::Matrix3d::Identity();
  Eigen::Matrix3d k;
  k << 0, -rz / a, ry / a, rz / a, 0, -rx / a, -ry / a, rx / a, 0;
  return Eigen::Matrix3d::Identity() + std::sin(a) * k + (1 - std::cos(a)) * k * k;
}

// Rotations to test: random ones (fixed seed) and the awkward ones: identity,
// 180 deg turns (UR's rotation vector at pi), pitch at +-90 deg (the Euler
// angles' gimbal lock) and just off it.
std::vector<Eigen::Quaterniond> TestRotations() {
  std::vector<Eigen::Quaterniond> rotations = {Eigen::Quaterniond::Identity()};
  rotations.emplace_back(Eigen::AngleAxisd(M_PI, Eigen::Vector3d(1, 2, 3).normalized()));
  rotations.emplace_back(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()));
  for (double pitch : {90.0, -90.0, 90.0 - 1e-7, -90.0 + 1e-5}) {
    rotations.emplace_back(Rz(Rad(30)) * Ry(Rad(pitch)) * Rx(Rad(-70)));
  }
  std::mt19937_64 rng(20261216);
  std::normal_distribution<double> n;
  for (int i = 0; i < 200; ++i)
    rotations.emplace_back(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized());
  return rotations;
}

TEST(ControllerExportTest, EveryControllersAnglesReproduceTheRotation) {
  const Eigen::Vector3d p(612.25, -140.5, 701.125);
  for (const Eigen::Quaterniond& q : TestRotations()) {
    const Pose pose(q, p);
    const Eigen::Matrix3d expected = q.toRotationMatrix();
    // KUKA A, B, C and Fanuc W, P, R and Yaskawa Rx, Ry, Rz: Rz * Ry * Rx.
    const FixedXyzFrame f = ToFixedXyz(pose);
    const Eigen::Matrix3d zyx =
        Rz(Rad(f.angles_deg.z())) * Ry(Rad(f.angles_deg.y())) * Rx(Rad(f.angles_deg.x()));
    EXPECT_LT(AngleBetween(zyx, expected), kRotTolRad) << q.coeffs().transpose();
    EXPECT_LE(std::abs(f.angles_deg.y()), 90.0);
    EXPECT_LT((f.position_mm - p).norm(), kMmTol);
    // ABB: w first, w >= 0.
    const AbbFrame abb = ToAbb(pose);
    EXPECT_GE(abb.rot[0], 0.0);
    EXPECT_NEAR(std::hypot(std::hypot(abb.rot[0], abb.rot[1]), std::hypot(abb.rot[2], abb.rot[3])),
                1.0, 1e-15);
    EXPECT_LT(AngleBetween(FromWxyz(abb.rot[0], abb.rot[1], abb.rot[2], abb.rot[3]), expected),
              kRotTolRad);
    // UR: metres, rotation vector of angle at most pi.
    const std::array<double, 6> ur = ToUr(pose);
    EXPECT_LT((Eigen::Vector3d(ur[0], ur[1], ur[2]) * 1000.0 - p).norm(), kMmTol);
    EXPECT_LE(Eigen::Vector3d(ur[3], ur[4], ur[5]).norm(), M_PI + 1e-15);
    EXPECT_LT(AngleBetween(FromRotationVector(ur[3], ur[4], ur[5]), expected), kRotTolRad);
  }
}

TEST(ControllerExportTest, HandComputedFrames) {
  // 90 deg about z: KUKA A = 90; ABB [cos 45, 0, 0, sin 45]; UR rz = pi/2.
  const Pose about_z(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                     Eigen::Vector3d(1000, 0, 0));
  const FixedXyzFrame f = ToFixedXyz(about_z);
  EXPECT_NEAR(f.angles_deg.z(), 90.0, 1e-12);
  EXPECT_NEAR(f.angles_deg.x(), 0.0, 1e-12);
  EXPECT_NEAR(f.angles_deg.y(), 0.0, 1e-12);
  const AbbFrame abb = ToAbb(about_z);
  EXPECT_NEAR(abb.rot[0], std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(abb.rot[3], std::sqrt(0.5), 1e-15);
  const std::array<double, 6> ur = ToUr(about_z);
  EXPECT_NEAR(ur[0], 1.0, 1e-15);  // 1000 mm.
  EXPECT_NEAR(ur[5], M_PI / 2, 1e-15);
  // A quaternion with w < 0 is written as its negative (the same rotation).
  const AbbFrame flipped =
      ToAbb(Pose(Eigen::Quaterniond(-0.5, 0.5, -0.5, 0.5), Eigen::Vector3d::Zero()));
  EXPECT_EQ(flipped.rot, (std::array<double, 4>{0.5, -0.5, 0.5, -0.5}));
}

CalibrationResult TwoToolResult() {
  CalibrationResult r;
  r.method = "joint";
  r.base_from_sensor = Pose(Eigen::Quaterniond(Rz(Rad(30)) * Ry(Rad(0.08)) * Rx(Rad(-0.05))),
                            Eigen::Vector3d(600.0, 150.0, 250.0));
  ToolResult torch;
  torch.name = "torch";
  torch.offset = Eigen::Vector3d(188.426, -233.443, 288.541);
  ToolResult pin;
  pin.name = "pin";
  pin.offset = Eigen::Vector3d(0.5, -1.25, 310.0);
  r.tools = {torch, pin};
  r.covariance_labels = {"rot_x", "rot_y", "rot_z", "p_x", "p_y", "p_z"};
  r.covariance = Eigen::MatrixXd::Identity(6, 6) * 1e-6;
  r.determined.assign(6, true);
  r.rank = 6;
  r.termination = "CONVERGENCE";
  return r;
}

TEST(ControllerExportTest, FramesFromResultPicksTheToolAndNamesTheOthers) {
  const CalibrationResult r = TwoToolResult();
  StatusOr<ExportFrames> first = FramesFromResult(r, "");
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->tool, "torch");
  EXPECT_TRUE(first->flange_from_tool.rotation.isApprox(Eigen::Quaterniond::Identity()));
  StatusOr<ExportFrames> pin = FramesFromResult(r, "pin");
  ASSERT_TRUE(pin.ok());
  EXPECT_EQ(pin->flange_from_tool.translation, Eigen::Vector3d(0.5, -1.25, 310.0));
  StatusOr<ExportFrames> none = FramesFromResult(r, "gripper");
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kInvalidInput);
  EXPECT_NE(none.status().message().find("torch, pin"), std::string::npos);
}

// A partial result's undetermined frame never reaches a controller.
TEST(ControllerExportTest, APartialResultIsRefusedNamingWhatIsUndetermined) {
  CalibrationResult r = TwoToolResult();
  r.unobservable = {"sensor rotation is undetermined: pivot-like"};
  StatusOr<ExportFrames> frames = FramesFromResult(r, "");
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(frames.status().message().find("pivot-like"), std::string::npos);
}

// The numbers after `key` in `text` (e.g. "X 1.5,Y -2" for keys X, Y).
double NumberAfter(const std::string& text, const std::string& key) {
  std::smatch m;
  const std::regex re(key + "[ =]?(-?[0-9]+\\.?[0-9]*)");
  if (!std::regex_search(text, m, re)) return NAN;
  return std::stod(m[1]);
}

TEST(ControllerExportTest, TextsCarryTheNumbers) {
  StatusOr<ExportFrames> frames = FramesFromResult(TwoToolResult(), "torch");
  ASSERT_TRUE(frames.ok());
  const FixedXyzFrame sensor = ToFixedXyz(frames->base_from_sensor);

  const std::string kuka = ExportText(Controller::kKuka, *frames, 3);
  std::smatch tool_line;
  ASSERT_TRUE(std::regex_search(kuka, tool_line, std::regex("TOOL_DATA\\[3\\]=\\{[^}]*\\}")));
  EXPECT_DOUBLE_EQ(NumberAfter(tool_line.str(), "X "), 188.426);
  EXPECT_DOUBLE_EQ(NumberAfter(tool_line.str(), "Y "), -233.443);
  EXPECT_DOUBLE_EQ(NumberAfter(tool_line.str(), "A "), 0.0);
  std::smatch base_line;
  ASSERT_TRUE(std::regex_search(kuka, base_line, std::regex("BASE_DATA\\[3\\]=\\{[^}]*\\}")));
  // Printed with 9 decimals of a degree.
  EXPECT_NEAR(NumberAfter(base_line.str(), "A "), sensor.angles_deg.z(), 1e-9);
  EXPECT_NEAR(NumberAfter(base_line.str(), "C "), sensor.angles_deg.x(), 1e-9);
  EXPECT_NEAR(sensor.angles_deg.z(), 30.0, 1e-9);

  const std::string abb = ExportText(Controller::kAbb, *frames, 1);
  EXPECT_NE(abb.find("PERS tooldata beamcal_torch:=[TRUE,[[188.426000,-233.443000,288.541000],"
                     "[1.000000000000,0.000000000000,0.000000000000,0.000000000000]]"),
            std::string::npos)
      << abb;
  EXPECT_NE(abb.find("PERS wobjdata beamcal_sensor:=[FALSE,TRUE,\"\",[[600.000000,150.000000,"
                     "250.000000],"),
            std::string::npos)
      << abb;

  const std::string fanuc = ExportText(Controller::kFanuc, *frames, 2);
  EXPECT_NE(fanuc.find("PR[99,1]=188.426000"), std::string::npos) << fanuc;
  EXPECT_NE(fanuc.find("UTOOL[2]=PR[99]"), std::string::npos);
  EXPECT_NE(fanuc.find("UFRAME[2]=PR[99]"), std::string::npos);
  EXPECT_NE(fanuc.find("/END"), std::string::npos);

  const std::string yaskawa = ExportText(Controller::kYaskawa, *frames, 1);
  std::smatch tool_file, user_frame;
  ASSERT_TRUE(std::regex_search(yaskawa, tool_file, std::regex("TOOL 1:[^\n]*")));
  EXPECT_DOUBLE_EQ(NumberAfter(tool_file.str(), "Z "), 288.541);
  EXPECT_DOUBLE_EQ(NumberAfter(tool_file.str(), "Rz "), 0.0);
  ASSERT_TRUE(std::regex_search(yaskawa, user_frame, std::regex("UF 1:[^\n]*")));
  EXPECT_DOUBLE_EQ(NumberAfter(user_frame.str(), "X "), 600.0);
  EXPECT_NEAR(NumberAfter(user_frame.str(), "Rz "), sensor.angles_deg.z(), 1e-9);
  // The taught +x point is 100 mm along the sensor's x axis from its origin.
  const Eigen::Vector3d xx = frames->base_from_sensor * Eigen::Vector3d(100, 0, 0);
  std::smatch xx_line;
  ASSERT_TRUE(std::regex_search(yaskawa, xx_line, std::regex("XX:[^\n]*")));
  EXPECT_NEAR(NumberAfter(xx_line.str(), "X "), xx.x(), 1e-6);
  EXPECT_NEAR(NumberAfter(xx_line.str(), "Z "), xx.z(), 1e-6);

  const std::string ur = ExportText(Controller::kUr, *frames, 1);
  EXPECT_NE(ur.find("set_tcp(p[0.188426000, -0.233443000, 0.288541000, 0.000000000000"),
            std::string::npos)
      << ur;
}

TEST(ControllerExportTest, JsonHasEveryControllersForm) {
  StatusOr<ExportFrames> frames = FramesFromResult(TwoToolResult(), "torch");
  ASSERT_TRUE(frames.ok());
  StatusOr<std::string> text = ExportJson(*frames);
  ASSERT_TRUE(text.ok());
  const nlohmann::json j = nlohmann::json::parse(*text);
  EXPECT_EQ(j["format"], "beamcal-export");
  EXPECT_EQ(j["tool"], "torch");
  const Eigen::Matrix3d expected = frames->base_from_sensor.RotationMatrix();
  const auto& base = j["kuka"]["base"];
  EXPECT_LT(AngleBetween(Rz(Rad(base["A"])) * Ry(Rad(base["B"])) * Rx(Rad(base["C"])), expected),
            kRotTolRad);
  const auto& uframe = j["fanuc"]["uframe"];
  EXPECT_LT(
      AngleBetween(Rz(Rad(uframe["r"])) * Ry(Rad(uframe["p"])) * Rx(Rad(uframe["w"])), expected),
      kRotTolRad);
  const auto& user = j["yaskawa"]["user_frame"];
  EXPECT_LT(AngleBetween(Rz(Rad(user["Rz"])) * Ry(Rad(user["Ry"])) * Rx(Rad(user["Rx"])), expected),
            kRotTolRad);
  const auto& rot = j["abb"]["wobjdata"]["rot"];
  EXPECT_LT(AngleBetween(FromWxyz(rot[0], rot[1], rot[2], rot[3]), expected), kRotTolRad);
  const auto& feature = j["ur"]["feature"];
  EXPECT_LT(AngleBetween(FromRotationVector(feature[3], feature[4], feature[5]), expected),
            kRotTolRad);
  EXPECT_DOUBLE_EQ(feature[0].get<double>(), 0.6);
  EXPECT_DOUBLE_EQ(j["abb"]["tooldata"]["trans"][2].get<double>(), 288.541);
}

class CliExportTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir(); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

TEST_F(CliExportTest, ExportsAResultFileAndRefusesBadFlags) {
  const std::string result = dir_ + "/r.json";
  ASSERT_TRUE(WriteResultFile(TwoToolResult(), result).ok());
  const CommandOutput json = RunBeamcal("export --result=" + result + " --to=json --tool=pin");
  ASSERT_EQ(json.exit_code, 0) << json.err;
  EXPECT_EQ(nlohmann::json::parse(json.out)["abb"]["tooldata"]["trans"][2], 310.0);

  const std::string out = dir_ + "/tool.src";
  const CommandOutput kuka = RunBeamcal("export --result=" + result + " --to=kuka --out=" + out);
  ASSERT_EQ(kuka.exit_code, 0) << kuka.err;
  EXPECT_NE(ReadAll(out).find("TOOL_DATA[1]={X 188.426000,"), std::string::npos);

  EXPECT_EQ(RunBeamcal("export --result=" + result + " --to=staubli").exit_code, 2);
  EXPECT_EQ(RunBeamcal("export --result=" + result + " --tool=gripper").exit_code, 2);
  EXPECT_EQ(RunBeamcal("export --result=" + result + " --slot=0").exit_code, 2);
  EXPECT_EQ(RunBeamcal("export --result=" + dir_ + "/missing.json").exit_code, 2);
  EXPECT_EQ(RunBeamcal("export --to=kuka").exit_code, 2);
}

}  // namespace
}  // namespace beamcal
