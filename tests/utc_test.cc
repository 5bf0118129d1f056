#include "core/utc.h"

#include "gtest/gtest.h"

namespace beamcal {
namespace {

TEST(UtcTest, ParsesHandComputedTimes) {
  EXPECT_EQ(*ParseUtc("1970-01-01T00:00:00Z", "t"), 0.0);
  // 2000-01-01 is 946684800 s (10957 days); March 1st is 31 + 29 days later.
  EXPECT_EQ(*ParseUtc("2000-01-01T00:00:00Z", "t"), 946684800.0);
  EXPECT_EQ(*ParseUtc("2000-03-01T00:00:00Z", "t"), 946684800.0 + 60 * 86400.0);
  EXPECT_EQ(*ParseUtc("2000-03-01T01:02:03Z", "t"), 946684800.0 + 60 * 86400.0 + 3723.0);
}

TEST(UtcTest, FormatIsTheInverseOfParse) {
  for (const char* text : {"2026-12-16T12:00:00Z", "2024-02-29T23:59:59Z", "1999-12-31T23:59:59Z"})
    EXPECT_EQ(FormatUtc(*ParseUtc(text, "t")), text);
  EXPECT_EQ(FormatUtc(0.75), "1970-01-01T00:00:00Z");
  EXPECT_EQ(FormatUtc(-0.5), "1969-12-31T23:59:59Z");
}

TEST(UtcTest, RefusesWhatIsNotARealTimeInTheFormat) {
  for (const char* text :
       {"", "2026-12-16", "2026-12-16T12:00:00", "2026-12-16 12:00:00Z", "2026-12-16T12:00:00+01",
        "2026-13-01T00:00:00Z", "2026-02-29T00:00:00Z", "2026-04-31T00:00:00Z",
        "2026-12-16T24:00:00Z", "2026-12-16T12:60:00Z", "2026-12-16T12:00:61Z",
        "-026-12-16T12:00:00Z", "2026-+2-16T12:00:00Z", "2026-12-16T 2:00:00Z",
        "2026-12-16T12:00:00Zx", "2026-00-16T12:00:00Z", "2026-12-00T12:00:00Z"}) {
    const StatusOr<double> t = ParseUtc(text, "report.json: created_utc");
    ASSERT_FALSE(t.ok()) << text;
    EXPECT_EQ(t.status().code(), StatusCode::kInvalidInput);
    EXPECT_EQ(t.status().message().rfind("report.json: created_utc: \"", 0), 0u)
        << t.status().message();
  }
}

}  // namespace
}  // namespace beamcal
