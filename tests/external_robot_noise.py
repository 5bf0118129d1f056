#!/usr/bin/env python3
"""Robot-noise sessions made outside beamcal's code, estimated by the program (issue 17).

A second implementation of the located-TCP measurement model with a noisy
robot, written from FORMAT.md ("Frames and conventions", "Session file") and
docs/FORMAT_NOTES.md (the `robot` field, `estimate --estimate-robot-noise`,
`notes.noise_components`) alone, sharing nothing with sim/ or residuals/: its
own rotations (Rodrigues, quaternions by Shepperd's method), its own random
cells (a tilted sensor anywhere in front of the robot, one tool 150-400 mm
long in a random direction of {F}, 12-30 flange poses whose TCP lies inside
the measuring volume, the tool turned up to 30 deg about the TCP between
poses). The logged flange pose is the commanded one; the robot reaches
`(Exp(dtheta) R_F, p_F + dp)`, dtheta and dp N(0, 0.005 deg) and N(0, 0.02 mm)
per axis of {B}; each located TCP has N(0, 0.01 mm) per axis on top, and the
session declares sigma_tcp 0.01.

Checks (N noisy sessions each):
1. `robot` declared: every session answered, the mean tool NEES and the
   mean sensor position NEES within 4 standard errors of 3.
2. `robot` left out: every session refused with exit 4 and a message that
   names the implied noise and the `robot` field; an answered one is counted
   (and its NEES printed) and is a failure (issue 17: never an overconfident
   answer).
3. `robot` left out, `--estimate-robot-noise`: every session answered; the
   mean estimated sigma_p^2 and sigma_rot^2 within 4 standard errors of the
   truth (standard errors from the reported 1-sigmas); the tool NEES printed
   (a little above 3 is expected, the noise being estimated) and held below a
   loose bound.
4. an exact robot (no robot noise in the data), `robot` declared 0 and left
   out: every session answered, the mean tool NEES within 4 standard errors
   of 3.

Usage: external_robot_noise.py --beamcal=PATH [--sessions=N] [--seed=S] [--keep=DIR]
Exit 0 when every check holds, 1 otherwise (each failure named).
"""
import argparse
import json
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile

sys.dont_write_bytecode = True

SIGMA_TCP = 0.01  # mm, per axis of {S}, declared
ROBOT_P = 0.02  # mm, per axis of {B}
ROBOT_DEG = 0.005  # deg, per axis of {B}
TOOL = "probe"

# --- small vector algebra (3-vectors as tuples) -----------------------------


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def mul(k, a):
    return (k * a[0], k * a[1], k * a[2])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    return math.sqrt(dot(a, a))


def unit(a):
    return mul(1.0 / norm(a), a)


# Rotations as 3x3 row-major tuples of rows.


def mat_vec(m, v):
    return (dot(m[0], v), dot(m[1], v), dot(m[2], v))


def transpose(m):
    return tuple(tuple(m[j][i] for j in range(3)) for i in range(3))


def mat_mul(a, b):
    cols = transpose(b)
    return tuple(tuple(dot(a[i], cols[j]) for j in range(3)) for i in range(3))


def axis_angle(axis, angle):
    """Rodrigues' rotation about a unit axis."""
    x, y, z = unit(axis)
    c, s, t = math.cos(angle), math.sin(angle), 1.0 - math.cos(angle)
    return ((t * x * x + c, t * x * y - s * z, t * x * z + s * y),
            (t * x * y + s * z, t * y * y + c, t * y * z - s * x),
            (t * x * z - s * y, t * y * z + s * x, t * z * z + c))


def exp_so3(w):
    """Exp of a rotation vector (radians)."""
    angle = norm(w)
    if angle < 1e-300:
        return ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    return axis_angle(w, angle)


def log_so3(m):
    """The rotation vector (radians) of a rotation well away from a half turn."""
    c = max(-1.0, min(1.0, (m[0][0] + m[1][1] + m[2][2] - 1.0) / 2.0))
    angle = math.acos(c)
    v = (m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1])
    k = 0.5 if angle < 1e-8 else angle / (2.0 * math.sin(angle))
    return mul(k, v)


