#include "cli/flags.h"

#include "core/text.h"

DEFINE_string(session, "", "Session file.");
DEFINE_string(out, "",
              "Output file, '-' for standard output. Written atomically (never half), "
              "through a symbolic link to its target, never over anything but a regular file; "
              "nothing is written unless the command succeeds.");
DEFINE_string(
    method, "joint",
    "joint | joint-edges | closed-form | closed-form-hyper | linear | classic (fixed-beam "
    "units).");
DEFINE_string(loss, "huber",
              "Robust loss used to find outliers: none | huber | cauchy. The final "
              "estimate is plain least squares on the inliers.");
DEFINE_bool(allow_partial, false,
            "Estimate what the data determine and list the rest under "
            "observability.unobservable (with null sigma) instead of exit 3.");
DEFINE_bool(estimate_radius, false,
            "Estimate each tool's ball radius from the edges (joint-edges).");
DEFINE_bool(estimate_robot_noise, false,
            "Estimate the robot's pose noise (robot.sigma_p, robot.sigma_rot_deg) from the "
            "residuals, one variance component per source, where the session does not declare it "
            "(joint or joint-edges); the sensor's sigma too where the session gives none. The "
            "result's notes.noise_components gives each with its 1-sigma.");
DEFINE_bool(estimate_latency, false,
            "Estimate the signal latency of a fixed-beam unit's latched edges (needs their "
            "flange_velocity; joint or joint-edges), starting from sensor.latency_ms; the result "
            "gives sensor_latency_ms and sensor_latency_sigma_ms.");
DEFINE_int32(threads, 0, "Worker threads for several sessions or trials (0: all cores).");
DEFINE_string(scenario, "paper", "paper | random (bench: a list of names, see bench --help).");
DEFINE_string(plan, "paper", "paper | minimal | check (the shortest check against --calibration).");
DEFINE_uint64(seed, 1, "Seed of the random generator.");
DEFINE_double(sigma_edge, 0.01, "1-sigma of one edge position, mm (0: noise-free).");
DEFINE_double(target_mm, 0.02,
              "Target 1-sigma precision of the tool offset for --plan=minimal, mm.");
DEFINE_double(sensor_rot_sigma_deg, 0.0,
              "Fixed-beam --plan=minimal: plan until the sensor rotation's 1-sigma is at most "
              "this too, deg (0: no sensor target).");
DEFINE_double(sensor_p_sigma_mm, 0.0,
              "Fixed-beam --plan=minimal: plan until the sensor position's 1-sigma per axis of "
              "{B} is at most this too, mm (0: no sensor target).");
DEFINE_int32(trials, 100, "Monte Carlo trials per scenario.");
DEFINE_bool(plots, true, "Draw PNG plots with gnuplot (bench).");
DEFINE_bool(two_way, false,
            "Scan each way twice (forward and back), so that beam latency cancels.");
DEFINE_double(spurious, 0.0,
              "Probability that a linear scan holds a spurious interruption (a droplet).");
DEFINE_double(beam_width, 0.0,
              "Width of the simulated beams, mm: blocked within radius + width / 2.");
DEFINE_double(robot_mm, 0.0,
              "Robot repeatability, mm per axis of {B}: the simulated robot reaches each pose "
              "to it, and the session declares it (its `robot` field).");
DEFINE_double(robot_deg, 0.0, "Robot rotation repeatability, deg per axis of {B} (as --robot-mm).");
DEFINE_double(latency_ms, 0.0, "Beam signal delay, ms: edges are reported speed x delay late.");
DEFINE_string(device, "actuated",
              "actuated (the paper's sensor with four axes) | fixed-beam (a fork of fixed "
              "through-beams, the robot passing the tool through them; simulate).");
DEFINE_double(speed_mm_s, 100.0, "Pass speed of the robot through a fixed-beam unit, mm/s.");
DEFINE_double(jitter_ms, 0.0, "1-sigma timing jitter of each latch of a fixed-beam unit, ms.");
DEFINE_double(path_mm, 0.0,
              "1-sigma path noise (repeatability) of each latched flange position of a "
              "fixed-beam unit, mm per axis of {B}.");
