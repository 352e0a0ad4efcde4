"""The biped15 twin (hil.robot.twin, MuJoCo biped, one model + MjData per row): CPU time per
robot-step holding the standing pose in POSITION mode (the Brain's Setpoints every 5 ms).

    python benchmarks/twin_biped15.py [--n 1 20]
"""
import argparse
import time

import numpy as np


def main() -> None:
    import dbc
    from dbc.codec import Codec
    from hil.robot import load_robot_spec, position_setpoint_frames
    from hil.robot.twin import Twin
    from sim.biped import JOINT_NAMES, standing_pose_rad
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, nargs="+", default=[1, 20])
    parser.add_argument("--ticks", type=int, default=300)
    args = parser.parse_args()
    db = dbc.load()
    codec = Codec.of(db)
    frames = position_setpoint_frames(db, load_robot_spec("biped15"),
                                      dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3)))))
    for n in args.n:
        twin = Twin("biped15", n, 0)
        twin.start()
        prefixes = [m.spec.channels[0].joint.partition("_")[0] for m in twin.layout.mcus]

        def send():
            for f in frames:
                name = db.get_message_by_frame_id(f.can_id).name
                prefix, _, kind = name.partition("_")
                msg = codec[name]
                fields = [s for s in msg.signal_names(msg.choices(msg.multiplexer)["POSITION"])
                          if s != msg.multiplexer]
                twin.setpoints(prefixes.index(prefix), int(kind[len("Setpoint"):]), "POSITION",
                               [msg.unpacker(fields)(bytes(f.data))] * n, fields=fields)
        for k in range(100):
            if k % 5 == 0:
                send()
            twin.step()
        t0 = time.process_time()
        for k in range(args.ticks):
            if k % 5 == 0:
                send()
            twin.step()
        us = (time.process_time() - t0) / (args.ticks * n) * 1e6
        print(f"biped15 twin, n = {n}: {us:.1f} CPU us per robot-step ({int(twin.plant.fallen.sum())} fallen)")


if __name__ == "__main__":
    main()
