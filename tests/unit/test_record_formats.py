"""Recorder: .asc, .blf and .log read back with python-can's readers, exact frames and times."""
import shutil

import can
import pytest

from hil.bus import FaultRule, FdFrame, Frame, SimBus
from hil.clock import NS_PER_MS, Scheduler
from hil.record import Recorder

FORMATS = ["asc", "blf", "log"]


def _traffic(tmp_path, suffix, flush_every_frames=256):
    """A small run with standard, extended, remote, empty and 8-byte frames and one error frame."""
    sched = Scheduler()
    bus = SimBus(sched)
    a, b = bus.attach("a"), bus.attach("b")
    wire = []
    bus.taps.append(lambda kind, frame, t, sender: wire.append((kind, frame, t)))
    path = tmp_path / f"run.{suffix}"
    rec = Recorder(path, flush_every_frames=flush_every_frames).attach(bus)
    a.send(Frame(0x123, b"\x01\x02"))
    b.send(Frame(0x1ABCDEF, b"", is_extended=True))
    a.send(Frame(0x010, b"", is_remote=True, dlc=3))
    sched.run_until(10 * NS_PER_MS)
    bus.add_fault(FaultRule("corrupt", count=1))
    a.send(Frame(0x055, bytes(range(8))))
    sched.run_until(20 * NS_PER_MS)
    b.send(Frame(0x7FF, b"\xff" * 8))
    sched.run_until(1_500 * NS_PER_MS)
    return rec, path, wire


def _check(messages, wire, suffix):
    assert len(messages) == len(wire) == 6
    for msg, (kind, frame, t_ns) in zip(messages, wire):
        assert msg.timestamp == t_ns / 1e9, (suffix, msg, t_ns)
        assert msg.is_error_frame == (kind == "error")
        if kind != "frame":
            continue
        assert msg.arbitration_id == frame.can_id
        assert msg.is_extended_id == frame.is_extended
        assert msg.is_remote_frame == frame.is_remote
        assert bytes(msg.data) == frame.data
        if not (frame.is_remote and suffix == "log"):  # candump -L writes "R" without the DLC
            assert msg.dlc == frame.length


@pytest.mark.parametrize("suffix", FORMATS)
def test_frames_and_timestamps_read_back_exactly(tmp_path, suffix):
    rec, path, wire = _traffic(tmp_path, suffix)
    rec.close()
    assert [k for k, _, _ in wire] == ["frame", "frame", "frame", "error", "frame", "frame"]
    _check(list(can.LogReader(str(path))), wire, suffix)
    assert rec.status()["frames"] == 5 and rec.status()["error_frames"] == 1


@pytest.mark.parametrize("suffix", FORMATS)
def test_a_killed_recording_still_reads_back_up_to_the_last_flush(tmp_path, suffix):
    rec, path, wire = _traffic(tmp_path, suffix)
    rec.flush()
    killed = tmp_path / f"killed.{suffix}"
    shutil.copy(path, killed)          # the file as a kill would leave it: never stopped
    _check(list(can.LogReader(str(killed))), wire, suffix)
    rec.close()


def test_flushes_every_n_frames(tmp_path):
    rec, path, wire = _traffic(tmp_path, "log", flush_every_frames=2)
    # 6 recorded events, flushed after every second one (the 100 ms rule also fires once at 1 s)
    assert rec.flushes >= 3
    rec.close()


def test_dropped_frames_are_not_recorded(tmp_path):
    sched = Scheduler()
    bus = SimBus(sched)
    a, _ = bus.attach("a"), bus.attach("b")
    bus.add_fault(FaultRule("drop", can_id=0x100))
    rec = Recorder(tmp_path / "d.log").attach(bus)
    a.send(Frame(0x100, b"\x01"))
    a.send(Frame(0x101, b"\x02"))
    sched.run_until(NS_PER_MS)
    rec.close()
    assert [m.arbitration_id for m in can.LogReader(str(tmp_path / "d.log"))] == [0x101]


def test_unknown_suffix_is_a_one_line_error(tmp_path):
    with pytest.raises(ValueError, match="path"):
        Recorder(tmp_path / "x.nope")


@pytest.mark.parametrize("suffix", FORMATS)
@pytest.mark.parametrize("bus_name, blf_channel", [("hil0", 0), ("hil-run-16033830", 0), ("can3", 3),
                                                    ("named", 0)])
def test_any_bus_name_records(tmp_path, suffix, bus_name, blf_channel):
    """.blf/.asc store a channel number taken from the name's trailing digits; a name ending in many
    digits once overflowed the .blf's 16-bit field (a uuid-named run bus, CI)."""
    sched = Scheduler()
    bus = SimBus(sched, name=bus_name)
    a, _ = bus.attach("a"), bus.attach("b")     # b acknowledges
    path = tmp_path / f"n.{suffix}"
    rec = Recorder(path).attach(bus)
    a.send(Frame(0x123, b"\x01"))
    sched.run_until(NS_PER_MS)
    rec.close()
    [msg] = list(can.LogReader(str(path)))
    assert msg.arbitration_id == 0x123
    assert msg.channel == (bus_name if suffix == "log" else blf_channel)


@pytest.mark.parametrize("suffix", FORMATS)
def test_fd_frames_keep_their_flags_and_times(tmp_path, suffix):
    sched = Scheduler()
    bus = SimBus(sched, 1_000_000, data_bitrate_bps=5_000_000)
    a, b = bus.attach("a"), bus.attach("b")
    wire = []
    bus.taps.append(lambda kind, frame, t, sender: wire.append((frame, t)))
    path = tmp_path / f"fd.{suffix}"
    rec = Recorder(path).attach(bus)
    a.send(FdFrame(0x123, bytes(range(64)), bitrate_switch=True))
    b.send(FdFrame(0x1ABCDEF, b"\x11" * 12, is_extended=True))
    a.send(Frame(0x124, b"\x01\x02"))
    sched.run_until(NS_PER_MS)
    for _ in range(17):                    # error-passive transmitter: ESI recessive on the wire
        a.counters.transmit_error()
    a.send(FdFrame(0x125, b"\x22" * 20, bitrate_switch=True))
    sched.run_until(2 * NS_PER_MS)
    rec.close()
    messages = list(can.LogReader(str(path)))
    assert len(messages) == len(wire) == 4
    assert wire[3][0].error_state_indicator
    for msg, (frame, t_ns) in zip(messages, wire):
        flags = (msg.arbitration_id, msg.is_fd, msg.bitrate_switch, msg.error_state_indicator, bytes(msg.data))
        assert flags == (frame.can_id, frame.is_fd, frame.bitrate_switch, frame.error_state_indicator, frame.data)
        if suffix == "blf":
            assert msg.timestamp == t_ns / 1e9
        else:                              # microsecond formats: rounded
            assert abs(msg.timestamp * 1e9 - t_ns) <= 500 + 1e-3
