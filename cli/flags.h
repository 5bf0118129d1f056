// The flags of every beamcal command, defined once (cli/flags.cc).
#ifndef BEAMCAL_CLI_FLAGS_H_
#define BEAMCAL_CLI_FLAGS_H_

#include <initializer_list>
#include <string>

#include "core/session.h"
#include "core/status.h"
#include "gflags/gflags.h"

DECLARE_string(session);
DECLARE_string(out);
DECLARE_string(method);
DECLARE_string(loss);
DECLARE_bool(allow_partial);
DECLARE_bool(estimate_radius);
DECLARE_bool(estimate_latency);
DECLARE_bool(estimate_robot_noise);
DECLARE_int32(threads);
DECLARE_string(scenario);
DECLARE_string(plan);
DECLARE_uint64(seed);
DECLARE_double(robot_mm);
DECLARE_double(robot_deg);
DECLARE_double(sigma_edge);
DECLARE_double(target_mm);
DECLARE_double(sensor_rot_sigma_deg);
DECLARE_double(sensor_p_sigma_mm);
DECLARE_int32(trials);
DECLARE_bool(plots);
DECLARE_bool(two_way);
DECLARE_double(spurious);
DECLARE_double(latency_ms);
DECLARE_double(beam_width);
DECLARE_string(device);
DECLARE_double(speed_mm_s);
DECLARE_double(jitter_ms);
DECLARE_double(path_mm);
DECLARE_int32(fork_beams);
DECLARE_double(fork_angle_deg);
DECLARE_double(fork_gap_mm);
DECLARE_string(result);
DECLARE_string(to);
DECLARE_string(tool);
DECLARE_int32(slot);
DECLARE_string(calibration);
DECLARE_double(tolerance_mm);
DECLARE_double(alpha);
DECLARE_string(update);
DECLARE_string(tool_shift);
DECLARE_string(sensor_shift);
DECLARE_string(reports);

namespace beamcal::cli {

// Whether the command line gave flag `name` (gflags' spelling, with '_').
bool FlagGiven(const char* name);

// InvalidInput naming the first of `names` the command line gave, as
// "--name" (with '-') followed by `why`; Ok when it gave none.
Status RefuseGiven(std::initializer_list<const char*> names, const std::string& why);

// InvalidInput "--flag: v is not in [min, max] unit" unless min <= v <= max
// ((min, max] with open_min).
Status InRange(const char* flag, double v, double min, double max, const char* unit,
               bool open_min = false);

// --speed-mm-s, the pass speed of a fixed-beam unit: (0, 2000] mm/s.
// --robot-mm and --robot-deg: each 0 or what a session may declare
// (RobotNoise's plausible limits), exit 2 naming the flag otherwise.
StatusOr<RobotNoise> RobotNoiseFromFlags();

Status CheckPassSpeed();

}  // namespace beamcal::cli

#endif  // BEAMCAL_CLI_FLAGS_H_
