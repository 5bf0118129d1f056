#!/usr/bin/env python3
"""Fixed-beam sessions made outside beamcal's code, estimated by the program.

A second implementation of the physics of a fixed-beam TCP unit, written
from FORMAT.md alone ("Fixed-beam sensors") and sharing nothing with sim/ or
residuals/: its own rotations, its own line-to-segment distance, its own
root finding along a pass (a fine scan and bisection, where the simulator
uses golden section). Its cells are not the simulator's either: beams that do
not meet (offset and tilted out of the plane), 2-4 of them, a pattern of its
own (passes along random directions, several speeds, some one-way, vertical
moves for the tip), a latency and per-latch noise along the path.

For each session `beamcal estimate --estimate-latency` must answer, and:
- noise-free sessions: the tool offset, the sensor position and the latency
  recovered to 1e-6 (mm, ms);
- noisy sessions: the tool's NEES (|dt|^2 in the metric of its reported 3x3
  covariance), averaged over the sessions, within the chi-square spread of
  3 dof: for N sessions the mean has standard deviation sqrt(2 * 3 / N), and
  it must lie within 4 of them of 3; the same for the sensor position (for
  two beams the nearer of the two positions a half turn about the beams'
  common perpendicular leaves indistinguishable).

Usage: external_fixed_beam.py --beamcal=PATH [--sessions=N] [--seed=S] [--keep=DIR]
Exit 0 when every check holds, 1 otherwise (each failure named).
"""
import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile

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


def mat_mul(a, b):
    cols = [(b[0][j], b[1][j], b[2][j]) for j in range(3)]
    return tuple(tuple(dot(a[i], cols[j]) for j in range(3)) for i in range(3))


def axis_angle(axis, angle):
    """Rodrigues' rotation about a unit axis."""
    x, y, z = unit(axis)
    c, s, t = math.cos(angle), math.sin(angle), 1.0 - math.cos(angle)
    return ((t * x * x + c, t * x * y - s * z, t * x * z + s * y),
            (t * x * y + s * z, t * y * y + c, t * y * z - s * x),
            (t * x * z - s * y, t * y * z + s * x, t * z * z + c))


def rotation_between(a, b):
    """A rotation taking unit a to unit b."""
    a, b = unit(a), unit(b)
    axis = cross(a, b)
    if norm(axis) < 1e-12:
        if dot(a, b) > 0:
            return axis_angle((0, 0, 1), 0.0)
        other = (1, 0, 0) if abs(a[0]) < 0.9 else (0, 1, 0)
        return axis_angle(cross(a, other), math.pi)
    return axis_angle(axis, math.atan2(norm(axis), dot(a, b)))


def quaternion_wxyz(m):
    """The unit quaternion of a rotation matrix (Shepperd's method)."""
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
    return list(q) if q[0] >= 0 else [-c for c in q]


# --- the cell ----------------------------------------------------------------


def line_to_segment(point, direction, a, b):
    """Distance from the line point + s direction (unit) to the segment ab."""
    # Minimise |point + s d - (a + u (b - a))| over s free and u in [0, 1]:
    # for a given u the best s is the projection, so the squared distance
    # is a convex quadratic in u; clamp its minimiser to [0, 1].
    e = sub(b, a)

    def off(u):
        w = sub(add(a, mul(u, e)), point)
        return sub(w, mul(dot(w, direction), direction))

    e_perp = sub(e, mul(dot(e, direction), direction))
    w0 = off(0.0)
    denominator = dot(e_perp, e_perp)
    u = 0.0 if denominator < 1e-18 else min(1.0, max(0.0, -dot(w0, e_perp) / denominator))
    return norm(off(u))


