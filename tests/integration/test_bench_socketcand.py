"""``hil bench`` over python-can's socketcand client against ``hil serve`` (realtime, loopback):
the same bench code paced by the wall clock instead of simulated time."""
import json
import math

import pytest

from hil.cli import main

from _bench_helpers import FirstOrderMcu
from _socketcand_helpers import require_realtime, served, wait_for

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(90)]


def _bus_args(port):
    return ["-i", "socketcand", "-c", "hil0", "--bus-kwargs", "host=127.0.0.1", f"port={port}"]


def test_status_over_socketcand_shows_the_served_leg_mcu_operational_after_start(capsys):
    with served(robot="posture_leg") as ts:
        require_realtime(ts)
        rc = main(["bench", "status", "--start", "--duration", "2.0", "--json", *_bus_args(ts.port)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    r = json.loads(out)
    assert r["bus"] == "socketcand hil0"
    left = r["nodes"]["MCU_LEFT_LEG"]
    gap_ms = r["loop"]["max_sync_gap_ms"]
    if left["status"]["state"] == "FAULT" and "Watchdog" in left["status"]["faults"] and gap_ms >= 50.0:
        # this process was held up longer than the MCU's 50 ms watchdog between two of its Syncs
        # (the bench measured it): the MCU's FAULT is then the right reaction, not a bench error
        pytest.skip(f"the bench's Syncs were {gap_ms:.1f} ms apart once (watchdog 50 ms): FAULT is correct")
    assert left["status"]["state"] == "OPERATIONAL", (left["status"]["faults"], left["state_changes"], left["counters"])
    assert [c["state"] for c in left["state_changes"]][-1] == "OPERATIONAL"


def test_step_over_socketcand_measures_the_first_order_joint(capsys):
    tau = 0.02
    fakes = []
    with served(heartbeat=False, setup=lambda world: fakes.append(FirstOrderMcu(world, tau_s=tau))) as ts:
        require_realtime(ts)
        before = ts.call(ts.service.runner.report)
        rc = main(["bench", "step", "--joint", "LeftLeg_AnklePitch", "--amplitude-deg", "40", "--hold-s", "0.3",
                   "--period-ms", "1", "--json", *_bus_args(ts.port)])
        after = ts.call(ts.service.runner.report)
        wait_for(lambda: fakes[0].state == 1, timeout_s=10.0)   # the last frames cross the loopback
    out, err = capsys.readouterr()
    held_up = [line for line in err.splitlines() if "after the previous one" in line]
    if rc != 0 and held_up:
        # The bench said at once that its frames stopped coming (this process or the server was
        # held up on the machine): too few samples in the step window to measure, by its own report.
        pytest.skip(f"the bench was held up during the step and said so: {held_up[0]}")
    assert rc == 0, err
    r = json.loads(out)
    late = after.late_events - before.late_events
    rise_exact = r["rise_time_s"] == pytest.approx(tau * math.log(9.0), abs=1.5e-3)
    if late and not rise_exact:
        # The bench puts its step instant on the timestamps' axis through the least latency seen,
        # which assumes the served bus on time: a server running late at the step moves the
        # instant later and cuts the first samples of the rise (28.8 ms instead of 43.9 ms with
        # the server ~17 ms late). Skip only when the rise is off and the server was late.
        pytest.skip(f"rise time {r['rise_time_s'] * 1e3:.1f} ms: the served bus ran {late} of "
                    f"{after.events - before.events} events later than {after.tolerance_ns / 1e6:g} ms "
                    f"during the step, so the step instant is not exact")
    # Rise time uses only the server's frame timestamps (simulated time, paced in realtime).
    assert r["rise_time_s"] == pytest.approx(tau * math.log(9.0), abs=1.5e-3)
    # Settling counts from the step instant, put on the timestamps' axis through the clock offset
    # at the best latency seen: a few ms of loopback jitter.
    assert tau * math.log(50.0) - 5e-3 < r["settling_time_s"] < tau * math.log(50.0) + 15e-3
    assert abs(r["steady_state_error_deg"]) <= 0.05
    fake = fakes[0]
    gaps = [b - a for a, b in zip(fake.sync_times_ns, fake.sync_times_ns[1:])]
    # the MCU watchdog (50 ms) was fed throughout — or, on a loaded machine where this process was
    # held up (70 ms once with a core burnt at load average 12), the bench said its sends were late
    assert max(gaps) < 50_000_000 or r["loop"]["late_ticks"] > 0
    assert [c for _, c, _ in fake.nmt_seen] == [1, 128] and fake.state == 1
