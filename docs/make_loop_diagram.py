"""Draw docs/img/loop.png: the hardware-in-the-loop cycle of ``hil run``, as boxes and arrows.

    python docs/make_loop_diagram.py [OUT.png]
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

BOXES = (   # (x, y, w, h, title, detail, colour)
    (0.3, 6.0, 3.6, 1.5, "Brain (PC)", "hil/brain: CTRNN posture controller,\na python-can program", "#dbe9f6"),
    (4.7, 6.0, 4.2, 1.5, "CAN bus, 1 Mbit/s", "hil/bus: bit-exact frame times,\narbitration, errors\n"
     "hilsim | socketcand | vcan0 | adapter", "#fde9c9"),
    (9.7, 6.0, 5.1, 1.5, "MCU firmware", "mcu_emulator: state machine, watchdog,\n1 kHz position, 10 kHz current loop",
     "#e2f0d9"),
    (12.2, 3.2, 2.6, 1.6, "drive (PDU)", "pdu_model: LMD18200\n-> DC motor -> gearbox\n-> lead screw", "#e2f0d9"),
    (9.7, 3.2, 2.3, 1.6, "sensors, ADC", "ankle pots, current\nsense, foot corner\nload cells", "#e2f0d9"),
    (9.7, 0.4, 5.1, 1.6, "robot plant", "sim: the paper's posture model (eq. 1-6)\nor the 15-DOF MuJoCo biped",
     "#eadcf0"),
)
ARROWS = (   # (start, end, label, label offset)
    ((3.9, 7.0), (4.7, 7.0), "setpoints,\nNMT, Sync", (0.0, 0.8)),
    ((8.9, 7.0), (9.7, 7.0), "", (0, 0)),
    ((13.5, 6.0), (13.5, 4.8), "PWM, DIR,\nBRAKE", (0.75, 0.0)),
    ((13.5, 3.2), (13.5, 2.0), "joint\ntorque", (0.65, 0.0)),
    ((10.85, 2.0), (10.85, 3.2), "angles,\nforces", (-0.75, 0.0)),
    ((10.85, 4.8), (10.85, 6.0), "ADC\ncounts", (-0.7, 0.0)),
    ((9.7, 6.5), (8.9, 6.5), "", (0, 0)),
    ((4.7, 6.5), (3.9, 6.5), "joint state,\ncorner forces,\nStatus", (0.0, -1.0)),
)


def draw(path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(11, 6.2))
    ax.set_xlim(0, 15)
    ax.set_ylim(0, 8.4)
    ax.axis("off")
    for x, y, w, h, title, detail, colour in BOXES:
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.05,rounding_size=0.15",
                                    facecolor=colour, edgecolor="0.3"))
        ax.text(x + w / 2, y + h - 0.3, title, ha="center", va="center", fontsize=11, weight="bold")
        ax.text(x + w / 2, y + h / 2 - 0.2, detail, ha="center", va="center", fontsize=8.5)
    for start, end, label, (dx, dy) in ARROWS:
        ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=16, lw=1.4, color="0.25"))
        if label:
            ax.text((start[0] + end[0]) / 2 + dx, (start[1] + end[1]) / 2 + dy, label, ha="center",
                    va="center", fontsize=8.5, color="0.2")
    ax.text(7.5, 8.15, "hil run: the loop closes every 1 ms, in simulated time (lockstep) or paced to the "
            "wall clock (hil serve)", ha="center", va="center", fontsize=10, style="italic")
    ax.text(4.4, 2.6, "emulated in software: the firmware, the drive and\nthe sensors a real bench has, "
            "deterministic for a seed;\nthe Brain's side is any python-can program, and the\nsame "
            "program drives the real robot on a real adapter", ha="center", va="center", fontsize=9,
            color="0.35")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent / "img" / "loop.png"
    print(f"wrote {draw(out)}")