DEFINE_int32(fork_beams, 2, "Beams of the simulated fixed-beam fork (2-8).");
DEFINE_double(fork_angle_deg, 90.0,
              "Angle between successive beams of the fork, deg (in (0, 180)).");
DEFINE_double(fork_gap_mm, 0.0,
              "Height between successive beams of the fork, mm (0: all in one plane).");
DEFINE_string(result, "", "Result file (beamcal-result) to export.");
DEFINE_string(to, "json", "kuka | abb | fanuc | yaskawa | ur | json.");
DEFINE_string(tool, "", "Tool to export (default: the result's first tool).");
DEFINE_int32(slot, 1, "Tool / base / user frame number the controller text writes (1-999).");
DEFINE_string(calibration, "",
              "Stored calibration (beamcal-result) a check compares against, or a check plan "
              "is made for (plan, simulate and run with --plan=check).");
DEFINE_double(tolerance_mm, 0.0,
              "A tool whose shift norm exceeds this is out of tolerance, mm (check; required).");
DEFINE_double(alpha, 0.01, "Significance level of the check's tests (and of history's trend).");
DEFINE_string(update, "",
              "Write the calibration with the tools' new offsets here (the sensor as stored "
              "unless it moved), atomically.");
DEFINE_string(tool_shift, "0,0,0",
              "simulate --plan=check, sim-driver: the tool's shift DX,DY,DZ in {F}, mm (a "
              "crash).");
DEFINE_string(sensor_shift, "0,0,0",
              "simulate --plan=check, sim-driver: the sensor's shift DX,DY,DZ in {B}, mm.");
DEFINE_string(reports, "", "Folder of one cell's calibrations and check reports (history).");

namespace beamcal::cli {

bool FlagGiven(const char* name) {
  gflags::CommandLineFlagInfo info;
  return gflags::GetCommandLineFlagInfo(name, &info) && !info.is_default;
}

Status RefuseGiven(std::initializer_list<const char*> names, const std::string& why) {
  for (const char* name : names) {
    if (!FlagGiven(name)) continue;
    std::string flag = name;
    for (char& c : flag)
      if (c == '_') c = '-';
    return Status::InvalidInput("--" + flag + " " + why);
  }
  return Status::Ok();
}

Status InRange(const char* flag, double v, double min, double max, const char* unit,
               bool open_min) {
  if ((open_min ? v > min : v >= min) && v <= max) return Status::Ok();
  return Status::InvalidInput(std::string(flag) + ": " + FormatNumber("%g", v) + " is not in " +
                              (open_min ? "(" : "[") + FormatNumber("%g", min) + ", " +
                              FormatNumber("%g", max) + "] " + unit);
}

StatusOr<RobotNoise> RobotNoiseFromFlags() {
  const auto check = [](const char* flag, double v, double min, double max, const char* unit) {
    if (v == 0.0 || (v >= min && v <= max)) return Status::Ok();
    return Status::InvalidInput(std::string(flag) + ": " + FormatNumber("%g", v) +
                                " is not 0 or in [" + FormatNumber("%g", min) + ", " +
                                FormatNumber("%g", max) + "] " + unit);
  };
  BEAMCAL_RETURN_IF_ERROR(
      check("--robot-mm", FLAGS_robot_mm, RobotNoise::kMinSigmaMm, RobotNoise::kMaxSigmaMm, "mm"));
  BEAMCAL_RETURN_IF_ERROR(check("--robot-deg", FLAGS_robot_deg, RobotNoise::kMinSigmaDeg,
                                RobotNoise::kMaxSigmaDeg, "deg"));
  return RobotNoise{FLAGS_robot_mm, FLAGS_robot_deg};
}

Status CheckPassSpeed() {
  return InRange("--speed-mm-s", FLAGS_speed_mm_s, 0.0, 2000.0, "mm/s", true);
}

}  // namespace beamcal::cli
