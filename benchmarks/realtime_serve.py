"""Realtime lateness of a served robot with a Brain driving it over socketcand.

    python benchmarks/realtime_serve.py [--robot biped15] [--seconds 8] [--port 29577]

Starts ``hil serve --robot ROBOT`` in its own process (realtime, loopback) and, in this process,
a python-can ``socketcand`` client that sends NMT START, then SYNC and POSITION setpoints holding
the standing pose (biped15) or the present ankle angles at 0 (posture_leg) every 5 ms (the DBC's
200 Hz Brain loop). Prints the server's realtime report (events, late events, p50/p99/max).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import time

import can
import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="biped15")
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--port", type=int, default=29577)
    args = parser.parse_args()
    import dbc
    from hil.robot import load_robot_spec, position_setpoint_frames
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    db = dbc.load()
    spec = load_robot_spec(args.robot)
    if spec.plant.kind == "biped":
        from sim.biped import JOINT_NAMES, standing_pose_rad
        pose = dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3))))
    else:
        pose = {"ankle_pitch": 5.66, "ankle_roll": 0.0}     # the 10 deg posture's rest ankle angles
    frames = position_setpoint_frames(db, spec, pose)
    server = subprocess.Popen([sys.executable, "-m", "hil", "serve", "--robot", args.robot,
                               "--duration", str(args.seconds + 3), "--socketcand", f"127.0.0.1:{args.port}",
                               "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30.0
    while True:                                   # wait until the server listens
        try:
            socket.create_connection(("127.0.0.1", args.port), timeout=1.0).close()
            break
        except OSError:
            if time.monotonic() > deadline or server.poll() is not None:
                raise SystemExit(f"hil serve did not start: {server.stderr.read()}")
            time.sleep(0.2)
    bus = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=args.port, tcp_tune=True)
    from hil.benchlib.protocol import NMT_START, SyncCounter, nmt_frame
    nmt_id, nmt_data = nmt_frame(db, NMT_START)
    bus.send(can.Message(arbitration_id=nmt_id, data=nmt_data, is_extended_id=False))
    sync = SyncCounter(db)
    t0, k = time.monotonic(), 0
    while time.monotonic() - t0 < args.seconds:
        sync_id, sync_data = sync.next_frame()
        bus.send(can.Message(arbitration_id=sync_id, data=sync_data, is_extended_id=False))
        for f in frames:
            bus.send(can.Message(arbitration_id=f.can_id, data=f.data, is_extended_id=False))
        k += 1
        due = t0 + k * 0.005
        while time.monotonic() < due:
            bus.recv(max(0.0, due - time.monotonic()))
    bus.shutdown()
    out, err = server.communicate(timeout=60)
    report = json.loads(out)["realtime"]
    print(f"{args.robot} served {report['sim_s']:.1f} s, Brain loop {k} cycles at 200 Hz: "
          f"{report['events']} events, {report['late_events']} later than "
          f"{report['tolerance_ms']:g} ms; lateness p50 {report['p50_lateness_ms']} ms, "
          f"p99 {report['p99_lateness_ms']} ms, max {report['max_lateness_ms']:.2f} ms")


if __name__ == "__main__":
    main()
