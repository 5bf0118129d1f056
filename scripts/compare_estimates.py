#!/usr/bin/env python3
"""Compares two dumps of bench/compare/estimate_dump.cc (before, after).

Prints the largest change of the sensor position and the tool offsets (mm), of the sensor
rotation (deg, the angle of R_before^T R_after), and the largest relative change of a reported
1-sigma; exits 1 if a session's status, outlier count or rank differs, or an estimate moved by
more than 1e-6 mm or 1e-6 deg (issue 16's results-unchanged check)."""
import math
import sys


def parse(path):
    rows = {}
    for line in open(path):
        f = line.split()
        key = (f[0], f[1])
        if f[2] != "ok":
            rows[key] = {"status": " ".join(f[2:])}
            continue
        i = f.index("q")
        q = [float(v) for v in f[i + 1:i + 5]]
        p = [float(v) for v in f[f.index("p") + 1:f.index("p") + 4]]
        tools = []
        for k, v in enumerate(f):
            if v == "t":
                tools.append([float(x) for x in f[k + 1:k + 4]])
        sd_at = f.index("sd")
        out_at = f.index("outliers")
        sd = [float(v) for v in f[sd_at + 1:out_at]]
        rows[key] = {"status": "ok", "q": q, "p": p, "t": tools, "sd": sd,
                     "outliers": int(f[out_at + 1]), "rank": int(f[out_at + 3])}
    return rows


def angle_deg(a, b):
    """The angle of R_a^T R_b from quaternions (x, y, z, w): 2 atan2(|v|, |w|) of conj(a) b,
    whose vector part v is computed directly (no 1 - cos cancellation at tiny angles)."""
    ax, ay, az, aw = -a[0], -a[1], -a[2], a[3]
    bx, by, bz, bw = b
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    return math.degrees(2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w)))


def main():
    before, after = parse(sys.argv[1]), parse(sys.argv[2])
    bad = []
    worst = {"p": 0.0, "t": 0.0, "rot": 0.0, "sd": 0.0}
    where = {}
    for key in sorted(set(before) | set(after)):
        a, b = before.get(key), after.get(key)
        if a is None or b is None or a["status"] != b["status"]:
            bad.append(f"{key}: {a and a['status']} -> {b and b['status']}")
            continue
        if a["status"] != "ok":
            continue
        if (a["outliers"], a["rank"]) != (b["outliers"], b["rank"]):
            bad.append(f"{key}: outliers/rank {a['outliers']}/{a['rank']} -> "
                       f"{b['outliers']}/{b['rank']}")
        changes = {
            "p": max(abs(x - y) for x, y in zip(a["p"], b["p"])),
            "t": max((abs(x - y) for ta, tb in zip(a["t"], b["t"]) for x, y in zip(ta, tb)),
                     default=0.0),
            "rot": angle_deg(a["q"], b["q"]),
            "sd": max((abs(x - y) / max(abs(x), 1e-300) for x, y in zip(a["sd"], b["sd"])),
                      default=0.0),
        }
        for k, v in changes.items():
            if v > worst[k]:
                worst[k], where[k] = v, key
    print(f"{len(before)} estimates before, {len(after)} after")
    print(f"largest change: sensor position {worst['p']:.3g} mm {where.get('p', '')}, "
          f"tool offset {worst['t']:.3g} mm {where.get('t', '')}, "
          f"sensor rotation {worst['rot']:.3g} deg {where.get('rot', '')}, "
          f"1-sigma {worst['sd']:.3g} relative {where.get('sd', '')}")
    if worst["p"] > 1e-6 or worst["t"] > 1e-6 or worst["rot"] > 1e-6:
        bad.append("an estimate moved by more than 1e-6 mm or 1e-6 deg")
    for line in bad:
        print("DIFFERS:", line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
