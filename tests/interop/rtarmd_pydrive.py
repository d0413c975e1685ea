#!/usr/bin/env python3
"""rtarmd mastering CiA 402 drives of another CANopen stack: the drives of
tests/interop/drive_canopen.py (python-canopen LocalNodes) as the
palletizer's three axes, nodes 1,2,3 on vcan0, under
tests/interop/rtarmd.pydrive.toml (IJC, 10 ms, the program `nudge`: a
quintic of 0.1 rad on every axis in 1 s).

    RTARMD=target/release/rtarmd tests/interop/rtarmd_pydrive.py

Starts the drives (their own process), runs rtarmd --simulation
--time-scale S --run nudge --stop-after-run --report FILE, then stops the
drives, which print their own final states. Checks, one line each:

  rtarmd brought the drives up, held, ran the program and stopped: exit 0,
    every axis enabled, the report's drives_disabled true;
  tracking: the repetition's RMSE of q_d − q below RMSE_BOUND per joint;
  the drives' own view: CiA 402 SwitchOnDisabled, NMT operational, mode
    10 (CST), their master's heartbeat never lost;
  units both ways: each drive's final position (its counts at 131072 per
    turn) is the program's end, 0.1 rad; the first torque each drive got
    when enabled (‰ of its own rated torque 0x6076, chosen unlike
    rtarm-sim's) is the arm's gravity at q = 0 that rtarmd sends while
    enabling (`rtarm dynamics --q 0,0,0`: 0, 0, 12.01725 N·m); max torque
    0x6072 is the arm file's torque limit, rounded down to 1 ‰.

Environment: RTARMD (the binary, required), RTARM_INTEROP_IFACE (vcan0),
RTARM_TIME_SCALE (1; scripts/interop-test passes 25 in the emulated guest,
where CPython runs ~115x slower than on its host: at 5 the drives answered
a SYNC in 19-300 ms, past rtarmd's collect window of 30 ms, and rtarmd
rightly stopped on missing TPDOs). Exit status 1 if a check failed.
"""

import json
import os
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
IFACE = os.environ.get("RTARM_INTEROP_IFACE", "vcan0")
SCALE = os.environ.get("RTARM_TIME_SCALE", "1")
# The plant on each motor shaft: the palletizer's joint inertia at the home
# (diag M(0) of `rtarm dynamics --q 0,0,0`: 0.98875, 1.46205, 0.53375) plus
# its motor's rotor (0.1645, 0.0376, 0.0979, gear 1); the motors' viscous
# friction. IJC's J is M(0) alone: the rotor is a model error it rides out.
INERTIA = "1.15325,1.49965,0.63165"
VISCOUS = "0.1883,0.1997,0.3112"
RATED_NM = [30.0, 50.0, 20.0]  # 0x6076 (rtarm-sim's would be 24.05, 42, 29.17)
TORQUE_LIMIT = [72.16, 126.0, 87.51]  # the arm file's actuator torque
GRAVITY_AT_HOME = [0.0, 0.0, 12.01725]
END = 0.1
# A model of the same loop (IJC at 16 rad/s, this plant, one period from a
# TPDO to its torque acting, counts and ‰ quantised) tracks the quintic at
# an RMSE of 2.7e-4, 1.0e-4, 3.5e-4 rad (the forearm's hold bump at the
# enabling, 2e-2 rad, settles in the dwell); the bound, 21 counts, leaves
# 3x for what the guest adds (a late TPDO, a held sample). A wrong unit
# need not show in rtarmd's own RMSE: the drives' view checks those.
RMSE_BOUND = 1.0e-3
POSITION_TOL = 2.0e-3  # rad
TORQUE_TOL = 0.05  # N·m: 1 ‰ of 50 N·m, and the rounding
TIMEOUT = 600.0  # s for rtarmd in the guest
STARTUP = 300.0  # s for the drives to start (the guest imports over 9p)


def stream(proc, prefix, lines):
    for line in proc.stdout:
        lines.append(line.rstrip("\n"))
        print(prefix + line, end="", flush=True)