def random_cell(rng, sigma_edge):
    beams = []
    for k in range(rng.choice([2, 2, 3, 4])):
        azimuth = k * math.radians(rng.uniform(40, 100)) + rng.uniform(-0.1, 0.1)
        tilt = math.radians(rng.uniform(-8, 8))
        direction = (math.cos(azimuth) * math.cos(tilt), math.sin(azimuth) * math.cos(tilt),
                     math.sin(tilt))
        point = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-4, 4))
        beams.append((point, direction))
    yaw = rng.uniform(-math.pi, math.pi)
    tilt_axis = (math.cos(rng.uniform(0, 2 * math.pi)), math.sin(rng.uniform(0, 2 * math.pi)), 0)
    base_from_sensor_r = mat_mul(axis_angle(tilt_axis, math.radians(rng.uniform(0, 10))),
                                 axis_angle((0, 0, 1), yaw))
    base_from_sensor_p = (rng.uniform(300, 900), rng.uniform(-600, 600), rng.uniform(0, 500))
    length = rng.uniform(80, 350)
    lean = math.radians(rng.uniform(0, 30))
    heading = rng.uniform(0, 2 * math.pi)
    tcp_in_flange = mul(length, (math.sin(lean) * math.cos(heading),
                                 math.sin(lean) * math.sin(heading), math.cos(lean)))
    return {
        "beams": beams,
        "width": rng.choice([0.0, 0.0, 0.3]),
        "r": base_from_sensor_r,
        "p": base_from_sensor_p,
        "t": tcp_in_flange,
        "radius": rng.uniform(0.5, 4.0),
        "sigma_edge": sigma_edge,
    }


def beam_in_base(cell, k):
    point, direction = cell["beams"][k]
    return add(cell["p"], mat_vec(cell["r"], point)), mat_vec(cell["r"], direction)


def flange_rotation(cell, shank_in_base, spin):
    """A flange rotation whose shank (TCP to flange origin) points along
    shank_in_base, turned by `spin` about it."""
    t = cell["t"]
    r = rotation_between(t, mul(-1.0, shank_in_base))
    return mat_mul(axis_angle(shank_in_base, spin), r)


def transitions(cell, rotation, tcp_from, tcp_to):
    """Every beam transition along the straight TCP path: (s, beam, blocked)."""
    reach = cell["radius"] + 0.5 * cell["width"]
    arm = mat_vec(rotation, cell["t"])  # flange origin = TCP - arm
    found = []
    for k in range(len(cell["beams"])):
        point, direction = beam_in_base(cell, k)

        def gap(s):
            tcp = add(tcp_from, mul(s, sub(tcp_to, tcp_from)))
            return line_to_segment(point, direction, tcp, sub(tcp, arm)) - reach

        # The scan only brackets each transition for the bisection, which
        # finds it to double precision. 400 steps are 0.15 mm on the longest
        # pass: a beam is missed only where the tool grazes it by less (its
        # chord shorter than a step), and then both its edges are.
        steps = 400
        previous = gap(0.0)
        for i in range(1, steps + 1):
            s = i / steps
            g = gap(s)
            if (previous > 0) != (g > 0):
                lo, hi = (i - 1) / steps, s
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    if (gap(mid) > 0) == (previous > 0):
                        lo = mid
                    else:
                        hi = mid
                found.append((0.5 * (lo + hi), k, previous > 0))
            previous = g
    return sorted(found)


def pose_json(rotation, position):
    return {"p": list(position), "q_wxyz": quaternion_wxyz(rotation)}


def closest_points(a, b):
    """The closest points of lines a and b (point, unit direction), and the
    unit common perpendicular (None for parallel lines)."""
    (p, d), (q, e) = a, b
    w, c = sub(p, q), dot(d, e)
    denominator = 1.0 - c * c
    if denominator < 1e-12:
        return p, q, None
    s = (c * dot(e, w) - dot(d, w)) / denominator
    t = (dot(e, w) - c * dot(d, w)) / denominator
    return add(p, mul(s, d)), add(q, mul(t, e)), unit(cross(d, e))


