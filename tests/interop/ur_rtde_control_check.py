#!/usr/bin/env python3
"""Interoperability check: SDU's ur_rtde (PyPI `ur-rtde`) RTDEControlInterface, which uploads
its own control script (to the real-time interface, port 30003) and drives the robot through
RTDE registers, against `tcfcal sim-controller` (no --demo-motion) on 127.0.0.1 with the
standard ports.

Checks, each read back over RTDEReceiveInterface: moveL reaches its target within 0.1 mm,
moveJ reaches its joints within 1e-4 rad and moves the tool, speedL moves the tool along x at
about the asked speed until speedStop, and stopL stops an asynchronous moveL on its way (the
pose stays put afterwards).
The robot's reported pose carries the scenario's report noise (0.015 mm per axis), so "stays
put" is checked on the commanded pose (`getTargetTCPPose`). Exits non-zero with one line per
failed check.
"""

import argparse
import math
import sys
import time

import rtde_control
import rtde_receive


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--host", default="127.0.0.1")
    args = parser.parse_args()
    failures = []

    def check(ok, what):
        print(("ok   " if ok else "FAIL ") + what, flush=True)
        if not ok:
            failures.append(what)

    control = rtde_control.RTDEControlInterface(args.host)
    check(control.isConnected(), "RTDEControlInterface connected and its script runs")
    receive = rtde_receive.RTDEReceiveInterface(args.host)
    check(receive.isConnected(), "RTDEReceiveInterface connected")

    def settled_pose():
        time.sleep(0.1)
        return receive.getActualTCPPose()

    start = settled_pose()
    target = list(start)
    target[0] += 0.05
    target[1] -= 0.02
    target[2] -= 0.03
    check(control.moveL(target, 0.1, 0.5), "moveL returned success")
    reached = settled_pose()
    d = math.dist(reached[:3], target[:3])
    check(d < 1e-4, f"moveL reached its target within 0.1 mm ({d * 1000:.4f} mm)")

    q0 = receive.getActualQ()
    qt = [q0[0] + 0.05, q0[1] - 0.04, q0[2] + 0.05, q0[3], q0[4], q0[5] + 0.1]
    check(control.moveJ(qt, 0.5, 0.5), "moveJ returned success")
    time.sleep(0.1)
    q = receive.getActualQ()
    dq = max(abs(a - b) for a, b in zip(q, qt))
    check(dq < 1e-4, f"moveJ reached its joints within 1e-4 rad ({dq:.2e} rad)")
    moved = math.dist(receive.getActualTCPPose()[:3], reached[:3])
    check(moved > 0.01, f"moveJ moved the tool ({moved * 1000:.1f} mm)")

    # speedL in a control loop (ur_rtde's speed thread calls speedl every step), ended with
    # speedStop as ur_rtde's documentation says.
    before = settled_pose()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.0:
        control.speedL([0.02, 0.0, 0.0, 0.0, 0.0, 0.0], 0.25, 0.0)
        time.sleep(0.01)
    control.speedStop(0.5)
    after = settled_pose()
    after_target = receive.getTargetTCPPose()
    dx = after[0] - before[0]
    dyz = math.dist(after[1:3], before[1:3])
    check(0.01 < dx < 0.03 and dyz < 1e-4,
          f"speedL moved the tool along x for 1 s at 20 mm/s ({dx * 1000:.1f} mm, {dyz * 1000:.3f} mm off the line)")
    # The commanded pose is still (the measured one has the robot's report noise).
    time.sleep(0.2)
    d = math.dist(receive.getTargetTCPPose()[:3], after_target[:3])
    check(d < 1e-6, f"speedStop stopped the tool ({d * 1000:.4f} mm commanded after)")

    # stopL: an asynchronous moveL of 100 mm, stopped halfway.
    start = settled_pose()
    far = list(start)
    far[1] += 0.1
    control.moveL(far, 0.05, 0.5, True)
    time.sleep(0.8)
    control.stopL(0.5)
    stopped = settled_pose()
    stopped_target = receive.getTargetTCPPose()
    travelled = math.dist(stopped[:3], start[:3])
    check(0.01 < travelled < 0.08, f"stopL stopped the moveL on its way ({travelled * 1000:.1f} mm of 100)")
    time.sleep(0.2)
    d = math.dist(receive.getTargetTCPPose()[:3], stopped_target[:3])
    check(d < 1e-6, f"the tool stays where stopL stopped it ({d * 1000:.4f} mm commanded after)")

    control.stopScript()
    control.disconnect()
    receive.disconnect()
    if failures:
        print(f"{len(failures)} control interface check(s) failed", file=sys.stderr)
        return 1
    print("ur_rtde control interface: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
