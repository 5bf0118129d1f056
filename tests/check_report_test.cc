// The check report file (beamcal-check v1): the writer of `beamcal check`,
// and the reader of `beamcal history`, as strict as the session and result
// readers (every field history uses required, finite, in range and named by
// its path).
#include "estimator/check_report.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace beamcal {
namespace {

using Json = nlohmann::ordered_json;

ToolCheckReport Report() {
  ToolCheckReport r;
  ToolShiftResult t;
  t.name = "torch";
  t.offset_before = Eigen::Vector3d(188.4, -233.4, 288.5);
  t.shift_mm = Eigen::Vector3d(0.03, -0.04, 0.0);
  t.offset_now = t.offset_before + t.shift_mm;
  t.covariance = Eigen::Vector3d(1e-4, 4e-4, 9e-4).asDiagonal();
  t.chi2 = 13.0;
  t.p_value = 0.0046;
  t.verdict = "changed";
  r.tools.push_back(t);
  r.sensor.verdict = "not-tested";
  r.tolerance_mm = 0.2;
  r.alpha = 0.01;
  r.verdict = "ok";
  r.advice = "the tool moved 0.05 mm, within tolerance";
  return r;
}

Json ReportJson() {
  CheckReportSource source;
  source.created_utc = "2026-12-16T12:00:00Z";
  const StatusOr<std::string> text = CheckReportToJson(Report(), source);
  EXPECT_TRUE(text.ok()) << text.status().message();
  return Json::parse(*text);
}

Status Parsed(const Json& doc) { return ParseCheckReport(doc.dump(), "r.json").status(); }

TEST(CheckReportTest, WhatTheWriterWritesTheReaderReads) {
  const StatusOr<CheckReportEntry> e = ParseCheckReport(ReportJson().dump(), "r.json");
  ASSERT_TRUE(e.ok()) << e.status().message();
  EXPECT_EQ(e->created_utc, "2026-12-16T12:00:00Z");
  EXPECT_EQ(e->created_s, 1797422400.0);  // 20803 days and 12 hours after 1970-01-01
  EXPECT_EQ(e->verdict, "ok");
  EXPECT_EQ(e->tolerance_mm, 0.2);
  ASSERT_EQ(e->tools.size(), 1u);
  EXPECT_EQ(e->tools[0].name, "torch");
  EXPECT_LT((e->tools[0].offset_now - Report().tools[0].offset_now).norm(), 1e-12);
  EXPECT_LT((e->tools[0].shift_sigma_mm - Eigen::Vector3d(0.01, 0.02, 0.03)).norm(), 1e-12);
  EXPECT_EQ(e->tools[0].verdict, "changed");
}

TEST(CheckReportTest, EachRequiredFieldIsNamedWhenMissing) {
  for (const char* key : {"format", "version", "created_utc", "verdict", "tolerance_mm", "tools"}) {
    Json doc = ReportJson();
    doc.erase(key);
    const Status s = Parsed(doc);
    EXPECT_EQ(s.code(), StatusCode::kInvalidInput) << key;
    EXPECT_EQ(s.message().rfind("r.json: " + std::string(key), 0), 0u) << s.message();
  }
  for (const char* key : {"offset_now", "shift_sigma_mm", "verdict"}) {
    Json doc = ReportJson();
    doc["tools"]["torch"].erase(key);
    const Status s = Parsed(doc);
    EXPECT_EQ(s.code(), StatusCode::kInvalidInput) << key;
    EXPECT_EQ(s.message().rfind("r.json: tools.torch." + std::string(key), 0), 0u) << s.message();
  }
}

// The reader these replace let a verdict of another type throw out of it
// (nlohmann's value()) and passed any number on (1e300, a negative sigma, a
// tolerance of 0) to the control chart and the drift test.
TEST(CheckReportTest, WrongTypesAndNumbersOutOfRangeAreRefused) {
  struct Case {
    void (*spoil)(Json*);
    std::string expected;
  };
  const std::vector<Case> cases = {
      {[](Json* d) { (*d)["tools"]["torch"]["verdict"] = 5; }, "r.json: tools.torch.verdict: "},
      {[](Json* d) { (*d)["tools"]["torch"]["verdict"] = "moved"; },
       "r.json: tools.torch.verdict: \"moved\" is not one of unchanged, changed, out-of-tolerance"},
      {[](Json* d) { (*d)["verdict"] = "fine"; },
       "r.json: verdict: \"fine\" is not one of ok, out-of-tolerance, sensor-moved"},
      {[](Json* d) { (*d)["format"] = 7; }, "r.json: format: "},
      {[](Json* d) { (*d)["tools"]["torch"]["offset_now"][1] = 1e300; },
       "r.json: tools.torch.offset_now[1]: "},
      {[](Json* d) { (*d)["tools"]["torch"]["shift_sigma_mm"][2] = -0.01; },
       "r.json: tools.torch.shift_sigma_mm[2]: "},
      {[](Json* d) { (*d)["tolerance_mm"] = 0.0; }, "r.json: tolerance_mm: "},
      // history orders by this time: one that timegm would normalize is refused.
      {[](Json* d) { (*d)["created_utc"] = "2026-02-30T12:00:00Z"; },
       "r.json: created_utc: \"2026-02-30T12:00:00Z\" is not a UTC time"},
      {[](Json* d) { (*d)["tools"]["torch"] = Json::array(); }, "r.json: tools.torch: "},
  };
  for (const Case& c : cases) {
    Json doc = ReportJson();
    c.spoil(&doc);
    const Status s = Parsed(doc);
    EXPECT_EQ(s.code(), StatusCode::kInvalidInput) << c.expected;
    EXPECT_EQ(s.message().substr(0, c.expected.size()), c.expected) << s.message();
  }
}

}  // namespace
}  // namespace beamcal
