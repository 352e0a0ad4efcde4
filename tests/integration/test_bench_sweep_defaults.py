"""The default ``hil bench sweep`` runs to the end on both bundled robots' default joint (it
faulted with Overcurrent at 6.3 Hz on posture_leg: the 2 Hz start made it outlast the ~2.4 s the
position-held leg stays up), and a sweep that an MCU FAULT stopped says where and why on its plot."""
import json

import pytest

from hil.cli import main
from hil.world import get_world

from _bench_helpers import FirstOrderMcu


@pytest.mark.parametrize("robot", ["posture_leg", "biped15"])
def test_the_default_sweep_runs_to_the_end(capsys, robot):
    rc = main(["bench", "sweep", "--robot", robot, "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    r = json.loads(out)
    assert r["joint"] == "LeftLeg_AnklePitch" and r["aborted"] is None and r["stopped"] is None
    assert [round(p["frequency_hz"], 3) for p in r["points"]] == [4.0, 5.981, 8.944, 13.375, 20.0]


def test_the_plot_of_a_stopped_sweep_marks_the_stop_and_names_the_fault(capsys, tmp_path):
    from hil.benchlib.plots import bode_figure
    FirstOrderMcu(get_world("stopplot0"), tau_s=0.02, overcurrent_at_s=1.8)
    rc = main(["bench", "sweep", "-i", "hilsim", "-c", "stopplot0", "--joint", "LeftLeg_AnklePitch",
               "--f-min-hz", "2", "--f-max-hz", "8", "--points", "3", "--period-ms", "1", "--json",
               "--plot", str(tmp_path / "bode.png")])
    r = json.loads(capsys.readouterr().out)
    assert rc == 1 and r["stopped"] == {"frequency_hz": pytest.approx(4.0, rel=1e-12), "node": "MCU_LEFT_LEG",
                                        "faults": ["Overcurrent"]}
    assert (tmp_path / "bode.png").stat().st_size > 0
    plt, fig = bode_figure(r)
    try:
        gain = fig.axes[0]
        texts = [t.get_text() for t in gain.texts]
        assert texts == ["stopped at 4 Hz:\nMCU_LEFT_LEG FAULT (Overcurrent)"]
        assert [t.get_text() for t in gain.get_legend().get_texts()] == ["measured", "-3 dB (bandwidth)"]
        assert gain.get_xlim()[1] > 8.0            # the planned range, not only the points measured
    finally:
        plt.close(fig)
