#!/usr/bin/env python3
"""A fixed-beam unit behind the driver protocol, written apart from beamcal.

The cell and its physics are those of external_fixed_beam.py (written from
FORMAT.md alone, sharing no code with sim/, driver/ or residuals/); this
program answers FORMAT.md's `hello`, `pass` and `bye` over stdin/stdout as a
real unit's driver would, and checks what `beamcal run` makes of it:

  external_fixed_beam_driver.py --serve --seed=S [--noise-free]
      the driver (one JSON line per request and answer);
  external_fixed_beam_driver.py --beamcal=PATH [--cells=N] [--seed=S]
      for N cells: writes the run log's header (sensor, tool, sigma_edge and
      the nominal cell a user knows: the tool offset rounded to whole mm, the
      fork's pose 1 deg and 1 mm off), runs `beamcal run` (--plan=paper and
      --plan=minimal, --estimate-latency) against --serve, and checks the
      result: noise-free, the tool offset and the latency to 1e-6; with
      noise, each tool component within 4.5 of its reported sigma (a 7e-6
      chance per component for a Gaussian error, 1.2e-4 over the 6 x N
      components of N = 3 cells). Exit 0 when all hold.
"""
import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile

sys.dont_write_bytecode = True  # No __pycache__ in the source tree.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import external_fixed_beam as fb  # noqa: E402

LATENCY_MS = 2.5


def cell_of(seed):
    """The cell of `seed`: a fork turned at most 20 deg about z of {B} (the
    run's passes are aimed across the nominal fork), else external_fixed_beam's."""
    rng = random.Random(seed)
    cell = fb.random_cell(rng, 0.01)
    tilt = fb.axis_angle((1, 0, 0), math.radians(rng.uniform(-5, 5)))
    cell["r"] = fb.mat_mul(tilt, fb.axis_angle((0, 0, 1), math.radians(rng.uniform(-20, 20))))
    return cell, rng


def rotation_of(q):
    """The rotation matrix of a unit quaternion [w, x, y, z]."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def header(cell):
    """The run log a user starts from: no observations, the nominal cell."""
    session = fb.session_json(cell, [])
    off = fb.axis_angle((0.6, -0.8, 0.0), math.radians(1.0))
    nominal_r = fb.mat_mul(off, cell["r"])
    session["nominal"] = {
        "sensor": fb.pose_json(nominal_r, fb.add(cell["p"], (1.0, -1.0, 0.5))),
        "tools": {"probe": [round(c) for c in cell["t"]]},
    }
    return session


def serve(seed, noisy):
    cell, rng = cell_of(seed)
    # The user jogged the TCP to the fork's centre, the tool hanging down.
    down = fb.flange_rotation(cell, (0.0, 0.0, 1.0), 0.0)
    flange = fb.pose_json(down, fb.sub(fb.fork_centre(cell), fb.mat_vec(down, cell["t"])))
    for line in sys.stdin:
        request = json.loads(line)
        op = request.get("op")
        if op == "hello":
            answer = {"ok": True, "flange": flange, "tool": "probe", "capabilities": ["pass"]}
        elif op == "pass":
            rotation = rotation_of(request["from"]["q_wxyz"])
            arm = fb.mat_vec(rotation, cell["t"])
            a = fb.add(tuple(request["from"]["p"]), arm)  # TCP = flange + R t
            b = fb.add(tuple(request["to"]["p"]), arm)
            edges = fb.latched_edges(cell, rotation, a, b, float(request["speed"]), LATENCY_MS,
                                     rng, noisy)
            answer = {"ok": True, "edges": edges}
            flange = request["to"]
        elif op == "bye":
            answer = {"ok": True}
        else:
            answer = {"ok": False, "error": "fault", "message": "not a fixed-beam request"}
        sys.stdout.write(json.dumps(answer) + "\n")
        sys.stdout.flush()
        if op == "bye":
            return 0
    return 0


def check(beamcal, cells, seed):
    script = os.path.abspath(__file__)
    folder = tempfile.mkdtemp(prefix="external_fixed_beam_driver_")
    failures = []
    for n in range(cells):
        cell_seed = seed + n
        cell, rng = cell_of(cell_seed)
        for plan in ("paper", "minimal"):
            for noisy in (False, True):
                label = "cell %d, --plan=%s, %s" % (cell_seed, plan, "noisy" if noisy else "noise-free")
                log = os.path.join(folder, "log_%d_%s_%d.json" % (cell_seed, plan, noisy))
                result = log.replace("log_", "result_")
                with open(log, "w") as f:
                    json.dump(header(cell), f)
                driver = "exec:%s %s --serve --seed=%d%s" % (
                    sys.executable, script, cell_seed, "" if noisy else " --noise-free")
                run = subprocess.run([beamcal, "run", "--session=" + log, "--driver=" + driver,
                                      "--plan=" + plan, "--estimate-latency", "--out=" + result],
                                     capture_output=True, text=True)
                if run.returncode != 0:
                    failures.append("%s: exit %d: %s" % (label, run.returncode,
                                                         run.stderr.strip()[-400:]))
                    continue
                with open(result) as f:
                    r = json.load(f)
                tool = r["tools"]["probe"]
                dt = fb.sub(tuple(tool["offset"]), cell["t"])
                dl = r["sensor_latency_ms"] - LATENCY_MS
                with open(log) as f:
                    passes = len(json.load(f)["observations"])
                print("%s: %d passes, |dt| %.2e mm, latency off %.2e ms" %
                      (label, passes, fb.norm(dt), dl))
                if not noisy:
                    if not (fb.norm(dt) < 1e-6 and abs(dl) < 1e-6):
                        failures.append("%s: not exact (|dt| %g mm, latency %g ms)" %
                                        (label, fb.norm(dt), dl))
                    continue
                for i in range(3):
                    if not abs(dt[i]) <= 4.5 * tool["sigma"][i]:
                        failures.append("%s: tool %s off by %g mm, sigma %g" %
                                        (label, "xyz"[i], dt[i], tool["sigma"][i]))
    for failure in failures:
        print("FAILED: " + failure, file=sys.stderr)
    return 1 if failures else 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--serve", action="store_true")
    parser.add_argument("--noise-free", action="store_true")
    parser.add_argument("--beamcal", default="")
    parser.add_argument("--cells", type=int, default=3)
    parser.add_argument("--seed", type=int, default=21)
    args = parser.parse_args()
    if args.serve:
        return serve(args.seed, not args.noise_free)
    if not args.beamcal:
        parser.error("--beamcal=PATH or --serve")
    return check(args.beamcal, args.cells, args.seed)


if __name__ == "__main__":
    sys.exit(main())
