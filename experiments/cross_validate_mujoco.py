"""Cross-validate ride_jax against MuJoCo, as the paper validated MATLAB against ADAMS/View.

Prints a Table-3 style comparison of the natural frequencies (ride_jax's eigenproblem against
MuJoCo's linearisation of its own multibody model), a Table-4 style comparison of the steady-state
peaks of the paper's road test (80 km/h, 1 mm, 0.8 Hz sine, rear delayed by wheelbase / speed,
30 s; peaks over the last 10 s), and how the difference scales with MuJoCo's time step and
integrator. Writes the tables (text and JSON) and a figure overlaying the time histories to --out.

    python experiments/cross_validate_mujoco.py [--json] [--out DIR] [--timestep S]
        [--integrator RK4|implicitfast|implicit|Euler] [--vehicle FILE] [--no-study]

Needs the mujoco extra: pip install 'ride-jax[mujoco]'.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import ride_jax as rj  # noqa: E402

SPEED_KMH, AMPLITUDE, FREQUENCY_HZ, DURATION, STEADY_WINDOW = 80.0, 1e-3, 0.8, 30.0, 10.0
# Table-4 channels: name -> (label, unit shown, factor from SI).
PEAKS = {
    "head_acc": ("head acceleration", "m/s^2", 1.0),
    "seat_acc": ("seat acceleration", "m/s^2", 1.0),
    "bounce": ("bounce", "mm", 1e3),
    "pitch": ("pitch", "deg", 180 / np.pi),
    "roll": ("roll", "deg", 180 / np.pi),
}
# The paper's MATLAB vs ADAMS/View differences (Table 4), for scale.
PAPER_TABLE4 = {"head_acc": 0.1249, "seat_acc": 0.1185, "bounce": -0.1372, "pitch": 0.0788,
                "roll": 0.0625}  # fmt: skip
STUDY_STEPS = (4e-3, 2e-3, 1e-3, 5e-4)
STUDY_INTEGRATORS = ("RK4", "implicitfast")
STUDY_AMPLITUDES = (1e-3, 1e-2, 5e-2)  # m


def paper_road(
    vehicle: rj.Vehicle, t: np.ndarray, amplitude: float = AMPLITUDE
) -> tuple[np.ndarray, np.ndarray]:
    """Road displacement and velocity under the 4 wheels, (n, 4) each: rear delayed, flat before."""
    delay = float(vehicle.wheelbase) / (SPEED_KMH / 3.6)
    w = 2 * np.pi * FREQUENCY_HZ
    tau = t[:, None] - np.array([0.0, 0.0, delay, delay])
    on = tau >= 0.0
    return (
        np.where(on, amplitude * np.sin(w * tau), 0.0),
        np.where(on, amplitude * w * np.cos(w * tau), 0.0),
    )


def ride_jax_response(
    vehicle: rj.Vehicle, t: np.ndarray, amplitude: float = AMPLITUDE
) -> dict[str, np.ndarray]:
    """ride_jax's response (``ride_jax.simulate``) on the paper road at the uniform times ``t``.

    Simulated on a grid at most 0.125 ms fine and sampled at ``t``: ``simulate`` holds the input
    first-order (linear) between samples, an error of about (w dt)^2 / 12 on the sine (2e-6 at
    1 ms, 1e-8 at 0.125 ms), which would otherwise blur the MuJoCo time-step study.
    """
    dt = float(t[1] - t[0])
    sub = max(1, int(np.ceil(dt / 1.25e-4 - 1e-9)))
    res = rj.simulate(
        vehicle,
        rj.SineRoad(amplitude=amplitude, frequency_hz=FREQUENCY_HZ),
        speed=SPEED_KMH / 3.6,
        duration=float(t[-1]),
        dt=dt / sub,
        channels=list(PEAKS),
    )
    out = {name: np.asarray(y)[::sub] for name, y in res.channels.items()}
    if len(out["bounce"]) != len(t):
        raise ValueError(f"ride_jax returned {len(out['bounce'])} samples, expected {len(t)}")
    return out


def steady_peaks(t: np.ndarray, channels: dict[str, np.ndarray]) -> dict[str, float]:
    """max |y| over the last STEADY_WINDOW seconds, SI units."""
    window = t >= t[-1] - STEADY_WINDOW - 1e-9
    return {name: float(np.max(np.abs(channels[name][window]))) for name in PEAKS}


def compare_frequencies(vehicle: rj.Vehicle) -> list[dict]:
    ours = rj.modes(vehicle)
    theirs = rj.mujoco_modes(vehicle)
    by_label = {
        label: (f, zeta)
        for label, f, zeta in zip(
            theirs.labels, theirs.frequency_hz, theirs.damping_ratio, strict=True
        )
    }
    rows = []
    for label, f, zeta in zip(
        ours.labels, np.asarray(ours.frequency_hz), np.asarray(ours.damping_ratio), strict=True
    ):
        f_mj, zeta_mj = by_label[label]
        rows.append(
            dict(
                label=label,
                ride_jax_hz=float(f),
                mujoco_hz=float(f_mj),
                rel_error=float(f_mj / f - 1),
                ride_jax_damping_ratio=float(zeta),
                mujoco_damping_ratio=float(zeta_mj),
            )
        )
    return rows


def simulate_both(vehicle: rj.Vehicle, timestep: float, integrator: str):
    start = time.perf_counter()
    mj = rj.mujoco_simulate(
        vehicle, duration=DURATION, timestep=timestep, integrator=integrator, speed_kmh=SPEED_KMH
    )
    seconds = time.perf_counter() - start
    return mj, ride_jax_response(vehicle, mj.t), seconds


def compare_steady(mj, ref) -> dict[str, dict]:
    p_mj, p_rj = steady_peaks(mj.t, mj.channels), steady_peaks(mj.t, ref)
    out = {}
    for name, (label, unit, factor) in PEAKS.items():
        out[name] = dict(
            label=label,
            unit=unit,
            ride_jax=p_rj[name] * factor,
            mujoco=p_mj[name] * factor,
            rel_error=p_mj[name] / p_rj[name] - 1,
            paper_matlab_vs_adams=PAPER_TABLE4[name],
        )
    return out


def timestep_study(vehicle: rj.Vehicle) -> list[dict]:
    rows = []
    for integrator in STUDY_INTEGRATORS:
        for dt in STUDY_STEPS:
            mj, ref, seconds = simulate_both(vehicle, dt, integrator)
            steady = compare_steady(mj, ref)
            history = max(
                float(np.max(np.abs(mj.channels[c] - ref[c])) / np.max(np.abs(ref[c])))
                for c in PEAKS
            )
            rows.append(
                dict(
                    integrator=integrator,
                    timestep_s=dt,
                    max_peak_rel_error=max(abs(s["rel_error"]) for s in steady.values()),
                    max_history_error=history,
                    mujoco_seconds=seconds,
                )
            )
    return rows


def amplitude_study(vehicle: rj.Vehicle, timestep: float, integrator: str) -> list[dict]:
    """History error against road amplitude: MuJoCo's finite rotations vs small angles."""
    rows = []
    for amplitude in STUDY_AMPLITUDES:
        mj = rj.mujoco_simulate(
            vehicle, rj.SineRoad(amplitude=amplitude, frequency_hz=FREQUENCY_HZ),
            duration=10.0, timestep=timestep, integrator=integrator, speed_kmh=SPEED_KMH,
        )  # fmt: skip
        ref = ride_jax_response(vehicle, mj.t, amplitude)
        err = {
            c: float(np.max(np.abs(mj.channels[c] - ref[c])) / np.max(np.abs(ref[c])))
            for c in PEAKS
        }
        rows.append(
            dict(
                amplitude_m=amplitude,
                peak_pitch_deg=float(np.max(np.abs(ref["pitch"]))) * 180 / np.pi,
                history_error=err,
            )
        )
    return rows


