"""PNG plots of the bench results (matplotlib, Agg backend: no display needed)."""
from __future__ import annotations


def _figure(rows: int, height_in: float):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(rows, 1, figsize=(7.5, height_in), sharex=True, squeeze=False)
    return plt, fig, [a[0] for a in axes]


def plot_step(result: dict, path: str) -> None:
    """Setpoint and response vs time (ms from the step), with the 2 % band and the metrics."""
    plt, fig, (ax,) = _figure(1, 4.2)
    tr = result["trace"]
    t_ms = [1e3 * t for t in tr["pre_t_s"] + tr["t_s"]]
    y = tr["pre_position_deg"] + tr["position_deg"]
    t0 = t_ms[0] if t_ms else 0.0
    t1 = t_ms[-1] if t_ms else 1.0
    sp0, sp1 = result["hold_deg"][result["joint"].split("_", 1)[1]], result["setpoint_deg"]
    ax.step([t0, 0.0, t1], [sp0, sp1, sp1], where="post", color="0.4", linestyle="--", label="setpoint")
    ax.plot(t_ms, y, ".-", markersize=2, linewidth=1, label="JointState position")
    final, span = result["final_deg"], abs(result["final_deg"] - result["initial_deg"])
    ax.axhspan(final - 0.02 * span, final + 0.02 * span, color="tab:green", alpha=0.15, label="2 % band")
    fmt = lambda v, unit, k=1.0: "n/a" if v is None else f"{v * k:.1f} {unit}"  # noqa: E731
    ax.set_title(f"{result['joint']} step {result['amplitude_deg']:+g} deg: rise {fmt(result['rise_time_s'], 'ms', 1e3)}, "
                 f"overshoot {fmt(result['overshoot_percent'], '%')}, settling {fmt(result['settling_time_s'], 'ms', 1e3)}, "
                 f"sse {result['steady_state_error_deg']:+.3f} deg", fontsize=9)
    ax.set_xlabel("time from step (ms)")
    ax.set_ylabel("angle (deg)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bode(result: dict, path: str) -> None:
    """Write ``bode_figure(result)`` to ``path``."""
    plt, fig = bode_figure(result)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bode_figure(result: dict):
    """(pyplot, figure): gain (dB) and phase (deg) vs frequency (log axis) over the planned range,
    the -3 dB line labelled, and where and why the sweep stopped when an MCU FAULT ended it."""
    from matplotlib.ticker import FuncFormatter
    plt, fig, (ax_g, ax_p) = _figure(2, 5.5)
    f = [p["frequency_hz"] for p in result["points"]]
    ax_g.semilogx(f, [p["gain_db"] for p in result["points"]], "o-", label="measured")
    ax_g.axhline(-3.0, color="0.5", linestyle=":", linewidth=1, label="-3 dB (bandwidth)")
    ax_g.set_ylabel("gain (dB)")
    ax_g.set_title(f"{result['joint']} position response, {result['amplitude_deg']:g} deg sines", fontsize=10)
    ax_p.semilogx(f, [p["phase_deg"] for p in result["points"]], "o-", color="tab:orange")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    planned = result.get("planned_frequencies_hz") or f
    if planned:
        ax_p.set_xlim(min(planned) / 1.15, max(planned) * 1.15)
    stopped = result.get("stopped")
    if stopped is not None:
        why = f"{stopped['node']} FAULT ({', '.join(stopped['faults']) or 'no fault flag'})"
        for ax in (ax_g, ax_p):
            ax.axvline(stopped["frequency_hz"], color="tab:red", linestyle="--", linewidth=1)
        ax_g.annotate(f"stopped at {stopped['frequency_hz']:.3g} Hz:\n{why}", xy=(stopped["frequency_hz"], 0.5),
                      xycoords=("data", "axes fraction"), xytext=(-6, 0), textcoords="offset points",
                      ha="right", va="center", color="tab:red", fontsize=8)
    for ax in (ax_g, ax_p):
        ax.grid(True, which="both", alpha=0.3)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: f"{v:g}" if f"{v:g}"[0] in "25" else ""))
    ax_g.set_ylim(min([-4.0] + [p["gain_db"] - 1.0 for p in result["points"]]),
                  max([1.0] + [p["gain_db"] + 1.0 for p in result["points"]]))
    ax_g.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return plt, fig