def rotation_between(a, b):
    """A rotation taking unit a to unit b."""
    a, b = unit(a), unit(b)
    axis = cross(a, b)
    if norm(axis) < 1e-12:
        if dot(a, b) > 0:
            return exp_so3((0.0, 0.0, 0.0))
        other = (1, 0, 0) if abs(a[0]) < 0.9 else (0, 1, 0)
        return axis_angle(cross(a, other), math.pi)
    return axis_angle(axis, math.atan2(norm(axis), dot(a, b)))


def quaternion_wxyz(m):
    """The unit quaternion (w first) of a rotation matrix (Shepperd's method)."""
    trace = m[0][0] + m[1][1] + m[2][2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s)
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        q = ((m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s)
    elif m[1][1] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        q = ((m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        q = ((m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s)
    q = [c / math.sqrt(sum(x * x for x in q)) for c in q]
    return q if q[0] >= 0 else [-c for c in q]


def rotation_of_quaternion(q):
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def gauss3(rng, sigma):
    return (rng.gauss(0.0, sigma), rng.gauss(0.0, sigma), rng.gauss(0.0, sigma))


def random_direction(rng):
    while True:
        v = gauss3(rng, 1.0)
        if norm(v) > 1e-6:
            return unit(v)


# --- the cell ------------------------------------------------------------------


def random_cell(rng):
    """A sensor pose in {B}, a tool offset, and the commanded flange poses."""
    tilt = axis_angle(random_direction(rng), math.radians(rng.uniform(0.0, 25.0)))
    yaw = axis_angle((0.0, 0.0, 1.0), math.radians(rng.uniform(-180.0, 180.0)))
    r_s = mat_mul(tilt, yaw)
    p_s = (rng.uniform(450.0, 900.0), rng.uniform(-400.0, 400.0), rng.uniform(0.0, 400.0))
    t = mul(rng.uniform(150.0, 400.0), random_direction(rng))
    # Nominal orientation: the tool points down the sensor's -z, the shank above it.
    r_0 = rotation_between(unit(t), mul(-1.0, (r_s[0][2], r_s[1][2], r_s[2][2])))
    r_0 = mat_mul(axis_angle(mat_vec(r_0, unit(t)), rng.uniform(-math.pi, math.pi)), r_0)
    poses = []
    for _ in range(rng.randint(12, 30)):
        # The TCP somewhere in the measuring volume (|x|, |y| <= 40, z 20-130 mm of {S}).
        tcp_s = (rng.uniform(-40.0, 40.0), rng.uniform(-40.0, 40.0), rng.uniform(20.0, 130.0))
        tcp_b = add(mat_vec(r_s, tcp_s), p_s)
        # Turned up to 30 deg about the TCP.
        r_f = mat_mul(axis_angle(random_direction(rng), math.radians(rng.uniform(0.0, 30.0))), r_0)
        poses.append((r_f, sub(tcp_b, mat_vec(r_f, t))))
    return {"r_s": r_s, "p_s": p_s, "t": t, "poses": poses}


def located_tcps(cell, rng, robot_p, robot_deg):
    """tcp_S of each pose, the robot reaching it to (robot_p mm, robot_deg deg) per axis."""
    r_s_t = transpose(cell["r_s"])
    out = []
    for r_f, p_f in cell["poses"]:
        r_reached = mat_mul(exp_so3(gauss3(rng, math.radians(robot_deg))), r_f)
        p_reached = add(p_f, gauss3(rng, robot_p))
        tcp = mat_vec(r_s_t, sub(add(mat_vec(r_reached, cell["t"]), p_reached), cell["p_s"]))
        out.append(add(tcp, gauss3(rng, SIGMA_TCP)))
    return out


def session_json(cell, tcps, robot):
    observations = []
    for k, ((r_f, p_f), tcp) in enumerate(zip(cell["poses"], tcps)):
        observations.append({"id": "p%02d" % k, "tool": TOOL, "stage": "external",
                             "flange": {"p": list(p_f), "q_wxyz": quaternion_wxyz(r_f)},
                             "tcp_S": list(tcp)})
    session = {
        "format": "beamcal-session",
        "version": 1,
        "sensor": {
            "beams_deg": [45.0, 135.0],
            "sensing_diameter": 210.0,
            "travel": {"x": [-52.5, 52.5], "y": [-52.5, 52.5], "z": [0.0, 150.0],
                       "theta_deg": [-360.0, 360.0]},
            "sigma_tcp": SIGMA_TCP,
        },
        "tools": {TOOL: {"radius": 1.0}},
        "observations": observations,
        # As the simulator writes it, so that results carry truth_error for a reader.
        "truth": {"sensor": {"p": list(cell["p_s"]), "q_wxyz": quaternion_wxyz(cell["r_s"])},
                  "tools": {TOOL: list(cell["t"])}},
    }
    if robot is not None:
        session["robot"] = {"sigma_p": robot[0], "sigma_rot_deg": robot[1]}
    return session


# --- the checks ----------------------------------------------------------------


def estimate(beamcal, session_path, result_path, extra=()):
    """(result or None, exit code, stderr)."""
    if os.path.exists(result_path):
        os.remove(result_path)
    run = subprocess.run([beamcal, "estimate", "--session=" + session_path, "--threads=1",
                          "--out=" + result_path] + list(extra), capture_output=True, text=True)
    if run.returncode != 0:
        return None, run.returncode, run.stderr.strip()
    with open(result_path) as f:
        return json.load(f), 0, run.stderr.strip()


def block(result, names):
    order = result["covariance"]["order"]
    index = [order.index(n) for n in names]
    matrix = result["covariance"]["matrix"]
    return [[matrix[i][j] for j in index] for i in index]


def mahalanobis(error, covariance):
    """error^T C^-1 error for a 3x3 C (Cramer's rule)."""
    c = covariance
    det = (c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1]) -
           c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0]) +
           c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]))
    inverse = [[(c[(j + 1) % 3][(i + 1) % 3] * c[(j + 2) % 3][(i + 2) % 3] -
                 c[(j + 1) % 3][(i + 2) % 3] * c[(j + 2) % 3][(i + 1) % 3]) / det
                for j in range(3)] for i in range(3)]
    return sum(error[i] * inverse[i][j] * error[j] for i in range(3) for j in range(3))


