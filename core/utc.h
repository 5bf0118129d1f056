// UTC times as FORMAT.md writes them ("2026-12-16T12:00:00Z"), read strictly.
#ifndef BEAMCAL_CORE_UTC_H_
#define BEAMCAL_CORE_UTC_H_

#include <string>

#include "core/status.h"

namespace beamcal {

// Seconds since 1970-01-01T00:00:00Z of `text`, which must be exactly
// YYYY-MM-DDTHH:MM:SSZ naming a real time (no 2026-02-30, no 24:00:00);
// otherwise InvalidInput beginning with `where`.
StatusOr<double> ParseUtc(const std::string& text, const std::string& where);
// `seconds` since the epoch as YYYY-MM-DDTHH:MM:SSZ (whole seconds, rounded down).
std::string FormatUtc(double seconds);
// The current time as FormatUtc writes it.
std::string UtcNow();

}  // namespace beamcal

#endif  // BEAMCAL_CORE_UTC_H_