def format_tables(result: dict) -> str:
    s = result["settings"]
    lines = [
        "Natural frequencies (Table 3 style): ride_jax eigenproblem vs MuJoCo linearisation",
        f"{'mode':<9}{'ride_jax Hz':>13}{'MuJoCo Hz':>13}{'diff':>11}"
        f"{'zeta rj':>10}{'zeta MJ':>10}",
    ]
    for r in result["frequencies"]:
        lines.append(
            f"{r['label']:<9}{r['ride_jax_hz']:>13.6f}{r['mujoco_hz']:>13.6f}"
            f"{100 * r['rel_error']:>10.2e}%{r['ride_jax_damping_ratio']:>10.5f}"
            f"{r['mujoco_damping_ratio']:>10.5f}"
        )
    lines += [
        "",
        f"Steady-state peaks (Table 4 style): {s['speed_kmh']:g} km/h, "
        f"{1e3 * s['amplitude_m']:g} mm, {s['frequency_hz']:g} Hz sine, max |y| over the last "
        f"{s['steady_window_s']:g} s of "
        f"{s['duration_s']:g} s; MuJoCo {s['integrator']}, dt = {1e3 * s['timestep_s']:g} ms",
        f"{'curve':<19}{'unit':>6}{'ride_jax':>12}{'MuJoCo':>12}{'error':>11}"
        f"{'paper MATLAB/ADAMS':>20}",
    ]
    for r in result["steady_state"].values():
        lines.append(
            f"{r['label']:<19}{r['unit']:>6}{r['ride_jax']:>12.5g}{r['mujoco']:>12.5g}"
            f"{100 * r['rel_error']:>10.2e}%{100 * r['paper_matlab_vs_adams']:>19.2f}%"
        )
    if result.get("timestep_study"):
        lines += [
            "",
            "Time-step study: worst steady-peak error and worst time-history error "
            "(max |MuJoCo - ride_jax| / max |ride_jax|) over the five curves",
            f"{'integrator':<14}{'dt ms':>7}{'peak error':>13}{'history error':>15}"
            f"{'MuJoCo s':>10}",
        ]
        for r in result["timestep_study"]:
            lines.append(
                f"{r['integrator']:<14}{1e3 * r['timestep_s']:>7g}{r['max_peak_rel_error']:>13.2e}"
                f"{r['max_history_error']:>15.2e}{r['mujoco_seconds']:>10.2f}"
            )
    if result.get("amplitude_study"):
        lines += [
            "",
            f"Amplitude study (first 10 s, dt = {1e3 * s['timestep_s']:g} ms): time-history error "
            "per curve; it grows as amplitude^2 where small angles stop holding",
            f"{'amplitude mm':<13}{'pitch deg':>10}" + "".join(f"{c:>10}" for c in PEAKS),
        ]
        for r in result["amplitude_study"]:
            lines.append(
                f"{1e3 * r['amplitude_m']:<13g}{r['peak_pitch_deg']:>10.3f}"
                + "".join(f"{r['history_error'][c]:>10.1e}" for c in PEAKS)
            )
    return "\n".join(lines) + "\n"


