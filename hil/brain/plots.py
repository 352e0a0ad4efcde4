"""PNG plots of evolution runs (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_fitness_curve(history: list[dict], path: str | Path, title: str) -> Path:
    """Best and mean fitness per generation (and the mean neuron count for ctrnn-var)."""
    gens = [row["generation"] + 1 for row in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(gens, [row["best"] for row in history], label="best")
    ax.plot(gens, [row["mean"] for row in history], label="mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (1 = exact posture for the whole episode)")
    ax.set_ylim(0.0, 1.0)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    if history and "neurons_mean" in history[0]:
        ax2 = ax.twinx()
        ax2.plot(gens, [row["neurons_mean"] for row in history], color="tab:green", ls="--",
                 label="mean neurons")
        ax2.set_ylabel("neurons")
        ax2.legend(loc="lower right")
    ax.legend(loc="upper left")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