def nees(result, cell):
    """Tool, sensor position and sensor rotation NEES (3 dof each)."""
    dt = sub(tuple(result["tools"][TOOL]["offset"]), cell["t"])
    dp = sub(tuple(result["sensor"]["p"]), cell["p_s"])
    # FORMAT.md: R_S^B = Exp(dtheta) R_hat, dtheta in {B}.
    r_hat = rotation_of_quaternion(result["sensor"]["q_wxyz"])
    dr = log_so3(mat_mul(cell["r_s"], transpose(r_hat)))
    return (mahalanobis(dt, block(result, [TOOL + ".x", TOOL + ".y", TOOL + ".z"])),
            mahalanobis(dp, block(result, ["p_x", "p_y", "p_z"])),
            mahalanobis(dr, block(result, ["rot_x", "rot_y", "rot_z"])))


def nees_check(label, values, count, failures, assert_rotation=True):
    """Mean NEES of 3 dof over the answered sessions: chi-square(3) has variance 6,
    so the mean of n has standard error sqrt(6 / n); allowed 4 of them either way."""
    names = ("tool", "sensor position", "sensor rotation")
    for k, name in enumerate(names):
        v = [x[k] for x in values]
        if not v:
            failures.append("%s: no session answered" % label)
            return
        mean = sum(v) / len(v)
        allowed = 4.0 * math.sqrt(6.0 / len(v))
        print("%s: %d/%d answered, mean %s NEES %.3f (3 +- %.2f allowed; max %.2f)" %
              (label, len(v), count, name, mean, allowed, max(v)))
        if k == 2 and not assert_rotation:
            continue
        if not abs(mean - 3.0) <= allowed:
            failures.append("%s: mean %s NEES %.3f not within %.2f of 3" %
                            (label, name, mean, allowed))


