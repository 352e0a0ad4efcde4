"""Robot files: the bundled ones parse; bad ones give one-line errors naming the problem."""
import math

import numpy as np
import pytest

from hil.robot import bundled_robots, load_robot_spec, parse_robot

MINIMAL = {
    "name": "t", "plant": {"kind": "posture"}, "actuator": {"a": {}},
    "mcu": [{"node": "MCU_LEFT_LEG", "channel": [
        {"joint": "LeftLeg_AnklePitch", "plant_joint": "ankle_pitch", "actuator": "a"}]}],
}


def test_bundled_robots_parse_with_their_joints():
    assert {"posture_leg", "biped15"} <= set(bundled_robots())
    leg = load_robot_spec("posture_leg")
    assert leg.joint_names == ("LeftLeg_AnklePitch", "LeftLeg_AnkleRoll")
    assert leg.mcus[0].differential[0].roll_ratio == pytest.approx(0.64)
    assert leg.traffic_profile == "posture_leg" and leg.traffic_ms["LeftFoot_Corners"] == 1.0
    assert not leg.actuators["ankle"].is_self_locking      # two-start screw: back-drivable
    biped = load_robot_spec("biped15")
    assert len(biped.joint_names) == 15 and [m.node for m in biped.mcus] == [
        "MCU_LEFT_LEG", "MCU_RIGHT_LEG", "MCU_SPINE"]
    assert biped.mcu_of("Spine_SpineYaw").node == "MCU_SPINE"


def _with(**changes):
    import copy
    doc = copy.deepcopy(MINIMAL)
    for path, value in changes.items():
        target = doc
        keys = path.split(".")
        for k in keys[:-1]:
            target = target[int(k)] if k.isdigit() else target[k]
        target[keys[-1]] = value
    return doc


