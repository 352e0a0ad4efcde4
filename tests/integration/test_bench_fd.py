"""``hil bench`` on the in-process biped15_fd: the bench finds the robot's CAN FD frames (its
traffic profile), steps a joint through ``<Node>_Setpoints`` and measures it from
``<Node>_JointStates``, as it does biped15 through the per-pair frames."""
import json

import pytest

from hil.cli import main


def step(robot, capsys):
    code = main(["bench", "step", "--robot", robot, "--joint", "Spine_SpineYaw", "--amplitude-deg", "3", "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_a_step_on_the_fd_robot_goes_through_its_fd_frames(capsys, monkeypatch):
    from hil.bus import SimBus
    wire = []
    attach = SimBus.attach

    def spy(self, name, queue_size=64):          # record every frame of the benches' buses
        if not self.taps:
            self.taps.append(lambda kind, frame, t_ns, sender: wire.append((self.name, sender, frame)))
        return attach(self, name, queue_size)
    monkeypatch.setattr(SimBus, "attach", spy)
    code_fd, fd = step("biped15_fd", capsys)
    fd_wire, wire[:] = list(wire), []
    code, classic = step("biped15", capsys)
    assert code_fd == code == 0
    assert fd["samples"] == classic["samples"] == 80
    assert fd["rise_time_s"] == pytest.approx(classic["rise_time_s"], abs=0.002)
    assert fd["final_deg"] == pytest.approx(classic["final_deg"], abs=0.1)
    bench_sent = {f.can_id: f for bus, sender, f in fd_wire if sender.startswith("pycan")}
    assert 0x03B in bench_sent and bench_sent[0x03B].is_fd and bench_sent[0x03B].bitrate_switch
    assert not {0x030, 0x031} & set(bench_sent)                       # no per-pair Spine frames
    assert {f.can_id for _, s, f in fd_wire if f.is_fd and not s.startswith("pycan")} == {0x118, 0x128, 0x138}
    assert 0x131 in {f.can_id for _, s, f in wire}                     # biped15: Spine_JointState1


def test_the_fd_robot_on_a_classic_channel_is_a_one_line_error(capsys):
    from hil.world import drop_world
    try:
        assert main(["bench", "status", "-i", "hilsim", "-c", "bench-classic", "--robot", "biped15_fd"]) == 2
    finally:
        drop_world("bench-classic")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bus bench-classic is classic CAN only" in err
