"""Conformance of the driven plant's firmware replica (hil.brain.driven_plant: ``control_tick``,
``current_tick``, ``quantize_commands``) with the firmware itself (mcu_emulator.core's kernels
behind posture_leg's ``Firmware`` faces), on scripted commands through the protection paths.

Both get the same ADC codes: the replica converts its scripted plant state and sense currents to
pot and current codes, and the very codes it read go into the firmware's registers, so what is
compared is the firmware logic alone: setpoints (DBC packing and the torque-limit clamp), theta,
soft limits, the differential split, amps through the torque-per-amp table, the 10 kHz PI loop,
the PWM registers, and the faults. Three robots run side by side (the replica's batch, three
rows of one ``FirmwareArrays``), each on its own script.

Where the two compute the same thing they agree bit for bit (soft limits, setpoint clamping,
thermal derate and fault, stuck pot). The overcurrent path does not: the replica's leaky bucket
(+2 per period with overcurrent, -1 otherwise, full duty again when it is empty) is not the
firmware's (+2, then +1 for each of ``OC_RECOVERY_PERIODS`` derated periods, -1 at full duty;
full duty after two clean periods), so after a burst the duties differ until both are back at
full duty, and a sustained overcurrent faults at a different tick. That case is marked xfail
(strict): it passes once the driven plant steps the firmware's kernels.
"""
import math

import numpy as np
import pytest

import dbc
from hil.benchlib.protocol import NMT_START, nmt_frame
from hil.brain import driven_plant as dp
from hil.robot import load_robot_spec
from hil.robot.wiring import _firmware_config
from mcu_emulator import State
from mcu_emulator.core import (
    BRAKE, CURRENT_COUNTS, DIR, POT_COUNTS, PWM, THERMAL_FLAG, FirmwareArrays, control_isr_rows,
    current_isr_rows,
)
from mcu_emulator import firmware as fwm
from mcu_emulator.firmware import Firmware
from mcu_emulator.protocol import SETPOINT_SCALE
from sim.foot_sensor import LoadCellParams

MS = 1_000_000
ROBOTS = 3
TICKS = 600           # the thermal fault takes 500 ms of the flag (FirmwareConfig.thermal_fault_ms)


def firmware_rows(db):
    """posture_leg's MCU as the wiring configures it, three times: rows of one FirmwareArrays."""
    spec = load_robot_spec("posture_leg")
    mcu = spec.mcus[0]
    acts = [spec.actuators[c.actuator] for c in mcu.channels]
    pairs = {(p.pitch, p.roll): p.roll_ratio for p in mcu.differential}
    config = _firmware_config(mcu, acts, pairs, LoadCellParams(), {})
    arrays = FirmwareArrays(ROBOTS, 2, 25)
    faces = [Firmware(config, db, arrays=arrays, row=r) for r in range(ROBOTS)]
    return arrays, faces


def setpoint_frame(db, tau_x, tau_y):
    """TORQUE setpoints as the Brain sends them: raw int16 in 0.002 Nm (pitch <- tau_y, roll <- tau_x)."""
    msg = db.get_message_by_name("LeftLeg_Setpoint0")
    raw = [max(-32768, min(32767, int(np.rint(v / SETPOINT_SCALE[3])))) for v in (tau_y, tau_x)]
    return msg.frame_id, bytes([3]) + raw[0].to_bytes(2, "little", signed=True) + raw[1].to_bytes(
        2, "little", signed=True)


def scripts(kind):
    """Per tick k and robot i: ankle angles (roll, pitch) in deg, command (tau_x, tau_y) in Nm,
    junction temperatures (2,) in degC, sense currents per sub-step (2,) in A."""
    def angles(k, i):
        if kind == "stuck":
            return (2.0, 5.0 + i) if k > 20 else (0.1 * k, 0.2 * k)
        # sweeps across the +-30 deg soft limits at different rates
        return (35.0 * math.sin(k / (40.0 + 15 * i)), 38.0 * math.sin(k / (25.0 + 10 * i) + i))

    def command(k, i):
        if kind == "stuck":
            return (0.0, 15.0)                              # hard push, the pot frozen
        return (25.0 * math.sin(k / 17.0 + i), 70.0 * math.cos(k / 23.0) - 10.0 * i)   # beyond 20 Nm and 60 Nm

    def junction(k, i):
        if kind == "thermal" and (50 + 30 * i if i < 2 else 40) <= k < (120 if i < 2 else TICKS):
            return (150.0, 40.0)      # flag on (145 degC) on the pitch actuator; robot 2 until it faults
        return (40.0, 40.0)

    def sense(k, i, sub):
        if kind == "overcurrent" and 30 <= k < 36 + 4 * i:
            return (7.0, 0.5)                               # over the 6 A limit
        return (1.0 + 0.5 * math.sin(k + sub), 0.3)
    return angles, command, junction, sense


