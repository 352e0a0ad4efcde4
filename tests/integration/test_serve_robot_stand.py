"""``hil serve --robot``: the robot waits on its stand until a Brain starts its MCUs (stepped
here by hand on the service's scheduler: nothing binds until ``run``)."""
import numpy as np

import dbc
from hil.benchlib.protocol import NMT_RESET_NODE, NMT_START, nmt_frame
from hil.bus import Frame
from hil.cli.serve import format_summary
from hil.serving import Service

DB = dbc.load()

MS = 1_000_000


def test_the_served_leg_is_held_until_nmt_start_then_released():
    service = Service(robot="posture_leg", port=0)
    plant, scheduler = service.robot.plant, service.world.scheduler
    start = plant.joint_angles_rad.copy()
    scheduler.run_until(500 * MS)                     # no Brain for 0.5 s
    np.testing.assert_array_equal(plant.joint_angles_rad, start)
    assert plant.t_s == 0.0
    status = service.summary()["robot"]
    assert status["released_at_s"] is None and not status["fallen"]
    assert status["mcus"]["MCU_LEFT_LEG"]["state"] == "PRE_OPERATIONAL"

    service.world.bus.attach("brain").send(Frame(*nmt_frame(DB, NMT_START)))   # NMT START, all nodes
    scheduler.run_until(3_000 * MS)                   # and then nothing: the watchdog trips at 50 ms
    status = service.summary()["robot"]
    assert 0.500 < status["released_at_s"] <= 0.502   # the first tick after the START frame
    assert plant.t_s > 2.0                            # it moves from then on
    mcu = status["mcus"]["MCU_LEFT_LEG"]
    assert mcu["state"] == "FAULT" and mcu["watchdog_trips"] == 1
    # braked bridges do not hold the paper's inverted pendulum: it falls, timed from the release
    assert status["fallen"] and 0.0 < status["fell_at_s"] < 2.5
    assert f"FELL {status['fell_at_s']:.3f} s later" in format_summary(service.summary())


def test_served_robot_saves_its_configuration_in_the_eeprom_dir(tmp_path):
    db = DB
    from dbc import objects
    from hil.benchlib.protocol import parameter_write_frame, sdo_download_frame
    service = Service(robot="posture_leg", port=0, eeprom_dir=tmp_path)
    brain = service.world.bus.attach("brain")
    for frame in (parameter_write_frame(db, "LeftLeg", "POSITION_KP", 1, 12.5),     # SDO write, then store
                  sdo_download_frame(db, "LeftLeg", objects.STORE_PARAMETERS, 1, objects.SIGNATURE_SAVE, 4)):
        brain.send(Frame(*frame))
    service.world.scheduler.run_until(20 * MS)
    assert (tmp_path / "MCU_LEFT_LEG.eeprom").is_file()
    assert not service.summary()["robot"]["mcus"]["MCU_LEFT_LEG"]["eeprom_error"]
    again = Service(robot="posture_leg", port=0, eeprom_dir=tmp_path)     # a restarted server
    assert again.robot.mcus[0].firmware.tunables(1)["position_kp"] == 12.5
    (tmp_path / "MCU_LEFT_LEG.eeprom").write_bytes(b"garbage")
    corrupt = Service(robot="posture_leg", port=0, eeprom_dir=tmp_path)
    summary = corrupt.summary()
    assert summary["robot"]["mcus"]["MCU_LEFT_LEG"]["eeprom_error"]
    assert "EEPROM error" in format_summary(summary)


def test_the_served_leg_stands_again_after_a_reset_over_the_bus():
    """A fall, then NMT RESET_NODE to every node: back on its stand in its initial posture, the
    MCU rebooted, and the summary says it was put back (and that it has not been released since)."""
    service = Service(robot="posture_leg", port=0)
    plant, scheduler = service.robot.plant, service.world.scheduler
    start = plant.joint_angles_rad.copy()
    brain = service.world.bus.attach("brain")
    brain.send(Frame(*nmt_frame(DB, NMT_START)))     # NMT START, no Sync after: watchdog, fall
    scheduler.run_until(3_000 * MS)
    assert service.summary()["robot"]["fallen"]
    brain.send(Frame(*nmt_frame(DB, NMT_RESET_NODE)))   # NMT RESET_NODE, every node
    scheduler.run_until(3_010 * MS)
    status = service.summary()["robot"]
    np.testing.assert_array_equal(plant.joint_angles_rad, start)
    assert not status["fallen"] and status["released_at_s"] is None and status["fell_at_s"] is None
    assert status["stand"]["resets"] == 1 and 3.0 < status["stand"]["last_reset_at_s"] < 3.001
    mcu = status["mcus"]["MCU_LEFT_LEG"]
    assert {k: mcu[k] for k in ("state", "faults", "watchdog_trips", "eeprom_error")} == {
        "state": "PRE_OPERATIONAL", "faults": 0, "watchdog_trips": 0, "eeprom_error": False}
    text = format_summary(service.summary())
    assert "put back on its stand once (NMT RESET_NODE, last at 3.000 s), then on its stand" in text
