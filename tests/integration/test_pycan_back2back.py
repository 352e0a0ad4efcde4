"""python-can's back-to-back tests against ``hilsim``.

Two ways, as python-can's own suite reruns one test class on several interfaces:

- ``PYTHON_CAN_TEST_DIR`` set to the ``test/`` directory of a python-can source distribution
  (``pip download --no-deps --no-binary :all: python-can==4.6.1``, unpacked): its
  ``Back2BackTestCase`` is subclassed with ``INTERFACE_* = "hilsim"`` and run as it stands. Its two
  wall-clock tests (``test_timestamp``, ``test_timestamp_is_absolute``) compare timestamps with
  ``time.time()`` and cannot hold on a simulated clock: they are expected to fail and marked so.
- Always: the two FD tests written out here (same bus settings, same messages, same checks, both
  directions), since the sdist's test files are not installed with python-can.
"""
import importlib.util
import os
import pathlib
import sys

import can
import pytest

from hil.world import drop_world

BITRATE = 500_000
TIMEOUT_S = 0.1
CHANNEL = "back2back"
WALL_CLOCK_TESTS = ("test_timestamp", "test_timestamp_is_absolute")


@pytest.fixture
def bus_pair():
    buses = [can.Bus(interface="hilsim", channel=CHANNEL, bitrate=BITRATE, fd=True, single_handle=True)
             for _ in range(2)]
    yield buses
    for b in buses:
        b.shutdown()
    drop_world(CHANNEL)


def check_received(received: can.Message | None, sent: can.Message) -> None:
    assert received is not None
    for field in ("arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
                  "bitrate_switch", "dlc"):
        assert getattr(received, field) == getattr(sent, field), field
    assert list(received.data) == list(sent.data)


def send_both_ways(bus1: can.BusABC, bus2: can.BusABC, msg: can.Message) -> None:
    bus1.send(msg)
    check_received(bus2.recv(TIMEOUT_S), msg)
    assert bus1.recv(0) is None              # a bus does not hear its own frames
    msg.arbitration_id += 1
    bus2.send(msg)
    assert bus2.recv(0) is None
    check_received(bus1.recv(TIMEOUT_S), msg)


def test_fd_message(bus_pair):
    send_both_ways(*bus_pair, can.Message(is_fd=True, is_extended_id=True, arbitration_id=0x56789,
                                          data=[0xFF] * 64))


def test_fd_message_with_brs(bus_pair):
    send_both_ways(*bus_pair, can.Message(is_fd=True, bitrate_switch=True, is_extended_id=True,
                                          arbitration_id=0x98765, data=[0xFF] * 48))


def _load_python_can_back2back():
    test_dir = os.environ.get("PYTHON_CAN_TEST_DIR")
    if not test_dir:
        return None
    path = pathlib.Path(test_dir)
    spec = importlib.util.spec_from_file_location("python_can_sdist_tests", path / "__init__.py",
                                                  submodule_search_locations=[str(path)])
    package = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = package
    spec.loader.exec_module(package)
    return importlib.import_module(f"{spec.name}.back2back_test")


_back2back = _load_python_can_back2back()

if _back2back is not None:
    class TestPythonCanBack2BackOnHilsim(_back2back.Back2BackTestCase):
        INTERFACE_1 = INTERFACE_2 = "hilsim"
        CHANNEL_1 = CHANNEL_2 = CHANNEL

        def tearDown(self):
            super().tearDown()
            drop_world(CHANNEL)

    for _name in WALL_CLOCK_TESTS:
        setattr(TestPythonCanBack2BackOnHilsim, _name,
                pytest.mark.xfail(reason="compares with the wall clock; hilsim stamps simulated time",
                                  strict=True)(getattr(_back2back.Back2BackTestCase, _name)))
