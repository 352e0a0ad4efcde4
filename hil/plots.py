"""PNG plots of evolution runs (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def fitness_y_limits(values, margin_fraction: float = 0.1, min_span: float = 0.02) -> tuple[float, float]:
    """Y limits around the data with a margin (a tenth of the span, at least ``min_span``),
    inside 0..1 where the data allow (fitness is a fraction of the episode)."""
    lo, hi = min(values), max(values)
    span = max(hi - lo, min_span)
    lo, hi = lo - margin_fraction * span, hi + margin_fraction * span
    return max(lo, 0.0) if min(values) >= 0.0 else lo, min(hi, 1.0) if max(values) <= 1.0 else hi


def fitness_figure(history: list[dict], title: str):
    """The figure: best and mean fitness per generation, y autoscaled to the data with a margin,
    whole-number generation ticks (and the mean neuron count for ctrnn-var)."""
    from matplotlib.ticker import MaxNLocator
    gens = [row["generation"] + 1 for row in history]
    fig, ax = plt.subplots(figsize=(7, 4.4))
    ax.plot(gens, [row["best"] for row in history], marker="o" if len(gens) < 30 else None, label="best")
    ax.plot(gens, [row["mean"] for row in history], marker="o" if len(gens) < 30 else None, label="mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (1 = exact posture, whole episode)")
    if history:
        ax.set_ylim(*fitness_y_limits([row[k] for row in history for k in ("best", "mean")]))
        ax.set_xlim(0.5, max(gens) + 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    ax.set_title(title)
    handles, labels = ax.get_legend_handles_labels()
    if history and "neurons_mean" in history[0]:
        ax2 = ax.twinx()
        ax2.plot(gens, [row["neurons_mean"] for row in history], color="tab:green", ls="--",
                 label="mean neurons")
        ax2.set_ylabel("neurons")
        more_handles, more_labels = ax2.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    # one legend for both axes, below the plot, where it covers no trace
    ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=len(labels),
              frameon=False)
    fig.tight_layout()
    return fig


def plot_fitness_curve(history: list[dict], path: str | Path, title: str) -> Path:
    """Write ``fitness_figure`` to ``path``."""
    fig = fitness_figure(history, title)
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