def _atomic(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def plot(mj, ref, path: Path, settings: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(PEAKS), 2, figsize=(12, 11), sharex="col", constrained_layout=True,
        gridspec_kw=dict(width_ratios=(3, 1)),
    )  # fmt: skip
    t = mj.t
    zoom = t >= t[-1] - 2.0
    every = max(1, int(round(0.04 / (t[1] - t[0]))))  # MuJoCo markers every 40 ms in the zoom
    for row, (name, (label, unit, factor)) in enumerate(PEAKS.items()):
        y_rj, y_mj = ref[name] * factor, mj.channels[name] * factor
        diff = np.max(np.abs(y_mj - y_rj))
        for col, sel in enumerate((slice(None), zoom)):
            ax = axes[row, col]
            ax.grid(True, alpha=0.3)
            ax.plot(t[sel], y_rj[sel], color="tab:blue", lw=1.4, label="ride_jax")
            if col == 0:
                ax.plot(t, y_mj, color="tab:orange", lw=1.0, ls="--", label="MuJoCo")
                ax.axvspan(t[-1] - STEADY_WINDOW, t[-1], color="grey", alpha=0.08, lw=0)
                ax.set_ylabel(f"{label}\n[{unit}]")
                ax.text(
                    0.99, 0.95, f"max |MuJoCo - ride_jax| = {diff:.2g} {unit}",
                    transform=ax.transAxes, ha="right", va="top", fontsize=8,
                )  # fmt: skip
            else:
                ts, ys = t[sel][::every], y_mj[sel][::every]
                ax.plot(ts, ys, "o", color="tab:orange", ms=3.5, mfc="none", label="MuJoCo")
    axes[0, 0].set_title(
        f"Paper road test: {settings['speed_kmh']:g} km/h, {1e3 * settings['amplitude_m']:g} mm "
        f"{settings['frequency_hz']:g} Hz sine (steady-state window shaded)"
    )
    axes[0, 1].set_title("last 2 s (MuJoCo every 40 ms)")
    handles = [*axes[0, 0].get_lines()[:2], axes[0, 1].get_lines()[1]]
    labels = ["ride_jax (linear model)", "MuJoCo (multibody), full run", "MuJoCo, zoom"]
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.suptitle(
        f"ride_jax vs MuJoCo ({settings['integrator']}, dt = {1e3 * settings['timestep_s']:g} ms)"
    )
    _atomic(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)


def run(vehicle: rj.Vehicle, *, timestep: float, integrator: str, study: bool) -> tuple:
    mj, ref, seconds = simulate_both(vehicle, timestep, integrator)
    settings = dict(
        speed_kmh=SPEED_KMH,
        amplitude_m=AMPLITUDE,
        frequency_hz=FREQUENCY_HZ,
        duration_s=DURATION,
        steady_window_s=STEADY_WINDOW,
        timestep_s=timestep,
        integrator=integrator,
        mujoco_seconds=seconds,
        ride_jax_side="ride_jax.simulate (dt <= 0.125 ms, sampled at the MuJoCo steps)",
        gravity="off (displacements about static equilibrium)",
    )
    result = dict(
        frequencies=compare_frequencies(vehicle),
        steady_state=compare_steady(mj, ref),
        timestep_study=timestep_study(vehicle) if study else [],
        amplitude_study=amplitude_study(vehicle, timestep, integrator) if study else [],
        settings=settings,
    )
    return result, mj, ref


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--out", default="ride_jax_results/mujoco", help="output folder (created)")
    parser.add_argument("--timestep", type=float, default=1e-3, help="MuJoCo time step, s")
    parser.add_argument("--integrator", default="RK4", help="MuJoCo integrator (default RK4)")
    parser.add_argument("--vehicle", help="vehicle file (TOML or JSON); default: the paper's")
    parser.add_argument("--no-study", action="store_true", help="skip the time-step study")
    args = parser.parse_args(argv)
    try:
        vehicle = rj.load_vehicle(args.vehicle) if args.vehicle else rj.paper_vehicle()
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        result, mj, ref = run(
            vehicle, timestep=args.timestep, integrator=args.integrator, study=not args.no_study
        )
        text = format_tables(result)
        blob = json.dumps(result, indent=2) + "\n"
        _atomic(out / "cross_validate_mujoco.txt", lambda tmp: Path(tmp).write_text(text))
        _atomic(out / "cross_validate_mujoco.json", lambda tmp: Path(tmp).write_text(blob))
        plot(mj, ref, out / "cross_validate_mujoco.png", result["settings"])
    except (ValueError, OSError) as err:
        print(f"cross_validate_mujoco: {err}", file=sys.stderr)
        return 2
    print(blob if args.json else text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
