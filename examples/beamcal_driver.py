#!/usr/bin/env python3
"""An example driver for `beamcal run` (Python 3, standard library only).

beamcal starts this program (--driver="exec:python3 beamcal_driver.py") or
connects to it (--listen, then --driver=tcp:HOST:PORT) and sends one JSON
request per line; the program answers each with one JSON line. The protocol
is in FORMAT.md ("Running a cell") and docs/DRIVER.md.

To drive your cell, fill in the methods of `MyCell` marked ADAPT: move the
robot, move the sensor axes, locate the TCP (or scan and read the beams).
Everything else (reading requests, checking them, answering, refusals) is
done here. Lengths are mm, angles degrees, poses {"p": [x, y, z],
"q_wxyz": [w, x, y, z]} of the flange in the robot base.

To try it without a robot, --simulate=COMMAND hands every request to
`beamcal sim-driver` (the simulated cell) instead:
  beamcal sim-driver --scenario=paper --seed=3 --header=LOG.json
  beamcal run --session=LOG.json --out=RESULT.json \
    --driver="exec:python3 beamcal_driver.py --simulate='beamcal sim-driver --scenario=paper --seed=3'"
"""

import argparse
import json
import shlex
import socket
import subprocess
import sys

PROTOCOL = "beamcal-driver"
VERSION = 1


class Refused(Exception):
    """A request the cell will not carry out. `error` is one of
    "unreachable", "not_found", "out_of_travel", "fault"."""

    def __init__(self, error, message):
        super().__init__(message)
        self.error = error
        self.message = message


def log(*args):
    # stdout carries the protocol; anything for a person goes to stderr,
    # which beamcal passes through.
    print("driver:", *args, file=sys.stderr, flush=True)


class MyCell:
    """Your robot and sensor. Replace each body marked ADAPT."""

    # ADAPT: "locate" if your sensor's controller runs the locate routine
    # itself; "scan" if it offers the low-level operations (move the axes,
    # scan one axis and report the beam edges, read the beams), so that
    # beamcal runs its own locate routine over them. Either or both. A
    # fixed-beam unit (the robot moves the tool through fixed beams): "pass"
    # alone.
    capabilities = ["locate"]

    def current_flange(self):
        # ADAPT: the flange pose now, as the controller reports it.
        raise Refused("fault", "MyCell.current_flange is not written yet")

    def mounted_tool(self):
        # ADAPT: the name of the mounted tool (as in LOG.json's "tools"),
        # or None if the driver cannot tell.
        return None

    def current_axes(self):
        # ADAPT (optional): the sensor axes now {"x", "y", "z", "theta_deg"},
        # or None. A scan-only sensor's first blind search starts there.
        return None

    def mount_tool(self, name):
        # ADAPT: change to tool `name`.
        raise Refused("fault", "MyCell.mount_tool is not written yet")

    def move_robot(self, flange):
        # ADAPT: move the flange to `flange` and wait until it is there;
        # return the pose reached, as the controller reports it. beamcal stops
        # if it is more than 1 mm or 0.5 deg off. Raise Refused("unreachable",
        # ...) for a pose the robot cannot or must not reach.
        raise Refused("fault", "MyCell.move_robot is not written yet")

    def locate_tcp(self, expected_tcp_S, search_radius, search_height, two_way):
        # ADAPT (capability locate): run the sensor's locate routine near
        # expected_tcp_S ([x, y, z] in the sensor frame, or None: search
        # around the axes now). Return {"tcp_S": [x, y, z], "axes": {...}}
        # and, if the sensor reports them, "edges": [{"beam": k, "blocked":
        # true, "axes": {...}}, ...]. Raise Refused("not_found", ...) if the
        # TCP is not within search_radius / search_height.
        raise Refused("fault", "MyCell.locate_tcp is not written yet")

    def move_axes(self, axes):
        # ADAPT (capability scan): move the sensor axes; return where they are.
        raise Refused("fault", "MyCell.move_axes is not written yet")

    def scan(self, axis, to):
        # ADAPT (capability scan): move axis "x", "y", "z" or "theta" at
        # constant speed to `to`; return every beam state change on the way,
        # [{"beam": k, "blocked": bool, "axes": {...}}, ...] in order.
        raise Refused("fault", "MyCell.scan is not written yet")

    def read_beams(self):
        # ADAPT (capability scan): whether each beam is blocked now.
        raise Refused("fault", "MyCell.read_beams is not written yet")

    def pass_through(self, start, end, speed):
        # ADAPT (capability pass, a fixed-beam unit): move the flange straight
        # from pose `start` to pose `end` (the same orientation) at `speed`
        # mm/s and return every beam transition the controller latched on
        # the way, in order: [{"beam": k, "blocked": bool, "flange": POSE,
        # "flange_velocity": [vx, vy, vz]}, ...] (the latched flange pose and
        # velocity, mm/s in the robot base).
        raise Refused("fault", "MyCell.pass_through is not written yet")