NUMBER = r"([0-9.]+(?:[eE][-+]?[0-9]+)?)"


def parse_components(result):
    """(sigma_p, its 1-sigma, sigma_rot_deg, its 1-sigma) from the result, or None.

    FORMAT_NOTES.md: notes.noise_components gives each source with its 1-sigma.
    Read from its text: 'robot.sigma_p X +- Y mm; robot.sigma_rot_deg X +- Y deg'."""
    text = result.get("notes", {}).get("noise_components", "")
    found = {}
    for key, unit_name in (("sigma_p", "mm"), ("sigma_rot", "deg")):
        m = re.search(r"robot\." + key + r"[a-z_]*\s+" + NUMBER + r"\s*(?:\+-|\+/-|±)\s*" +
                      NUMBER + r"\s*" + unit_name, text)
        if m:
            found[key] = (float(m.group(1)), float(m.group(2)))
            continue
        # A source the data put at its floor (the smallest plausible value,
        # taken as 0): 'at its floor F (... at most X deg at 2 sigma)'.
        m = re.search(r"robot\." + key + r"[a-z_]*\s+at (?:its floor \S+|0\b)[^)]*?at most\s+" +
                      NUMBER + r"\s*" + unit_name + r" at 2 sigma", text)
        if m:
            found[key] = (0.0, -float(m.group(1)))  # negative: the 2-sigma bound, see below
    if len(found) != 2:
        return None, text
    return (found["sigma_p"][0], found["sigma_p"][1], found["sigma_rot"][0],
            found["sigma_rot"][1]), text