@pytest.mark.parametrize("changes, message", [
    ({"plant.kind": "cartpole"}, "plant.kind must be one of"),
    ({"actuator.a": {"motor": {"winding_resistance_ohmz": 1.0}}}, "unknown field 'winding_resistance_ohmz'"),
    ({"actuator.a": {"motor": {"winding_resistance_ohm": "high"}}}, "expected float"),
    ({"mcu.0.channel.0.actuator": "b"}, "unknown actuator 'b'"),
    ({"mcu.0.channel": []}, "needs 1..16 channels"),
    ({"mcu.0.foot": "middle"}, "expected 'left' or 'right'"),
    ({"mcu.0.differential": [{"pitch": "LeftLeg_AnklePitch", "roll": "LeftLeg_Knee"}]}, "not a channel"),
    ({"traffic": {"Sync": 1}}, "traffic.Sync: cycle times live in the DBC's traffic profiles"),
    ({"traffic": {"profile": "hexapod"}}, "traffic.profile: unknown profile 'hexapod'"),
    ({"traffic": {"profile": 3}}, "traffic.profile must be a profile name"),
    ({"mcu": []}, "no [[mcu]] entries"),
])
def test_bad_robot_files_name_the_problem(changes, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")) as info:
        parse_robot(_with(**changes), "bad.toml")
    assert "\n" not in str(info.value) and str(info.value).startswith("bad.toml")


def test_robot_files_name_a_dbc_traffic_profile():
    import dbc
    leg, biped = load_robot_spec("posture_leg"), load_robot_spec("biped15")
    assert leg.traffic_ms == dbc.profile("posture_leg") and len(leg.traffic_ms) == 8
    db = dbc.load()
    periodic = {m.name: m.cycle_time for m in db.messages if m.cycle_time}
    assert biped.traffic_profile == "biped15" and biped.traffic_ms == periodic   # = GenMsgCycleTime
    assert parse_robot(MINIMAL, "t.toml").traffic_ms == {}      # no profile: the DBC's own times


def test_unknown_robot_name_lists_the_bundled_ones(tmp_path):
    with pytest.raises(ValueError, match="posture_leg"):
        load_robot_spec("hexapod")
    broken = tmp_path / "r.toml"
    broken.write_text("name = [")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_robot_spec(broken)


def test_actuator_overrides_reach_the_model_in_si_units():
    doc = _with(**{"actuator.a": {"screw": {"starts": 3, "thread_half_angle_deg": 30}, "gearbox": {"ratio": 5}}})
    a = parse_robot(doc).actuators["a"]
    assert a.screw.starts == 3 and a.gearbox.ratio == 5.0
    assert a.screw.thread_half_angle_rad == pytest.approx(math.radians(30))


def test_compiled_adc_matches_pdu_model_sensors():
    from hil.robot.kernels import adc_codes_into, pot_volts_into
    from pdu_model import AdcParams, PotentiometerParams, adc_codes
    adc = AdcParams(noise_lsb_rms=0.0)
    volts = np.linspace(-0.5, 5.5, 401)
    out = np.zeros(volts.size, np.int64)
    adc_codes_into(volts, np.zeros(volts.size), adc.lsb_v, adc.reference_v, adc.inl_lsb,
                   float(adc.full_scale_code), out)
    np.testing.assert_array_equal(out, adc_codes(adc, volts, np.random.default_rng(0)))
    # with noise: the same samples give the same codes as the reference's Generator draws
    noisy = AdcParams(noise_lsb_rms=0.5)
    draws = np.random.default_rng(3).standard_normal(volts.size)
    adc_codes_into(volts, 0.5 * draws, noisy.lsb_v, noisy.reference_v, noisy.inl_lsb,
                   float(noisy.full_scale_code), out)
    np.testing.assert_array_equal(out, adc_codes(noisy, volts, np.random.default_rng(3)))
    pot = PotentiometerParams()
    angles = np.linspace(-3.5, 3.5, 101)
    v = np.zeros(angles.size)
    pot_volts_into(angles, pot.angle_at_mid_rad, pot.electrical_travel_rad, pot.linearity_error_fraction,
                   pot.reference_v, v)
    np.testing.assert_allclose(v, [pot.wiper_voltage_v(a) for a in angles], rtol=0, atol=1e-12)


def test_brain_unpacks_joint_state_fields_as_cantools_does():
    import dbc
    from dbc.codec import Codec
    db = dbc.load()
    msg = db.get_message_by_name("LeftLeg_JointState0")
    names = ("AnkleRoll_Position", "AnklePitch_Position")     # what the Brain reads, in its order
    unpack = Codec.of(db)[msg.name].unpacker(names)
    rng = np.random.default_rng(0)
    for _ in range(200):
        data = bytes(rng.integers(0, 256, msg.length, dtype=np.uint8))
        ref = msg.decode(data, decode_choices=False, scaling=True)
        assert unpack(data) == tuple(ref[n] for n in names)


def test_out_of_range_firmware_tunables_in_a_robot_file_are_refused():
    from hil.robot import build_robot
    from hil.world import get_world
    doc = _with(**{"mcu.0.channel.0.tunables": {"position_kp": -3.0}})
    with pytest.raises(ValueError, match="position_kp = -3.0 is outside"):
        build_robot(get_world("badtun", 1_000_000, 0), parse_robot(doc, "t.toml"))


def test_the_mcus_send_only_what_the_traffic_profile_names():
    import dataclasses

    from hil.robot import build_robot
    from hil.world import drop_world, get_world
    leg = load_robot_spec("posture_leg")

    def sent_ids(spec, channel):
        world = get_world(channel, 1_000_000, 0)
        try:
            build_robot(world, spec)
            spy = world.bus.attach("spy", queue_size=256)
            ids = set()
            spy.listeners.append(lambda frame, t_ns: ids.add(frame.can_id))
            world.scheduler.run_for(120_000_000)
            return ids
        finally:
            drop_world(channel)

    assert 0x049 in sent_ids(leg, "profile-all")                     # LeftFoot_Wrench, every 10 ms
    no_wrench = dataclasses.replace(leg, traffic_ms={k: v for k, v in leg.traffic_ms.items()
                                                     if k != "LeftFoot_Wrench"})
    ids = sent_ids(no_wrench, "profile-no-wrench")
    assert 0x049 not in ids and {0x041, 0x6E1} <= ids                # Corners and Status still go
    no_status = dataclasses.replace(leg, traffic_ms={k: v for k, v in leg.traffic_ms.items()
                                                     if k != "LeftLeg_Status"})
    with pytest.raises(ValueError, match="LeftLeg_Status' is the robot's status and cannot be left out"):
        sent_ids(no_status, "profile-no-status")


def test_biped15_fd_is_biped15_on_a_can_fd_bus():
    fd, classic = load_robot_spec("biped15_fd"), load_robot_spec("biped15")
    assert "biped15_fd" in bundled_robots()
    assert (fd.mcus, fd.actuators, fd.plant) == (classic.mcus, classic.actuators, classic.plant)
    assert (fd.bus.bitrate_bps, fd.bus.data_bitrate_bps) == (1_000_000, 5_000_000)
    assert fd.bus.world_kwargs == {"bitrate": 1_000_000, "fd": True, "data_bitrate": 5_000_000}
    assert classic.bus.world_kwargs == {} and classic.fd_messages == ()
    assert fd.traffic_profile == "biped15_fd" and fd.traffic_ms["Sync"] == classic.traffic_ms["Sync"] == 5
    assert len(fd.fd_messages) == 6 and "LeftLeg_JointState0" not in fd.traffic_ms


@pytest.mark.parametrize("changes, message", [
    ({"traffic": {"profile": "biped15_fd"}},
     "traffic profile biped15_fd sends CAN FD frames (LeftLeg_Setpoints, ...); give the bus's data phase rate"),
    ({"bus": {"data_bitrate_bps": 5_000_000}}, "bus.data_bitrate_bps is for CAN FD traffic"),
    ({"bus": {"bitrate_bps": 0}}, "bus.bitrate_bps must be a positive integer"),
    ({"bus": {"speed": 5}}, "bus.speed: unknown field"),
])
def test_bad_bus_tables_name_the_problem(changes, message):
    with pytest.raises(ValueError) as info:
        parse_robot(_with(**changes), "t.toml")
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_robot_file_extends_another_table_by_table(tmp_path):
    path = tmp_path / "slow.toml"
    path.write_text('extends = "biped15"\nname = "slow"\n[plant]\nkind = "biped"\nstep_us = 1000\n'
                    '[traffic]\nprofile = "biped15"\n')
    spec = load_robot_spec(path)
    assert spec.name == "slow" and spec.mcus == load_robot_spec("biped15").mcus
    loop = tmp_path / "loop.toml"
    loop.write_text(f'extends = "{loop}"\nname = "loop"\n')
    with pytest.raises(ValueError, match="goes round in a circle"):
        load_robot_spec(loop)
