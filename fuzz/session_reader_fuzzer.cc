// Fuzzes the session reader: any bytes must give a session or a clean
// InvalidInput, never a crash; and whatever is accepted must survive a
// write -> read round trip.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/session_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const beamcal::StatusOr<beamcal::Session> session = beamcal::ParseSession(text, "fuzz.json");
  if (!session.ok()) {
    if (session.status().code() != beamcal::StatusCode::kInvalidInput) std::abort();
    if (session.status().message().rfind("fuzz.json", 0) != 0) std::abort();
    return 0;
  }
  const beamcal::StatusOr<std::string> written = beamcal::SessionToJson(*session);
  if (!written.ok()) std::abort();  // The reader accepts only finite numbers.
  const beamcal::StatusOr<beamcal::Session> again = beamcal::ParseSession(*written, "again.json");
  if (!again.ok() || again->observations.size() != session->observations.size()) std::abort();
  return 0;
}