def run_both(kind):
    db = dbc.load()
    plant = dp.DrivenPosturePlant(n=ROBOTS, seed=0, perturbation=np.zeros((ROBOTS, 8)), sensor_noise=False)
    C, T, grid, kt = plant._C, plant._T, plant._grid, plant._kt_values
    fw, fi = plant._fw, plant._fi
    mode = np.full(ROBOTS, dp.MODE_TORQUE, np.int64)
    state = np.zeros((ROBOTS, 10))
    keys = np.zeros(ROBOTS, np.uint64)
    q, qd = np.zeros(2 * ROBOTS), np.zeros(2 * ROBOTS)
    duty, dirs, brake = np.zeros(2 * ROBOTS), np.zeros(2 * ROBOTS, bool), np.zeros(2 * ROBOTS, bool)
    arrays, faces = firmware_rows(db)
    flag_c = plant._act_params[0].bridge.thermal_flag_c
    angles, command, junction, sense = scripts(kind)
    for face in faces:
        face.begin_control_tick(0)
        face.on_frame(*nmt_frame(db, NMT_START), 0)       # NMT START
        assert face.state == State.OPERATIONAL
    mismatches, seen = [], {"faults": 0, "flags": 0, "clamped": 0}
    for k in range(1, TICKS):
        t = k * MS
        cmd = np.array([command(k, i) for i in range(ROBOTS)])
        pending = np.empty((ROBOTS, 2))
        dp.quantize_commands(cmd, C, T, pending)
        for i, face in enumerate(faces):
            face.on_frame(*setpoint_frame(db, *cmd[i]), t)
            roll, pitch = angles(k, i)
            state[i, 3], state[i, 4] = math.radians(roll), math.radians(pitch)   # leg; foot level
        tj = np.array([junction(k, i) for i in range(ROBOTS)]).ravel()
        dp.control_tick(state, pending, mode, fw, fi, tj, q, qd, keys, k, C, T, grid, kt, duty, dirs, brake)
        arrays.I[POT_COUNTS] = fi[dp.FI_POT].reshape(ROBOTS, 2)
        arrays.I[THERMAL_FLAG] = (tj >= flag_c).reshape(ROBOTS, 2)
        if control_isr_rows(0, ROBOTS, t, *arrays.kernel_args()):
            for face in faces:
                face.end_control_tick(t)
        compare(k, -1, fw, fi, mode, arrays, faces, pending, mismatches)
        for sub in range(10):
            amps = np.array([sense(k, i, sub) for i in range(ROBOTS)]).ravel()
            dp.current_tick(amps * plant._act_params[0].bridge.sense_gain_a_per_a, mode, fw, fi, keys,
                            k, sub, C, T, duty, dirs, brake)
            arrays.I[CURRENT_COUNTS] = fi[dp.FI_SENSE].reshape(ROBOTS, 2)
            current_isr_rows(0, ROBOTS, arrays.F, arrays.I, arrays.RF, arrays.RI)
            compare(k, sub, fw, fi, mode, arrays, faces, pending, mismatches)
        for face in faces:
            seen["faults"] |= face.faults
            seen["flags"] |= face.status_flags()
            face.poll_tx(t)   # the Status frame clears the event bits
    seen["clamped"] = sum(face.clamped_setpoints for face in faces)
    return mismatches, seen


def compare(k, sub, fw, fi, mode, arrays, faces, pending, mismatches):
    for i, face in enumerate(faces):
        a = slice(2 * i, 2 * i + 2)
        checks = {
            "faulted": (bool(mode[i] == dp.MODE_FAULT), face.state == State.FAULT),
            "pwm": (fi[dp.FI_PWM, a].tolist(), arrays.I[PWM, i].tolist()),
            "dir": (fi[dp.FI_DIR, a].tolist(), arrays.I[DIR, i].tolist()),
            "brake": (fi[dp.FI_BRAKE, a].tolist(), arrays.I[BRAKE, i].tolist()),
        }
        if mode[i] != dp.MODE_FAULT:
            checks["setpoint"] = (pending[i].tolist(), face._setpoint.tolist())
            checks["theta"] = (fw[dp.FW_THETA, a].tolist(), face.joint_angles_deg())
            checks["target"] = (fw[dp.FW_TARGET, a].tolist(), face._current_target.tolist())
            checks["duty"] = (fw[dp.FW_DUTY, a].tolist(), face._duty.tolist())
        for name, (replica, firmware) in checks.items():
            if replica != firmware:
                mismatches.append((k, sub, i, name, replica, firmware))


@pytest.mark.parametrize("kind, path", [
    ("limits and clamping", ("WARN_SOFT_LIMIT", "EVENT_CLAMPED")),
    ("thermal", ("WARN_THERMAL_FLAG", "FAULT_THERMAL")),
    ("stuck", ("FAULT_POT_STUCK",)),
])
def test_replica_matches_the_firmware_bit_for_bit(kind, path):
    mismatches, seen = run_both(kind)
    assert mismatches == []
    for bit in path:        # the script really took the firmware through that path
        assert seen["flags"] & getattr(fwm, bit), bit
    if kind == "limits and clamping":
        assert seen["clamped"] > 100


@pytest.mark.xfail(strict=True, reason="the replica's overcurrent leaky bucket differs from the firmware's "
                   "(module doc); passes once the driven plant steps the firmware's kernels")
def test_replica_matches_the_firmware_through_overcurrent():
    mismatches, seen = run_both("overcurrent")
    assert seen["flags"] & fwm.WARN_DERATING
    assert mismatches == []