def main():
    rtarmd = os.environ.get("RTARMD")
    if not rtarmd or not os.access(rtarmd, os.X_OK):
        print(f"FAIL setup: RTARMD={rtarmd!r} is not an executable rtarmd", flush=True)
        return 1
    started = time.monotonic()
    tmp = tempfile.mkdtemp(prefix="rtarm-pydrive.")
    sockets = "/run" if os.access("/run", os.W_OK) else tmp  # no sockets over 9p
    report_path = os.path.join(tmp, "report.json")
    drive_lines, daemon_lines = [], []
    drives = subprocess.Popen(
        [sys.executable, os.path.join(HERE, "drive_canopen.py"), "--iface", IFACE, "--nodes", "1,2,3",
         "--inertia", INERTIA, "--viscous", VISCOUS, "--rated-torque", ",".join(map(str, RATED_NM))],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    drive_reader = threading.Thread(target=stream, args=(drives, "  ", drive_lines), daemon=True)
    drive_reader.start()
    failures = []

    def check(name, ok, detail):
        print(f"{'ok  ' if ok else 'FAIL'} {name}: {detail}", flush=True)
        if not ok:
            failures.append(name)

    try:
        end = time.monotonic() + STARTUP
        while not any("boot-up sent" in l for l in drive_lines):
            if drives.poll() is not None or time.monotonic() > end:
                check("drives start", False, f"drive_canopen.py not up after {time.monotonic() - started:.0f} s")
                return 1
            time.sleep(0.1)
        print(f"rtarmd-pydrive: drives up after {time.monotonic() - started:.1f} s", flush=True)
        daemon = subprocess.Popen(
            [rtarmd, "--config", os.path.join(HERE, "rtarmd.pydrive.toml"), "--iface-override", IFACE,
             "--simulation", "--time-scale", SCALE, "--state-dir", tmp,
             "--socket", os.path.join(sockets, f"rtarm-pydrive-{os.getpid()}.sock"),
             "--run", "nudge", "--stop-after-run", "--report", report_path],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        reader = threading.Thread(target=stream, args=(daemon, "  ", daemon_lines), daemon=True)
        reader.start()
        try:
            code = daemon.wait(TIMEOUT)
        except subprocess.TimeoutExpired:
            daemon.terminate()
            code = daemon.wait(30)
        reader.join(5)
    finally:
        drives.terminate()
        drives.wait(60)
        drive_reader.join(10)
    final = next((json.loads(l.split("final ", 1)[1]) for l in drive_lines if "drive_canopen: final " in l), None)
    report = json.load(open(report_path)) if os.path.exists(report_path) else {}

    check("rtarmd run", code == 0 and report.get("enabled") is True,
          f"exit {code}, enabled {report.get('enabled')}, {report.get('cycles')} cycles, "
          f"cause {report.get('cause')!r}, max hold error {report.get('max_hold_error', float('nan')):.2e} rad, "
          f"TPDOs missing {report.get('missing_tpdos')} late {report.get('late_tpdos')}")
    check("rtarmd stop", report.get("drives_disabled") is True,
          f"drives_disabled {report.get('drives_disabled')}, read back {report.get('drive_states')}")
    reps = report.get("repetitions", [])
    rmse = reps[0]["rmse"] if len(reps) == 1 else None
    check("tracking", rmse is not None and all(e < RMSE_BOUND for e in rmse),
          f"RMSE per joint {rmse and [f'{e:.2e}' for e in rmse]} rad (bound {RMSE_BOUND:.0e}), "
          f"max {reps and [f'{e:.2e}' for e in reps[0]['max_error']]}")
    if final is None:
        check("drive states", False, "no final states from drive_canopen.py")
        return 1
    nodes = [final[str(n)] for n in (1, 2, 3)]
    check("drive states", all(d["state"] == "SwitchOnDisabled" and d["nmt"] == "OPERATIONAL" and d["mode"] == 10
                              and not d["master_lost_enabled"] for d in nodes),
          ", ".join(f"{n}: {d['state']} ({d['statusword']:#06x}) NMT {d['nmt']} mode {d['mode']}"
                    f"{', lost its master while enabled' if d['master_lost_enabled'] else ''}" for n, d in enumerate(nodes, 1)))
    check("positions", all(abs(d["position_rad"] - END) < POSITION_TOL for d in nodes),
          f"{[round(d['position_rad'], 5) for d in nodes]} rad by the drives' counts "
          f"{[d['position_counts'] for d in nodes]}, program end {END}")
    first = [d["first_torque_nm"] for d in nodes]
    check("torque units", all(f is not None and abs(f - g) < TORQUE_TOL for f, g in zip(first, GRAVITY_AT_HOME)),
          f"first torque when enabled {first} N·m, gravity at q = 0 {GRAVITY_AT_HOME}")
    mt = [d["max_torque_nm"] for d in nodes]
    check("max torque", all(l - r / 1000 - 1e-9 <= m <= l + 1e-9 for m, l, r in zip(mt, TORQUE_LIMIT, RATED_NM)),
          f"0x6072 {[round(m, 3) for m in mt]} N·m for limits {TORQUE_LIMIT}")
    print(f"rtarmd-pydrive: {'FAILED' if failures else 'all checks passed'} "
          f"({time.monotonic() - started:.1f} s, time scale {SCALE}, "
          f"{nodes[0]['syncs']} SYNCs at node 1)", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
