"""``hil bench reset`` (and ``--reset``) in lockstep on a robot that has fallen: one NMT RESET_NODE
to every node puts the posture leg back on its stand in its initial posture and reboots its MCU
(BOOT at the frame's end, its boot-up Status PRE_OPERATIONAL at the next control tick)."""
import json

import numpy as np

import dbc
from hil.bus import Frame
from hil.cli import main
from hil.robot import build_robot
from hil.world import drop_world, get_world
from mcu_emulator import State

S, MS = 1_000_000_000, 1_000_000


def _fallen_leg(channel):
    world = get_world(channel, 1_000_000, 0)
    robot = build_robot(world, "posture_leg", seed=0)
    initial = robot.plant.plant.state.copy()
    nmt = dbc.load().get_message_by_name("Nmt")
    world.bus.attach("starter").send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
    world.scheduler.run_until(3 * S)        # no Sync: the watchdog trips, the braked leg falls
    assert robot.plant.fallen and robot.mcus[0].firmware.state == State.FAULT
    return world, robot, initial


def test_bench_reset_stands_a_fallen_leg_up_and_reboots_its_mcu(capsys):
    world, robot, initial = _fallen_leg("bench-reset-test")
    on_wire = []
    world.bus.taps.append(lambda kind, frame, t, sender: on_wire.append((t, sender, frame.can_id, bytes(frame.data))))
    try:
        rc = main(["bench", "reset", "-i", "hilsim", "-c", "bench-reset-test", "--json"])
        out, err = capsys.readouterr()
        assert rc == 0, err
        r = json.loads(out)
        assert r["reset_sent_at_s"] == 3.0
        (t_reset,) = robot.stand.resets
        nmt_id = dbc.load().get_message_by_name("Nmt").frame_id
        nmt = [(t, data) for t, sender, fid, data in on_wire if fid == nmt_id and sender != "starter"]
        assert nmt == [(t_reset, bytes([129, 0]))]                # at the frame's end of frame
        mcu = r["nodes"]["MCU_LEFT_LEG"]
        assert [s["state"] for s in mcu["states"]] == ["PRE_OPERATIONAL"]   # no stale FAULT after it
        assert 3.001 < mcu["pre_operational_at_s"] < 3.002          # boot-up Status of the next tick
        np.testing.assert_array_equal(robot.plant.plant.state, initial)
        assert robot.plant.t_s == 0.0 and robot.stand.held
        assert robot.mcus[0].firmware.state == State.PRE_OPERATIONAL
    finally:
        drop_world("bench-reset-test")


def test_bench_step_with_reset_runs_on_a_fallen_leg(capsys):
    """Without the reset the fallen leg's MCU is in FAULT and the step is refused; with it, the
    step runs from the stand (the leg released by the step's NMT START)."""
    world, robot, _ = _fallen_leg("bench-reset-step")
    try:
        step = ["bench", "step", "-i", "hilsim", "-c", "bench-reset-step", "--joint", "LeftLeg_AnklePitch",
                "--amplitude-deg", "2", "--json"]
        assert main(step) == 2
        assert "in FAULT" in capsys.readouterr().err
        rc = main(step + ["--reset"])
        out, err = capsys.readouterr()
        assert rc == 0, err
        r = json.loads(out)
        assert r["reset"]["nodes"]["MCU_LEFT_LEG"]["pre_operational_at_s"] > 3.0
        assert r["status_flags_seen"] == [] and r["samples"] > 100
        assert len(robot.stand.resets) == 1 and robot.stand.released_at_ns > robot.stand.resets[0]
    finally:
        drop_world("bench-reset-step")
