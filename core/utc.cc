#include "core/utc.h"

#include <cctype>
#include <cmath>
#include <ctime>

namespace beamcal {
namespace {

constexpr char kPattern[] = "dddd-dd-ddTdd:dd:ddZ";

// The digits of text[begin, begin + count) as a number (all are digits).
int Digits(const std::string& text, int begin, int count) {
  int v = 0;
  for (int i = begin; i < begin + count; ++i) v = 10 * v + (text[i] - '0');
  return v;
}

}  // namespace

StatusOr<double> ParseUtc(const std::string& text, const std::string& where) {
  const Status bad = Status::InvalidInput(where + ": \"" + text +
                                          "\" is not a UTC time like 2026-12-16T12:00:00Z");
  // The shape first, character by character: sscanf would take signs,
  // spaces and short fields.
  if (text.size() != sizeof(kPattern) - 1) return bad;
  for (size_t i = 0; i < text.size(); ++i) {
    const bool digit = std::isdigit(static_cast<unsigned char>(text[i])) != 0;
    if (kPattern[i] == 'd' ? !digit : text[i] != kPattern[i]) return bad;
  }
  std::tm t{};
  t.tm_year = Digits(text, 0, 4) - 1900;
  t.tm_mon = Digits(text, 5, 2) - 1;
  t.tm_mday = Digits(text, 8, 2);
  t.tm_hour = Digits(text, 11, 2);
  t.tm_min = Digits(text, 14, 2);
  t.tm_sec = Digits(text, 17, 2);
  // timegm normalizes out-of-range fields (month 13, February 30): a time
  // that does not format back to itself was not a real one.
  const double seconds = static_cast<double>(timegm(&t));
  if (FormatUtc(seconds) != text) return bad;
  return seconds;
}

std::string FormatUtc(double seconds) {
  const std::time_t s = static_cast<std::time_t>(std::floor(seconds));
  std::tm utc{};
  gmtime_r(&s, &utc);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buffer;
}

std::string UtcNow() { return FormatUtc(static_cast<double>(std::time(nullptr))); }

}  // namespace beamcal
