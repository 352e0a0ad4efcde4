"""Defaults of the bench's network face, in a module with no imports, so that the ``hil`` command
can show them in its help without loading the server."""

DEFAULT_HOST = "127.0.0.1"   # loopback only unless the user allows remote clients
DEFAULT_PORT = 29536         # linux-can/socketcand's default port
TIMESTAMPS = ("epoch", "sim")  # frame timestamps the server writes: wall-clock epoch seconds, or simulated