def fork_centre(cell):
    """Where beams 0 and 1 come closest, in {B}: what a user aims the tip
    search at."""
    x, y, _ = closest_points(beam_in_base(cell, 0), beam_in_base(cell, 1))
    return mul(0.5, add(x, y))


def half_turn_twin(cell):
    """The sensor pose the data of a two-beam fork cannot tell from the
    true one: the half turn about the beams' common perpendicular maps each
    beam line onto itself. (R', p') = (R Rpi, p + R (m - Rpi m)), m the
    midpoint of the closest approach in {S}."""
    x, y, axis = closest_points(cell["beams"][0], cell["beams"][1])
    m = mul(0.5, add(x, y))
    turn = axis_angle(axis, math.pi)
    return mat_mul(cell["r"], turn), add(cell["p"], mat_vec(cell["r"], sub(m, mat_vec(turn, m))))


def crossing_direction(cell, rng):
    """A random horizontal direction of {B} at 25 deg or more from every
    beam: a pass must cross the beams, not run along one."""
    while True:
        angle = rng.uniform(0, 2 * math.pi)
        across = (math.cos(angle), math.sin(angle), 0.0)
        if all(abs(dot(across, unit((d[0], d[1], 0.0)))) < math.cos(math.radians(25))
               for _, d in (beam_in_base(cell, k) for k in range(len(cell["beams"])))):
            return across


def latched_edges(cell, rotation, a, b, speed, latency_ms, rng, noisy):
    """The edges latched as the TCP moves straight from a to b at `speed`:
    each at its transition, late by the latency, off along the path by
    N(0, sigma_edge) when noisy."""
    arm = mat_vec(rotation, cell["t"])
    direction = unit(sub(b, a))
    velocity = mul(speed, direction)
    edges = []
    for s, beam, blocked in transitions(cell, rotation, a, b):
        tcp = add(a, mul(s, sub(b, a)))
        late = mul(latency_ms * 1e-3, velocity)
        noise = mul(rng.gauss(0.0, cell["sigma_edge"]) if noisy else 0.0, direction)
        latched = add(add(sub(tcp, arm), late), noise)
        edges.append({"beam": beam, "blocked": blocked, "flange": pose_json(rotation, latched),
                      "flange_velocity": list(velocity)})
    return edges


def run_pattern(cell, rng, latency_ms, noisy):
    """This generator's own pattern: per orientation, passes along random
    horizontal directions of {B} through the fork at three depths below its
    nominal centre, some both ways, speeds 30-250 mm/s; then a move of the
    tip along the shank up through the fork."""
    observations = []
    centre = fork_centre(cell)
    orientations = rng.randint(4, 6)
    for o in range(orientations):
        lean = math.radians(rng.uniform(0, 25)) if o else 0.0
        heading = rng.uniform(0, 2 * math.pi)
        shank = (math.sin(lean) * math.cos(heading), math.sin(lean) * math.sin(heading),
                 math.cos(lean))
        rotation = flange_rotation(cell, shank, rng.uniform(-math.pi, math.pi))
        passes = []
        # Three places per orientation, each along its own direction and
        # beside the centre by its own amount: the classic start fits a plane
        # per beam and orientation through the crossings, which they must
        # span (3 not on one line, docs/CLOSED_FORM.md), as the commercial
        # units' patterns of several heights and offsets do. (Offsets that
        # grow in step with the depth put the crossings on one line.)
        spread = rng.uniform(3, 6)
        for depth, side in ((rng.uniform(5, 10), -1), (rng.uniform(12, 18), 1),
                            (rng.uniform(20, 28), 0)):
            across = crossing_direction(cell, rng)
            beside = mul(side * spread + rng.uniform(-1, 1), (-across[1], across[0], 0.0))
            middle = add(add(centre, beside), (0.0, 0.0, -depth))
            a, b = sub(middle, mul(30.0, across)), add(middle, mul(30.0, across))
            passes.append((a, b))
            if rng.random() < 0.7:
                passes.append((b, a))
        passes.append((add(centre, mul(-18.0, shank)), add(centre, mul(18.0, shank))))
        for a, b in passes:
            speed = rng.choice([30.0, 100.0, 250.0])
            edges = latched_edges(cell, rotation, a, b, speed, latency_ms, rng, noisy)
            if edges:
                observations.append({"id": "x%d" % len(observations), "tool": "probe",
                                     "edges": edges})
    return observations


