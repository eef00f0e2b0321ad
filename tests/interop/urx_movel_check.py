#!/usr/bin/env python3
"""Interoperability check: python-urx (PyPI `urx`) moves the virtual robot with `movel`,
against `tcfcal sim-controller --scenario ur10-cb3 --controller-version 3.4` (no demo motion)
on 127.0.0.1.

urx's `URRobot.movel` sends the one-line program `movel(p[...], a=..., v=...)` to the secondary
interface (30002), which a real controller runs as a program ("programs or commands"); the
check then reads the TCP pose from the secondary stream (urx's `SecondaryMonitor`) until the
robot is there. urx 0.11.0
parses the CB3 layouts up to 3.4 only (tests/interop/urx_check.py says why), hence the
version. Checks: the move returns, and the TCP pose urx reads is the target within 0.1 mm (the
secondary stream's pose; the virtual cell's report noise is 0.015 mm). Exits non-zero with
one line per failed check.
"""

import argparse
import logging
import math
import sys
import time

from urx import urrobot


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--host", default="127.0.0.1")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, format="urx log: %(message)s")
    failures = []

    def check(ok, what):
        print(("ok   " if ok else "FAIL ") + what, flush=True)
        if not ok:
            failures.append(what)

    # URRobot: urx's robot without its math3d layer (urx.Robot's pose conversions need
    # math3d 3's PoseVector API, and math3d 3 does not run on Python 3.11).
    robot = urrobot.URRobot(args.host)

    def pose():
        # The secondary stream's TCP pose, as urx's getl() reads it.
        c = robot.secmon.get_cartesian_info(wait=True)
        return [c["X"], c["Y"], c["Z"], c["Rx"], c["Ry"], c["Rz"]]

    try:
        start = pose()
        target = list(start)
        target[0] += 0.04
        target[2] -= 0.02
        robot.movel(target, acc=0.5, vel=0.1, wait=False)
        deadline = time.monotonic() + 10
        while math.dist(pose()[:3], target[:3]) > 2e-4 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        reached = pose()
        d = math.dist(reached[:3], target[:3])
        check(d < 1e-4, f"urx movel reached its target within 0.1 mm ({d * 1000:.4f} mm)")
        moved = math.dist(reached[:3], start[:3])
        check(moved > 0.04, f"the robot moved ({moved * 1000:.1f} mm)")
    finally:
        robot.close()
    if failures:
        print(f"{len(failures)} urx movel check(s) failed", file=sys.stderr)
        return 1
    print("urx movel: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
