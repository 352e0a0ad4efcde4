"""``hil foot``: the paper's strain-gauge foot sensor (§3.2, eq. 9-10, Fig. 6).

    hil foot calibrate DATA.csv [--json]          least-squares T from calibration data
    hil foot make-calibration-data OUT.csv [--seed N] [--ideal-sensor] [--samples-averaged N]
    hil foot step [--plot PNG] [--json] [--seed N] [--mounting-artifact] [--ideal-sensor] [--cutoff-hz F]

Calibration CSV header: ``Fz_N,Mx_Nm,My_Nm,s1,s2,s3`` (applied load, then the three gauge readings,
e.g. averaged ADC counts); lines starting with '#' are ignored.
"""
from __future__ import annotations

import json

from hil.cli import CliError, example

# sim.foot_sensor (scipy.signal) is imported by the actions that use it, not at start.

ROWS = ("Fz_N", "Mx_Nm", "My_Nm")
EXAMPLE_CSV = "cal.csv"
MAKE_DATA_HINT = (f"no calibration data at hand? `hil foot make-calibration-data {EXAMPLE_CSV}` writes one from the "
                  "sensor model (dead weights on the as-built sensor)")


def add_subparser(subparsers) -> None:
    parser = subparsers.add_parser(
        "foot",
        help="strain-gauge foot sensor: calibrate T, reproduce the paper's Fig. 6 step",
        description=__doc__,
        **example(f"hil foot make-calibration-data {EXAMPLE_CSV} && hil foot calibrate {EXAMPLE_CSV}",
                  "hil foot step --plot fig6.png"),
    )
    sub = parser.add_subparsers(dest="foot_command", metavar="ACTION")
    sub.required = True

    cal = sub.add_parser("calibrate", help="fit the affine T (M = T s + b) to calibration data by least squares",
                         description="Fit the affine T (M = T s + b) to a calibration CSV by least squares. "
                                     "The CSV is measured dead-weight data (header Fz_N,Mx_Nm,My_Nm,s1,s2,s3) "
                                     "or the synthetic data `hil foot make-calibration-data` writes.",
                         **example(f"hil foot make-calibration-data {EXAMPLE_CSV}", f"hil foot calibrate {EXAMPLE_CSV}",
                                   note="the first makes the CSV"))
    cal.add_argument("data", help="calibration CSV (header Fz_N,Mx_Nm,My_Nm,s1,s2,s3; `hil foot "
                                  "make-calibration-data FILE` writes one)")
    cal.add_argument("--json", action="store_true", help="machine-readable output")

    make = sub.add_parser("make-calibration-data", help="write synthetic dead-weight calibration data from the sensor model",
                          **example(f"hil foot make-calibration-data {EXAMPLE_CSV} --seed 1"))
    make.add_argument("out", help="output CSV path")
    make.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    make.add_argument("--ideal-sensor", action="store_true", help="ideal gauges (default: the as-built sensor with placement/gain errors)")
    make.add_argument("--samples-averaged", type=int, default=64, help="ADC samples averaged per load (default 64)")

    step = sub.add_parser("step", help="one slow step of a 90 kg man on the sensor (paper Fig. 6)",
                          **example("hil foot step --plot fig6.png"))
    step.add_argument("--plot", metavar="PNG", help="write the two panels of Fig. 6 (torques, vertical force)")
    step.add_argument("--json", action="store_true", help="machine-readable summary")
    step.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    step.add_argument("--mounting-artifact", action="store_true", help="add the mounting-tension artifact (paper §3.2)")
    step.add_argument("--ideal-sensor", action="store_true", help="ideal gauges (default: the as-built sensor)")
    step.add_argument("--cutoff-hz", type=float, default=20.0, help="low-pass cut-off (default 20 Hz)")

    parser.set_defaults(func=_do_foot)


def _do_foot(args) -> int:
    actions = {"calibrate": _calibrate, "make-calibration-data": _make_calibration_data, "step": _step}
    return actions[args.foot_command](args)


def _sensor(args):
    from sim.foot_sensor import CylinderSensorParams
    return CylinderSensorParams() if args.ideal_sensor else CylinderSensorParams.as_built()


