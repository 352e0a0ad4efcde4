"""The socketcand server and CAN FD: raw mode carries classic frames only (as socketcand and
python-can's client do), so FD frames are withheld from raw clients and counted, never sent as
something python-can would misread as a classic frame."""
import asyncio

from hil.bus import FdFrame, Frame, SimBus
from hil.clock import Scheduler
from hil.realtime import RealtimeRunner
from hil.socketcand import SocketcandServer, _Client


class FakeTransport:
    def __init__(self):
        self.written = b""

    def write(self, data):
        self.written += data

    def get_extra_info(self, name):
        return None

    def get_write_buffer_size(self):
        return 0

    def pause_reading(self):
        pass

    def resume_reading(self):
        pass

    def is_closing(self):
        return False

    def close(self):
        pass


def test_fd_frames_are_withheld_from_raw_clients_and_counted():
    async def run():
        scheduler = Scheduler()
        bus = SimBus(scheduler, 1_000_000, data_bitrate_bps=5_000_000)
        server = SocketcandServer(bus, RealtimeRunner(scheduler), handshake_grace_s=0.0, timestamps="sim")
        client = _Client(server)
        transport = FakeTransport()
        client.connection_made(transport)
        client.data_received(b"< open hil0 >< rawmode >")
        await asyncio.sleep(0.01)
        mcu = bus.attach("mcu")
        mcu.send(FdFrame(0x123, bytes(range(16)), bitrate_switch=True))
        mcu.send(Frame(0x124, b"\x01\x02"))
        scheduler.run_until(1_000_000)
        await asyncio.sleep(0.01)
        client.data_received(b"< sendfd 125 12 0 0 0 0 0 0 0 0 0 0 0 0 >")
        await asyncio.sleep(0.01)
        return transport.written.decode(), client.status()

    written, status = asyncio.run(run())
    fd = FdFrame(0x123, bytes(range(16)), bitrate_switch=True)
    nominal, data = fd.phase_bits()
    classic_end_ns = nominal * 1000 + data * 200 + (Frame(0x124, b"\x01\x02").bit_length() - 3) * 1000
    frames = [e.lstrip() + ">" for e in written.split(">") if "frame" in e]   # elements may be space-padded
    assert frames == [f"< frame 124 0.{classic_end_ns // 1000:06d} 0102 >"]   # the FD frame is not among them
    assert status["fd_withheld"] == 1 and status["frames_out"] == 1
    assert "unknown command 'sendfd'" in written and status["bad_input"] == 1