class SimulatedCell:
    """A stand-in for MyCell: every call becomes a request to `beamcal
    sim-driver` (the simulated cell), so that this program can be tried and
    tested without a robot."""

    def __init__(self, command):
        self.process = subprocess.Popen(shlex.split(command), stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True)
        hello = self._ask({"op": "hello", "protocol": PROTOCOL, "version": VERSION})
        self.capabilities = hello["capabilities"]
        self._hello = hello

    def _ask(self, request):
        self.process.stdin.write(json.dumps(request) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise Refused("fault", "the simulated cell exited")
        answer = json.loads(line)
        if not answer.get("ok"):
            raise Refused(answer.get("error", "fault"), answer.get("message", ""))
        return answer

    def current_flange(self):
        return self._hello["flange"]

    def mounted_tool(self):
        return self._hello.get("tool")

    def current_axes(self):
        return self._hello.get("axes")

    def mount_tool(self, name):
        self._ask({"op": "mount", "tool": name})

    def move_robot(self, flange):
        return self._ask({"op": "move", "flange": flange})["flange"]

    def locate_tcp(self, expected_tcp_S, search_radius, search_height, two_way):
        answer = self._ask({"op": "locate", "expected_tcp_S": expected_tcp_S,
                            "search_radius": search_radius, "search_height": search_height,
                            "two_way": two_way})
        return {k: answer[k] for k in ("tcp_S", "axes", "edges") if k in answer}

    def move_axes(self, axes):
        return self._ask({"op": "axes", "axes": axes})["axes"]

    def scan(self, axis, to):
        return self._ask({"op": "scan", "axis": axis, "to": to})["edges"]

    def read_beams(self):
        return self._ask({"op": "beams"})["blocked"]

    def pass_through(self, start, end, speed):
        return self._ask({"op": "pass", "from": start, "to": end, "speed": speed})["edges"]

    def close(self):
        try:
            self._ask({"op": "bye"})
        except (Refused, OSError, ValueError):
            pass
        self.process.stdin.close()
        self.process.wait(timeout=10)


# ---- The protocol (no need to change below) -------------------------------

def number(request, key):
    value = request.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise Refused("fault", "request field %s: expected a number" % key)
    return float(value)


def handle(cell, request):
    """The answer (a dict) to one request."""
    op = request.get("op")
    if op == "hello":
        if request.get("protocol") != PROTOCOL or request.get("version") != VERSION:
            raise Refused("fault", "this driver speaks %s version %d" % (PROTOCOL, VERSION))
        answer = {"flange": cell.current_flange(), "tool": cell.mounted_tool(),
                  "capabilities": list(cell.capabilities)}
        axes = cell.current_axes()
        if axes is not None:
            answer["axes"] = axes
        return answer
    if op == "mount":
        cell.mount_tool(str(request.get("tool")))
        return {}
    if op == "move":
        return {"flange": cell.move_robot(request["flange"])}
    if op == "locate":
        if "locate" not in cell.capabilities:
            raise Refused("fault", "this driver does not offer locate")
        return cell.locate_tcp(request.get("expected_tcp_S"), number(request, "search_radius"),
                               number(request, "search_height"), bool(request.get("two_way")))
    if op in ("axes", "scan", "beams") and "scan" not in cell.capabilities:
        raise Refused("fault", "this driver does not offer scan")
    if op == "axes":
        return {"axes": cell.move_axes(request["axes"])}
    if op == "scan":
        if request.get("axis") not in ("x", "y", "z", "theta"):
            raise Refused("fault", "request field axis: expected x, y, z or theta")
        return {"edges": cell.scan(request["axis"], number(request, "to"))}
    if op == "beams":
        return {"blocked": cell.read_beams()}
    if op == "pass":
        if "pass" not in cell.capabilities:
            raise Refused("fault", "this driver does not offer pass")
        return {"edges": cell.pass_through(request["from"], request["to"], number(request, "speed"))}
    if op == "bye":
        return {}
    raise Refused("fault", "unknown operation %r" % (op,))


def serve(cell, lines, write):
    """Answers every request line until bye or the end of input."""
    for line in lines:
        if not line.strip():
            continue
        op = None
        try:
            request = json.loads(line)
            if not isinstance(request, dict):
                raise Refused("fault", "a request is a JSON object")
            op = request.get("op")
            answer = dict(ok=True, **handle(cell, request))
        except Refused as refusal:
            answer = {"ok": False, "error": refusal.error, "message": refusal.message}
        except (ValueError, KeyError, TypeError) as e:
            answer = {"ok": False, "error": "fault", "message": "bad request: %s" % e}
        # allow_nan=False: a NaN would not be JSON; better an exception here.
        write(json.dumps(answer, allow_nan=False) + "\n")
        if op == "bye":
            return


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--simulate", metavar="COMMAND",
                        help="hand every request to this `beamcal sim-driver` command")
    parser.add_argument("--listen", metavar="HOST:PORT",
                        help="serve one TCP connection (use 127.0.0.1 unless the network "
                             "is trusted: the protocol has no authentication)")
    args = parser.parse_args()
    cell = SimulatedCell(args.simulate) if args.simulate else MyCell()
    try:
        if args.listen:
            host, port = args.listen.rsplit(":", 1)
            with socket.create_server((host, int(port))) as server:
                log("listening on %s" % args.listen)
                connection, _ = server.accept()
                with connection, connection.makefile("rw", encoding="utf-8", newline="\n") as f:
                    def write(text):
                        f.write(text)
                        f.flush()
                    serve(cell, f, write)
        else:
            def write(text):
                sys.stdout.write(text)
                sys.stdout.flush()
            serve(cell, sys.stdin, write)
    finally:
        if isinstance(cell, SimulatedCell):
            cell.close()


if __name__ == "__main__":
    main()