def session_json(cell, observations):
    return {
        "format": "beamcal-session",
        "version": 1,
        "sensor": {
            "beams": [{"point": list(p), "dir": list(d)} for p, d in cell["beams"]],
            "beam_width": cell["width"],
            "sigma_edge": cell["sigma_edge"],
        },
        "tools": {"probe": {"radius": cell["radius"]}},
        "observations": observations,
    }


# --- the checks ----------------------------------------------------------------


def estimate(beamcal, session_path, result_path):
    run = subprocess.run([beamcal, "estimate", "--session=" + session_path, "--estimate-latency",
                          "--out=" + result_path], capture_output=True, text=True)
    if run.returncode != 0:
        return None, "exit %d: %s" % (run.returncode, run.stderr.strip()[-400:])
    with open(result_path) as f:
        return json.load(f), None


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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beamcal", required=True)
    parser.add_argument("--sessions", type=int, default=40)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--keep", default="")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    folder = args.keep or tempfile.mkdtemp(prefix="external_fixed_beam_")
    os.makedirs(folder, exist_ok=True)
    failures = []
    nees_tool, nees_position = [], []
    for n in range(args.sessions + 3):
        noisy = n >= 3  # The first three are noise-free.
        cell = random_cell(rng, 0.01)
        latency_ms = rng.uniform(0.0, 5.0)
        observations = run_pattern(cell, rng, latency_ms, noisy)
        name = os.path.join(folder, "session_%02d" % n)
        with open(name + ".json", "w") as f:
            json.dump(session_json(cell, observations), f)
        result, error = estimate(args.beamcal, name + ".json", name + ".result.json")
        label = "session %d (%s, %d beams, %d passes)" % (
            n, "noisy" if noisy else "noise-free", len(cell["beams"]), len(observations))
        if error:
            failures.append(label + ": " + error)
            continue
        tool = result["tools"]["probe"]["offset"]
        dt = sub(tuple(tool), cell["t"])
        dp = sub(tuple(result["sensor"]["p"]), cell["p"])
        if len(cell["beams"]) == 2:  # The nearer of the two poses the data allow.
            twin = sub(tuple(result["sensor"]["p"]), half_turn_twin(cell)[1])
            dp = min(dp, twin, key=norm)
        dl = result["sensor_latency_ms"] - latency_ms
        if not noisy:
            for what, value in (("tool", norm(dt)), ("sensor position", norm(dp)),
                                ("latency", abs(dl))):
                if not value < 1e-6:
                    failures.append("%s: %s off by %g" % (label, what, value))
            continue
        nees_tool.append(mahalanobis(dt, block(result, ["probe.x", "probe.y", "probe.z"])))
        nees_position.append(mahalanobis(dp, block(result, ["p_x", "p_y", "p_z"])))
        print("%s: |dt| %.4f mm, tool NEES %.2f, sensor NEES %.2f, latency off %.4f ms" %
              (label, norm(dt), nees_tool[-1], nees_position[-1], dl))
    for what, values in (("tool", nees_tool), ("sensor position", nees_position)):
        if not values:
            continue
        mean = sum(values) / len(values)
        allowed = 4.0 * math.sqrt(2.0 * 3.0 / len(values))
        print("mean %s NEES over %d noisy sessions: %.3f (3 dof; allowed 3 +- %.2f)" %
              (what, len(values), mean, allowed))
        if not abs(mean - 3.0) <= allowed:
            failures.append("mean %s NEES %.3f is not within %.2f of 3" % (what, mean, allowed))
    for failure in failures:
        print("FAILED: " + failure, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
