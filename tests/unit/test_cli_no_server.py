"""``-i socketcand`` with no server listening: one line at once, exit 2 (python-can's client
retries for 10 s and logs every attempt: 170,118 lines of 'Failed to connect to server')."""
import socket
import subprocess
import sys
from pathlib import Path

import pytest


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("command", [["bench", "status"], ["brain"]])
def test_no_socketcand_server_is_one_line_and_exit_2(command):
    port = _free_port()
    proc = subprocess.run([sys.executable, "-m", "hil", *command, "-i", "socketcand", "-c", "hil0",
                           "--bus-kwargs", "host=127.0.0.1", f"port={port}"],
                          capture_output=True, text=True, timeout=120, cwd=Path(__file__).parents[2])
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr[:2000]
    assert f"no server at 127.0.0.1:{port}" in lines[0] and "hil serve" in lines[0]
