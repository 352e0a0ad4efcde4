"""The pieces of ``hil bench``: joints and frames from the DBC, the periodic send/receive loop on
an injectable clock, opening any python-can bus, response metrics and plots.

- ``protocol``: ``Joint``/``joints(db)``/``find_joint``, frame builders (Nmt, Sync, Setpoint,
  SDO), JointState/Status decoding. Pure: cantools only.
- ``metrics``: step metrics (rise 10-90 %, overshoot, 2 % settling, steady-state error) and sine
  fitting for the frequency response. Pure: numpy only.
- ``loop``: ``BenchLoop`` — "send the periodic frames due, then recv until the next send time",
  on a ``Clock`` (simulated time for hilsim, ``time.monotonic`` otherwise).
- ``busopen``: python-can CLI flags (-i/-c/-b/--bus-kwargs) and the in-process default robot.
- ``runs``: the bench procedures (step, sweep, sniff, status) returning plain dicts.
"""