def variance_and_sigma(value, reported):
    """sigma^2 and its 1-sigma from a reported (sigma, 1-sigma of sigma).

    First order, d(sigma^2) = 2 sigma d sigma. A source held at 0 reports
    instead the 2-sigma upper bound X of sigma (passed negative): sigma^2 <= X^2
    at 2 sigma, so its 1-sigma is X^2 / 2, and its value 0."""
    if reported < 0:
        return 0.0, reported * reported / 2.0
    return value * value, 2.0 * value * reported


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beamcal", required=True)
    parser.add_argument("--sessions", type=int, default=40)
    parser.add_argument("--seed", type=int, default=17)
    parser.add_argument("--keep", default="")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    folder = args.keep or tempfile.mkdtemp(prefix="external_robot_noise_")
    os.makedirs(folder, exist_ok=True)
    n = args.sessions
    failures = []
    declared, refused, answered_blind, estimated, exact_zero, exact_absent = [], [], [], [], [], []
    components = []
    for k in range(n):
        cell = random_cell(rng)
        noisy = located_tcps(cell, rng, ROBOT_P, ROBOT_DEG)
        exact = located_tcps(cell, rng, 0.0, 0.0)
        base = os.path.join(folder, "s%02d" % k)
        label = "session %d (%d poses, |t| %.0f mm)" % (k, len(cell["poses"]), norm(cell["t"]))
        runs = (("declared", noisy, (ROBOT_P, ROBOT_DEG), ()),
                ("blind", noisy, None, ()),
                ("estimated", noisy, None, ("--estimate-robot-noise",)),
                ("exact0", exact, (0.0, 0.0), ()),
                ("exact", exact, None, ()))
        for name, tcps, robot, extra in runs:
            path = "%s_%s.json" % (base, name)
            if name != "estimated":  # 'estimated' reads the 'blind' session.
                with open(path, "w") as f:
                    json.dump(session_json(cell, tcps, robot), f)
            else:
                path = "%s_blind.json" % base
            result, code, err = estimate(args.beamcal, path, "%s_%s.result.json" % (base, name),
                                         extra)
            if name == "blind":
                if result is None:
                    # The field as one writes it, and the noise with its unit.
                    names_robot = '"robot"' in err
                    names_noise = re.search(r"noise[^0-9]*" + NUMBER + r"\s*mm", err) is not None
                    refused.append(k)
                    if len(refused) == 1:
                        print("first refusal without robot (exit %d): %s" % (code, err[:300]))
                    if code != 4 or not names_robot or not names_noise:
                        failures.append("%s, robot left out: exit %d, message does not name %s: %s"
                                        % (label, code, "the implied noise and the robot field"
                                           if code == 4 else "(expected exit 4)", err[-400:]))
                else:
                    answered_blind.append(nees(result, cell))
                    failures.append("%s, robot left out: answered (tool NEES %.1f; %d of %d "
                                    "observations outliers, inlier residual rms %.4f mm; %s)" %
                                    (label, answered_blind[-1][0],
                                     len(result["residuals"]["outliers"]), len(tcps),
                                     result["residuals"]["rms"], path))
                continue
            if result is None:
                failures.append("%s, %s: exit %d: %s" % (label, name, code, err[-400:]))
                continue
            values = nees(result, cell)
            {"declared": declared, "estimated": estimated, "exact0": exact_zero,
             "exact": exact_absent}[name].append(values)
            if name == "estimated":
                parsed, text = parse_components(result)
                if parsed is None:
                    failures.append("%s: notes.noise_components unreadable: %r" % (label, text))
                else:
                    components.append(parsed)
        if k == 0 and os.path.exists(base + "_estimated.result.json"):
            with open(base + "_estimated.result.json") as f:
                print("session 0, notes.noise_components: %s" %
                      json.load(f).get("notes", {}).get("noise_components"))

    print("check 1, robot declared (0.02 mm, 0.005 deg):")
    nees_check("  declared", declared, n, failures)
    print("check 2, robot left out: %d/%d refused, %d answered%s" % (
        len(refused), n, len(answered_blind),
        "" if not answered_blind else " (mean tool NEES %.2f)" %
        (sum(x[0] for x in answered_blind) / len(answered_blind))))
    print("check 3, robot left out, --estimate-robot-noise:")
    if components:
        m = len(components)
        # Each session reports sigma^2 with a 1-sigma s_i (variance_and_sigma);
        # the mean of m has standard error sqrt(sum s_i^2) / m; allowed 4 of them
        # about the truth.
        for i, (what, truth, unit_name) in enumerate((("sigma_p^2", ROBOT_P, "mm^2"),
                                                      ("sigma_rot^2", ROBOT_DEG, "deg^2"))):
            pairs = [variance_and_sigma(c[2 * i], c[2 * i + 1]) for c in components]
            se = math.sqrt(sum(s * s for _, s in pairs)) / m
            mean = sum(v for v, _ in pairs) / m
            at_zero = sum(1 for c in components if c[2 * i + 1] < 0)
            print("  mean estimated %s over %d: %.4g %s (truth %.4g; allowed +- %.3g, 4 standard "
                  "errors; mean sigma %.4g, %d held at 0)" %
                  (what, m, mean, unit_name, truth ** 2, 4 * se,
                   sum(c[2 * i] for c in components) / m, at_zero))
            if not abs(mean - truth ** 2) <= 4.0 * se:
                failures.append("estimated %s mean %.4g not within %.3g of %.4g" %
                                (what, mean, 4 * se, truth ** 2))
    if estimated:
        v = [x[0] for x in estimated]
        mean = sum(v) / len(v)
        # The noise is estimated, so the NEES sits a little above 3 (the issue
        # expects it); only a gross overconfidence fails: twice 3 plus the
        # 4-standard-error spread of check 1.
        bound = 6.0 + 4.0 * math.sqrt(6.0 / len(v))
        print("  %d/%d answered, mean tool NEES %.3f (reported; must stay below %.2f), mean sensor "
              "position NEES %.3f" % (len(v), n, mean, bound,
                                      sum(x[1] for x in estimated) / len(estimated)))
        if not mean < bound:
            failures.append("--estimate-robot-noise: mean tool NEES %.3f above %.2f" % (mean, bound))
    print("check 4, exact robot (no robot noise in the data):")
    nees_check("  robot declared 0", exact_zero, n, failures)
    nees_check("  robot left out", exact_absent, n, failures)
    for failure in failures:
        print("FAILED: " + failure, file=sys.stderr)
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
