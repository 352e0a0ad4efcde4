"""Plots a person can read: legends beside the traces (not over them), each commanded/delivered
torque pair in one colour (dashed = commanded), the fitness axis fitted to the data with whole
generation numbers, the sweep's -3 dB line labelled."""
from types import SimpleNamespace

import numpy as np


def _run_trace(n=2000):
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(0)
    return SimpleNamespace(n=n, t=t, leg_deg=np.c_[0.1 * np.sin(t), 10 + 0.2 * np.sin(3 * t)],
                           tau_cmd=rng.normal(size=(n, 2)), tau_joint=rng.normal(size=(n, 2)) - 5,
                           forces=25 + rng.normal(size=(n, 4)))


def test_hil_run_plot_keeps_legends_off_the_traces_and_pairs_torques_by_colour():
    from matplotlib.colors import to_rgb

    from hil.experiments.posture_run import run_figure
    plt, fig = run_figure(_run_trace(), (0.0, 10.0), "t")
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            legend = ax.get_legend()
            assert legend.get_window_extent(renderer).x0 >= ax.get_window_extent(renderer).x1
        torque_axes = [ax for ax in fig.axes if ax.get_ylabel().startswith("tau_")]
        assert len(torque_axes) == 2
        for ax in torque_axes:
            by_label = {line.get_label(): line for line in ax.get_lines()}
            (cmd,) = [v for k, v in by_label.items() if "commanded" in k]
            (got,) = [v for k, v in by_label.items() if "at the ankle" in k]
            assert to_rgb(cmd.get_color()) == to_rgb(got.get_color())
            assert cmd.get_linestyle() == "--" and got.get_linestyle() == "-"
    finally:
        plt.close(fig)


def test_fitness_plot_fits_the_data_and_counts_whole_generations():
    from hil.plots import fitness_figure, plt
    history = [{"generation": g, "best": 0.36 + 0.03 * g, "mean": 0.19 + 0.08 * g} for g in range(3)]
    fig = fitness_figure(history, "t")
    try:
        ax = fig.axes[0]
        lo, hi = ax.get_ylim()
        assert 0.15 < lo < 0.19 and 0.42 < hi < 0.46           # the data (0.19..0.42) with a margin
        ticks = [v for v in ax.get_xticks() if ax.get_xlim()[0] <= v <= ax.get_xlim()[1]]
        assert ticks == [1.0, 2.0, 3.0]
    finally:
        plt.close(fig)


def test_the_bode_plot_labels_the_minus_3_db_line():
    from hil.benchlib.plots import bode_figure
    result = {"joint": "LeftLeg_AnklePitch", "amplitude_deg": 1.0, "stopped": None,
              "points": [{"frequency_hz": f, "gain_db": g, "phase_deg": p}
                         for f, g, p in ((4.0, -0.1, -10.0), (20.0, -1.6, -50.0))]}
    plt, fig = bode_figure(result)
    try:
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert "-3 dB (bandwidth)" in labels
    finally:
        plt.close(fig)
