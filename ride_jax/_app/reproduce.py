"""The paper's results, recomputed by ride_jax and set beside the printed numbers."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._io import write_text_atomic
from .._model.modes import modes
from .._response.frequency import transmissibility
from .._response.simulate import simulate
from .._road.roads import SineRoad
from .._vehicle.vehicle import Vehicle, paper_vehicle
from . import paper as _paper
from .plot import plot_displacement_spectra, plot_figure14, plot_time_histories

__all__ = ["table3", "table5", "steady_state", "reproduce"]


def table3(vehicle: Vehicle | None = None) -> list[dict[str, Any]]:
    """Natural frequencies beside the paper's Table 3 (MATLAB and ADAMS/View columns).

    Modes are matched by label; the four wheel modes, which the paper does not assign to corners,
    are matched as sorted sets. Rows follow the paper's order.

    Returns:
        one dict per mode: ``label``, ``frequency_hz``, ``paper_matlab_hz``, ``paper_adams_hz``,
        ``rel_diff_matlab``, ``rel_diff_adams`` (ride_jax / paper - 1).
    """
    m = modes(paper_vehicle() if vehicle is None else vehicle)
    freq = dict(zip(m.labels, np.asarray(m.frequency_hz, dtype=float), strict=True))
    rows = _paper.match_table3(freq)
    return [
        {
            "label": lab,
            "frequency_hz": float(f),
            "paper_matlab_hz": mat,
            "paper_adams_hz": adams,
            "rel_diff_matlab": float(f / mat - 1),
            "rel_diff_adams": float(f / adams - 1),
        }
        for lab, f, mat, adams in rows
    ]


def format_table3(rows: list[dict[str, Any]]) -> str:
    lines = [
        "Table 3: natural frequencies (Hz)",
        f"{'mode':<9}{'ride_jax':>10}{'MATLAB':>10}{'diff':>9}{'ADAMS':>11}{'diff':>9}",
    ]
    for r in rows:
        lines.append(
            f"{r['label']:<9}{r['frequency_hz']:>10.4f}{r['paper_matlab_hz']:>10.4f}"
            f"{100 * r['rel_diff_matlab']:>8.3f}%{r['paper_adams_hz']:>11.6f}"
            f"{100 * r['rel_diff_adams']:>8.3f}%"
        )
    return "\n".join(lines)


def _csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def reproduce(
    out_dir: str | os.PathLike, *, vehicle: Vehicle | None = None, progress=None
) -> tuple[dict[str, Any], str]:
    """Recompute the paper's results, write them to ``out_dir`` and return them.

    Arguments:
        out_dir: folder for the CSV, JSON and PNG outputs (created if missing).
        vehicle: defaults to :func:`paper_vehicle`.
        progress: optional callable taking one line of progress text.

    Returns:
        ``(results, report)``: the JSON-able results and the human-readable report text.
    """
    say = progress or (lambda _msg: None)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    say("Table 3: natural frequencies")
    rows = table3(vehicle)
    write_text_atomic(out / "table3.csv", _csv_text(rows))
    results: dict[str, Any] = {"table3": rows}
    report = [format_table3(rows)]
    say("steady state on the paper's road (80 km/h, 1 mm, 0.8 Hz sine, 30 s) and figures")
    steady, response = steady_state(vehicle)
    results["steady_state"] = steady
    say("the same with the rear sine in phase with the front (the input the paper probably ran)")
    in_phase, _ = steady_state(vehicle, rear="in_phase")
    results["steady_state_in_phase"] = in_phase
    report.append(format_steady_state(steady, in_phase))
    _time_domain_figures(out, response, vehicle)
    say("Table 5 and Figure 14: transmissibility (frequency domain, exact steady state)")
    rows5 = table5(vehicle)
    write_text_atomic(out / "table5.csv", _csv_text(rows5))
    results["table5"] = rows5
    report.append(format_table5(rows5))
    _figure14(out, vehicle)
    write_text_atomic(out / "reproduce.json", json.dumps(results, indent=2) + "\n")
    return results, "\n\n".join(report)


# --- steady state on the paper's road (Time-domain issue) ----------------------------------------

STEADY_WINDOW_S = 10.0  # steady-state values over the last 10 s of the 30 s run
_DOF_CHANNELS = (
    ("head", "z_head", "m"),
    ("body", "z_body", "m"),
    ("seat", "z_seat", "m"),
    ("bounce", "bounce", "m"),
    ("pitch", "pitch", "rad"),
    ("roll", "roll", "rad"),
    ("wheel 1", "z_wheel_1", "m"),
    ("wheel 2", "z_wheel_2", "m"),
    ("wheel 3", "z_wheel_3", "m"),
    ("wheel 4", "z_wheel_4", "m"),
)


def steady_state(vehicle: Vehicle | None = None, *, dt: float = 1e-3, rear: str = "delayed"):
    """The paper's road test (80 km/h, 1 mm, 0.8 Hz sine, 30 s) and its steady-state values.

    Steady state is the last 10 s of the run (the paper: "after 10 seconds"; the slowest mode
    here decays as exp(-0.13 t)). Peaks are max |y|, peak to peak is max - min.

    Arguments:
        vehicle: defaults to :func:`paper_vehicle`.
        dt: time step, s.
        rear: :attr:`ride_jax.SineRoad.rear`: ``"delayed"`` (the physical road: the rear wheels
            meet the same sine wheelbase / speed later) or ``"in_phase"`` (the rear sine in phase
            with the front, switched on at wheelbase / speed: the input whose answer matches the
            paper's printed pitch, roll, bounce and seat values, so probably the one it ran).

    Returns:
        ``(values, response)``: values ``seat_acc_peak``, ``head_acc_peak`` (m/s^2),
        ``bounce_peak_mm``, ``pitch_pp_deg``, ``roll_pp_deg``, ``wheel_peak_mm`` (4, corners
        1-4), ``paper`` (the paper's values of the same keys) and ``rel_diff`` (ride_jax /
        paper - 1); ``response`` is the :class:`ride_jax.Response` of the run.
    """

    sc = _paper.SCENARIO
    vehicle = paper_vehicle() if vehicle is None else vehicle
    response = simulate(
        vehicle,
        SineRoad(amplitude=sc["amplitude_m"], frequency_hz=sc["frequency_hz"], rear=rear),
        speed=sc["speed_kmh"] / 3.6,
        duration=sc["duration_s"],
        dt=dt,
        channels=("head_acc", "body_acc", "seat_acc") + tuple(c for _, c, _ in _DOF_CHANNELS),
    )
    t = np.asarray(response.t)
    last = t >= t[-1] - STEADY_WINDOW_S
    y = {c: np.asarray(response[c])[last] for c in response.channels}
    peak = lambda c: float(np.max(np.abs(y[c])))  # noqa: E731
    pp = lambda c: float(np.max(y[c]) - np.min(y[c]))  # noqa: E731
    values: dict[str, Any] = {
        "seat_acc_peak": peak("seat_acc"),
        "head_acc_peak": peak("head_acc"),
        "bounce_peak_mm": 1e3 * peak("bounce"),
        "pitch_pp_deg": float(np.degrees(pp("pitch"))),
        "roll_pp_deg": float(np.degrees(pp("roll"))),
        "wheel_peak_mm": [1e3 * peak(f"z_wheel_{i}") for i in range(1, 5)],
    }
    paper = {
        "seat_acc_peak": _paper.STEADY_STATE["seat_acc_peak"],
        "bounce_peak_mm": _paper.STEADY_STATE["bounce_peak_mm"],
        "pitch_pp_deg": _paper.STEADY_STATE["pitch_pp_deg"],
        "roll_pp_deg": _paper.STEADY_STATE["roll_pp_deg"],
        "wheel_peak_mm": [_paper.STEADY_STATE["wheel_peak_mm"]] * 4,
    }
    rel = {}
    for key, ref in paper.items():
        ours = values[key]
        rel[key] = (
            [o / r - 1 for o, r in zip(ours, ref, strict=True)]
            if isinstance(ref, list)
            else ours / ref - 1
        )
    values["paper"] = paper
    values["rel_diff"] = rel
    return values, response


def format_steady_state(values: dict[str, Any], in_phase: dict[str, Any] | None = None) -> str:
    """The steady-state table, with a flag on every difference over 10 %.

    With ``in_phase`` (the same keys, from ``steady_state(rear="in_phase")``) the two road inputs
    stand side by side: the phase-delayed rear sine (the physical road) and the rear sine in phase
    with the front, switched on at wheelbase / speed (the input that reproduces the paper).
    """
    both = in_phase is not None
    lines = [
        "Steady state on the paper's road (80 km/h, 1 mm, 0.8 Hz sine; last 10 s of 30 s)",
        f"{'quantity':<22}{'delayed':>10}{'diff':>9}"
        + (f"{'in phase':>10}{'diff':>9}" if both else "")
        + f"{'paper':>10}",
    ]
    names = {
        "seat_acc_peak": "seat acc. peak m/s^2",
        "head_acc_peak": "head acc. peak m/s^2",
        "bounce_peak_mm": "bounce peak mm",
        "pitch_pp_deg": "pitch p-p deg",
        "roll_pp_deg": "roll p-p deg",
    }
    flagged = []

    def cell(ours, rel):
        if rel is None:
            return f"{ours:>10.4g}{'':>9}"
        flag = "*" if abs(rel) > 0.10 else " "
        return f"{ours:>10.4g}{100 * rel:>7.1f}%{flag}"

    def row(label, get):
        ours, ref, rel = get(values)
        text = f"{label:<22}" + cell(ours, rel)
        if rel is not None and abs(rel) > 0.10:
            flagged.append(label)
        if both:
            text += cell(*get(in_phase)[::2])
        text += f"{'-' if ref is None else format(ref, '.4g'):>10}"
        lines.append(text)

    for key, label in names.items():
        row(
            label,
            lambda v, k=key: (v[k], v["paper"].get(k), v["rel_diff"].get(k)),
        )
    for i in range(4):
        row(
            f"wheel {i + 1} peak mm",
            lambda v, i=i: (
                v["wheel_peak_mm"][i],
                v["paper"]["wheel_peak_mm"][i],
                v["rel_diff"]["wheel_peak_mm"][i],
            ),
        )
    lines.append("(* more than 10 % from the paper)")
    if flagged:
        lines.append(
            "Phase-delayed rear input over 10 % from the paper: "
            + ", ".join(flagged)
            + ". The paper read its values off plots of a transient run."
        )
    if both:
        lines.append(
            "The rear sine in phase with the front, switched on at L/v, reproduces the paper's "
            "numbers: probably the input it ran. The phase-delayed rear sine is the physical "
            "road (a rear wheel meets the same bump L/v later) and is what ride_jax simulates."
        )
    return "\n".join(lines)


def _time_domain_figures(out: Path, response, vehicle: Vehicle | None) -> None:
    """Figures like the paper's Figs. 3-13 from the 30 s run."""

    m = modes(paper_vehicle() if vehicle is None else vehicle)
    natural = dict(zip(m.labels, np.asarray(m.frequency_hz, dtype=float), strict=True))
    t = np.asarray(response.t)
    displacements = {}
    for label, channel, unit in _DOF_CHANNELS:
        y = np.asarray(response[channel])
        displacements[label] = (y, unit)
    plot_displacement_spectra(t, displacements, natural, out / "fig03_displacement_fft.png")
    plot_time_histories(
        t,
        [
            ("head acc.", response["head_acc"], "m/s^2", None),
            ("seat acc.", response["seat_acc"], "m/s^2", _paper.STEADY_STATE["seat_acc_peak"]),
        ],
        out / "fig04_07_head_seat_acceleration.png",
        title="Driver head and seat vertical acceleration (paper Figs. 4-7)",
    )
    deg = 180 / np.pi
    ss = _paper.STEADY_STATE
    plot_time_histories(
        t,
        [
            ("roll", np.asarray(response["roll"]) * deg, "deg", ("pp", ss["roll_pp_deg"])),
            ("pitch", np.asarray(response["pitch"]) * deg, "deg", ("pp", ss["pitch_pp_deg"])),
            ("bounce", np.asarray(response["bounce"]) * 1e3, "mm", ss["bounce_peak_mm"]),
        ],
        out / "fig08_13_roll_pitch_bounce.png",
        title="Sprung-mass roll, pitch and bounce (paper Figs. 8-13)",
    )


# --- Table 5 and Figure 14: transmissibility (Comfort issue) -------------------------------------

# Table 5 rows -> model channel (corners: 1 front left, 2 front right, 3 rear right, 4 rear left).
_TABLE5_CHANNELS = {
    "left front wheel": ("z_wheel_1", "wheel 1"),
    "right front wheel": ("z_wheel_2", "wheel 2"),
    "left rear wheel": ("z_wheel_4", "wheel 4"),
    "right rear wheel": ("z_wheel_3", "wheel 3"),
    "bounce": ("bounce", "bounce"),
}


def table5(vehicle: Vehicle | None = None) -> list[dict[str, Any]]:
    """Steady-state amplitudes on the paper's road beside its Table 5.

    The exact frequency response at 0.8 Hz with identical tracks and the rear wheels delayed by
    wheelbase / (80 km/h) (:func:`ride_jax.transmissibility`), times the 1 mm road amplitude.

    Returns:
        one dict per row of Table 5: ``name``, ``channel``, ``natural_frequency_hz`` (ride_jax's
        mode of that DOF), ``paper_natural_frequency_hz``, ``frequency_ratio``, ``gain``,
        ``paper_gain`` (as printed), ``amplitude_mm``, ``paper_matlab_mm``, ``paper_adams_mm``,
        ``rel_diff_matlab``, ``rel_diff_adams``.
    """
    v = paper_vehicle() if vehicle is None else vehicle
    sc = _paper.SCENARIO
    f0 = sc["frequency_hz"]
    chans = tuple(_TABLE5_CHANNELS[r[0]][0] for r in _paper.TABLE5)
    gain = np.asarray(
        transmissibility(v, np.array([f0]), speed=sc["speed_kmh"] / 3.6, channels=chans)
    )[0]
    m = modes(v)
    freq = dict(zip(m.labels, np.asarray(m.frequency_hz, dtype=float), strict=True))
    rows = []
    for (name, f_paper, g_paper, mat, adams), g in zip(_paper.TABLE5, gain, strict=True):
        channel, label = _TABLE5_CHANNELS[name]
        amp = float(g) * sc["amplitude_m"] * 1e3
        rows.append(
            {
                "name": name,
                "channel": channel,
                "natural_frequency_hz": float(freq[label]),
                "paper_natural_frequency_hz": f_paper,
                "frequency_ratio": f0 / float(freq[label]),
                "gain": float(g),
                "paper_gain": g_paper,
                "amplitude_mm": amp,
                "paper_matlab_mm": mat,
                "paper_adams_mm": adams,
                "rel_diff_matlab": amp / mat - 1,
                "rel_diff_adams": amp / adams - 1,
            }
        )
    return rows


def format_table5(rows: list[dict[str, Any]]) -> str:
    lines = [
        "Table 5: steady-state amplitude on the 1 mm, 0.8 Hz road at 80 km/h (mm)",
        f"{'':<18}{'f_n (Hz)':>9}{'ratio':>7}{'gain':>7}{'ride_jax':>10}{'MATLAB':>8}{'diff':>8}"
        f"{'ADAMS':>8}{'diff':>8}",
    ]
    for r in rows:
        lines.append(
            f"{r['name']:<18}{r['natural_frequency_hz']:>9.4f}{r['frequency_ratio']:>7.3f}"
            f"{r['gain']:>7.3f}{r['amplitude_mm']:>10.3f}{r['paper_matlab_mm']:>8.3f}"
            f"{100 * r['rel_diff_matlab']:>7.1f}%{r['paper_adams_mm']:>8.4g}"
            f"{100 * r['rel_diff_adams']:>7.1f}%"
        )
    lines.append(
        "(the paper's amplitudes are read from transient plots; its printed 'gain' column, "
        "1.1 and 4.18, is not amplitude / 1 mm)"
    )
    return "\n".join(lines)


def _figure14(out: Path, vehicle: Vehicle | None) -> None:
    v = paper_vehicle() if vehicle is None else vehicle
    plot_figure14(v, out / "figure14_transmissibility.png", rows=table5(v))
