"""``hil serve --robot biped15_fd``: the served bus is CAN FD at the robot file's data rate; a
socketcand raw client gets the robot's classic frames and not its FD ones (withheld and counted),
stepped here on the service's scheduler with the client on a fake transport (lockstep)."""
import asyncio

import pytest

import dbc
from hil.bus import Frame
from hil.cli.serve import format_summary
from hil.serving import Service
from hil.socketcand import _Client
from test_socketcand_fd import FakeTransport

MS = 1_000_000


def test_a_socketcand_client_of_the_fd_robot_sees_its_classic_frames_only():
    db = dbc.load()
    service = Service(robot="biped15_fd", port=0, server_options={"handshake_grace_s": 0.0})
    assert (service.world.bus.bitrate_bps, service.world.bus.data_bitrate_bps) == (1_000_000, 5_000_000)
    assert "socketcand's raw mode carries classic frames only" in service.fd_note
    assert "LeftLeg_JointStates" in service.fd_note and "\n" not in service.fd_note
    seen = []
    service.world.bus.taps.append(lambda kind, frame, t_ns, sender: seen.append(frame))

    async def run():
        client = _Client(service.server)
        transport = FakeTransport()
        client.connection_made(transport)
        client.data_received(b"< open hil0 >< rawmode >")
        await asyncio.sleep(0.01)
        service.world.scheduler.run_until(250 * MS)
        await asyncio.sleep(0.01)
        return transport.written.decode(), client.status()

    written, status = asyncio.run(run())
    ids = {int(e.split()[1], 16) for e in written.split("<") if e.strip().startswith("frame ")}
    fd_ids = {f.can_id for f in seen if f.is_fd}
    assert fd_ids == {0x118, 0x128, 0x138}                      # on the wire: the FD JointStates
    assert {0x6E1, 0x6E2, 0x6E3, 0x041, 0x042} <= ids and not ids & fd_ids
    assert status["fd_withheld"] == sum(f.is_fd for f in seen) == 3 * 50   # 250 ms of 5 ms frames
    summary = service.summary()
    assert summary["server"]["fd_withheld"] == status["fd_withheld"]
    assert f"{status['fd_withheld']} CAN FD frames withheld" in format_summary(summary)
    assert db.get_message_by_name("LeftLeg_JointStates").frame_id in fd_ids


def test_the_classic_robots_are_served_as_before():
    service = Service(robot="biped15", port=0)
    assert service.world.bus.data_bitrate_bps is None and service.fd_note is None
    service.world.bus.attach("brain").send(Frame(0x001, bytes([1, 0])))
    service.world.scheduler.run_until(20 * MS)
    assert service.summary()["server"]["fd_withheld"] == 0


def test_the_fd_robot_at_another_nominal_rate_is_a_one_line_error():
    with pytest.raises(ValueError) as info:
        Service(robot="biped15_fd", port=0, bitrate=500_000)
    assert str(info.value) == ("--robot biped15_fd: robot biped15_fd: needs a 1000000 bit/s bus, "
                               "hil0 runs at 500000 bit/s")