def _calibrate(args) -> int:
    from sim.foot_sensor import fit_calibration, read_calibration_csv
    try:
        loads, readings = read_calibration_csv(args.data)
    except FileNotFoundError:
        raise CliError(f"{args.data}: no such file; {MAKE_DATA_HINT}") from None
    except UnicodeDecodeError:
        raise CliError(f"{args.data}: not a text CSV file; {MAKE_DATA_HINT}") from None
    except ValueError as exc:
        raise CliError(f"{exc}; {MAKE_DATA_HINT}") from None
    fit = fit_calibration(loads, readings)
    if args.json:
        print(json.dumps(fit.to_dict(), indent=2))
        return 0
    t, b = fit.calibration.matrix, fit.calibration.offset
    print(f"T ({fit.n_samples} samples, M = T s + b):")
    print(f"{'':>7} {'s1':>13} {'s2':>13} {'s3':>13} {'b':>13}")
    for name, row, off in zip(ROWS, t, b):
        print(f"{name:>7} " + " ".join(f"{v:13.6g}" for v in row) + f" {off:13.6g}")
    print("residual rms:   " + ", ".join(f"{n} {v:.4g}" for n, v in zip(ROWS, fit.residual_rms)))
    print("max |residual|: " + ", ".join(f"{n} {v:.4g}" for n, v in zip(ROWS, fit.max_abs_residual)))
    print(f"condition number {fit.condition_number:.4g} (design [s1 s2 s3 1], columns equilibrated); "
          f"loads {fit.loads_condition_number:.4g}; rank {fit.rank}")
    return 0


def _make_calibration_data(args) -> int:
    import numpy as np

    from sim.foot_sensor import make_calibration_data, write_calibration_csv
    if args.samples_averaged < 1:
        raise CliError(f"--samples-averaged must be >= 1, got {args.samples_averaged}")
    loads, readings = make_calibration_data(_sensor(args), np.random.default_rng(args.seed), samples_averaged=args.samples_averaged)
    write_calibration_csv(args.out, loads, readings)
    print(f"wrote {len(loads)} calibration samples to {args.out}")
    return 0


def _step(args) -> int:
    from sim.foot_sensor import LowPassParams, StepParams, simulate_step
    step = StepParams(mounting_artifact=args.mounting_artifact)
    try:
        lp = LowPassParams(cutoff_hz=args.cutoff_hz, sample_rate_hz=step.sample_rate_hz)
    except ValueError as exc:
        raise CliError(f"--cutoff-hz: {exc}") from None
    result = simulate_step(step, _sensor(args), lp, seed=args.seed)
    summary = result.summary()
    if args.plot:
        _plot(result, args.plot)
        summary["plot"] = args.plot
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"one slow step, {step.body_mass_kg:g} kg (BW {summary['body_weight_n']:.1f} N), stance {step.stance_duration_s:g} s")
    print(f"Fz peaks {summary['first_peak_fz_bw']:.3f} BW at {summary['first_peak_stance_fraction']:.0%} and "
          f"{summary['second_peak_fz_bw']:.3f} BW at {summary['second_peak_stance_fraction']:.0%} of stance, "
          f"valley {summary['valley_fz_bw']:.3f} BW")
    print(f"peak |My| {summary['peak_abs_my_nm']:.2f} Nm, peak |Mx| {summary['peak_abs_mx_nm']:.2f} Nm")
    print(f"raw noise: Fz {summary['raw_noise_rms']['Fz_N']:.1f} N rms "
          f"({summary['raw_noise_relative_to_peak']['Fz']:.1%} of peak), My {summary['raw_noise_rms']['My_Nm']:.3f} Nm rms "
          f"({summary['raw_noise_relative_to_peak']['My']:.2%} of peak)")
    print(f"eq. 10 T (nominal geometry, tared): peak Fz {summary['analytic_T_peak_fz_bw']:.3f} BW, "
          f"peak |My| {summary['analytic_T_peak_abs_my_nm']:.2f} Nm")
    print(f"mean Fz after the step {summary['post_step_mean_fz_n']:.1f} N"
          + (" (mounting-tension artifact on)" if args.mounting_artifact else ""))
    if args.plot:
        print(f"wrote {args.plot}")
    return 0


def _plot(result, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t_s
    fig, (ax_m, ax_f) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for col, name, colour in ((1, "Mx", "tab:orange"), (2, "My", "tab:blue")):
        ax_m.plot(t, result.raw_loads[:, col], color=colour, alpha=0.25, lw=0.6)
        ax_m.plot(t, result.filtered_loads[:, col], color=colour, label=f"{name} (filtered)")
        ax_m.plot(t, result.true_loads[:, col], color="k", ls=":", lw=0.8)
    ax_m.set(title="Torques", xlabel="time [s]", ylabel="torque [Nm]")
    ax_m.legend()
    ax_f.plot(t, result.raw_loads[:, 0], color="tab:green", alpha=0.25, lw=0.6, label="Fz raw")
    ax_f.plot(t, result.filtered_loads[:, 0], color="tab:green", label="Fz (filtered)")
    ax_f.plot(t, result.true_loads[:, 0], color="k", ls=":", lw=0.8, label="applied")
    ax_f.axhline(result.params.body_weight_n, color="grey", lw=0.6, ls="--", label="body weight")
    ax_f.set(title="Vertical force", xlabel="time [s]", ylabel="force [N]")
    ax_f.legend()
    fig.suptitle("One slow step of a 90 kg man on the strain-gauge sensor (cf. paper Fig. 6)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
