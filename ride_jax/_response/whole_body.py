"""Whole-body comfort at the seat: the three seat-surface axes of ISO 2631-1 and their total value.

The seat-pad accelerometer of ISO 2631-1 sits on the seat surface under the ischial tuberosities
and measures three axes. In ride_jax:

- ``z`` is ``seat_acc``, the vertical acceleration of the seat mass (Wk weighting);
- ``x`` is ``seat_acc_x`` (positive forward) and ``y`` is ``seat_acc_y`` (positive to the right),
  what an accelerometer fixed to the body at the seat surface, ``h_seat`` above the sprung-mass
  centre of gravity, reads along the body's axes (Wd weighting). For small angles
  ``a_x = h theta'' - g theta`` and ``a_y = -h phi'' + g phi`` (pitch positive nose down, roll
  positive right side up): the rotation of the body about its CG moves the seat surface, and the
  tilt of the body turns part of gravity into the accelerometer's horizontal axes.

ISO 2631-1 points its ``y`` axis to the occupant's left; ``seat_acc_y`` points right, the sign
of the model's ``y``. Weighted r.m.s. values and total values do not depend on the sign.

The total value (ISO 2631-1 clause 6.5, eq. 9) is ``a_v = sqrt(k_x^2 a_wx^2 + k_y^2 a_wy^2 +
k_z^2 a_wz^2)`` with the comfort multipliers ``k = 1, 1, 1`` for a seated person's seat surface
(clause 8.2) (:func:`ride_jax.total_value`). The derivation and the default ``h_seat`` are in
``docs/guides/whole-body.md``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .. import _programs
from .._checks import check_positive, is_concrete
from .._comfort.metrics import comfort_band, signal_report, total_value
from .._model.assembly import as_model, refuse_invalid
from .._road.roads import is_stationary
from .frequency import (
    GRID,
    METRIC_CHANNELS,
    REPORT_SOLVER,
    Grid,
    RideMetrics,
    _check_road,
    _check_solver,
    _check_speed,
    channel_index,
    model_ride_metrics,
    model_stationary_rms,
    stationary_psd,
    stationary_rms,
)
from .seat import seat_resonance

__all__ = [
    "SEAT_AXES",
    "SEAT_AXIS_CHANNELS",
    "SEAT_AXIS_WEIGHTINGS",
    "WholeBodyMetrics",
    "seat_axes_aw",
    "whole_body_metrics",
    "seat_total_value",
    "seat_axes_psd",
    "seat_axes_report",
    "seat_axes_time_report",
    "occupant_axis_channels",
    "occupant_comfort",
    "occupant_comfort_time",
    "stationary_comfort",
]

SEAT_AXES: tuple[str, ...] = ("x", "y", "z")
# Channel and ISO 2631-1 weighting of each seat-surface axis (clause 8.2: Wd for x and y, Wk z).
SEAT_AXIS_CHANNELS: tuple[str, ...] = ("seat_acc_x", "seat_acc_y", "seat_acc")
SEAT_AXIS_WEIGHTINGS: tuple[str, ...] = ("Wd", "Wd", "Wk")


def seat_axes_aw(vehicle, road, *, speed, grid: Grid = GRID) -> jax.Array:
    """Weighted r.m.s. seat accelerations along x, y and z on an ISO 8608 road.

    Stationary frequency-domain response (:func:`ride_jax.stationary_rms`) of ``seat_acc_x``
    (Wd), ``seat_acc_y`` (Wd) and ``seat_acc`` (Wk); jit-compiled, vmappable, differentiable.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle` or its :class:`~ride_jax.Model`.
        road: :class:`~ride_jax.ISO8608Road`.
        speed: forward speed, m/s (> 0).
        grid: quadrature :class:`~ride_jax.Grid` (static).

    Returns:
        (3,) ``[a_wx, a_wy, a_wz]``, m/s^2.

    Raises:
        ValueError: for a non-ISO-8608 road or a bad speed.
    """
    return stationary_rms(
        vehicle,
        road,
        speed=speed,
        channels=SEAT_AXIS_CHANNELS,
        weightings=SEAT_AXIS_WEIGHTINGS,
        grid=grid,
    )


def seat_axes_psd(vehicle, road, freq_hz, *, speed) -> tuple[np.ndarray, dict]:
    """Weighted one-sided PSD of the three seat axes on an ISO 8608 road (for the plots).

    Arguments:
        vehicle, road, speed: as :func:`seat_axes_aw`.
        freq_hz: (n,) frequencies, Hz, finite and >= 0.

    Returns:
        ``(freq_hz (n,), {"x": (n,), "y": (n,), "z": (n,)})``, (m/s^2)^2/Hz, x and y Wd-weighted,
        z Wk-weighted (the input of :func:`ride_jax.plot_seat_axes_psd`).
    """
    f = np.asarray(freq_hz, dtype=float)
    psd = np.asarray(
        stationary_psd(
            vehicle,
            road,
            f,
            speed=speed,
            channels=SEAT_AXIS_CHANNELS,
            weightings=SEAT_AXIS_WEIGHTINGS,
        )
    )
    return f, {axis: psd[:, i] for i, axis in enumerate(SEAT_AXES)}


def seat_total_value(aw_axes: jax.Array) -> jax.Array:
    """Comfort total value ``sqrt(a_wx^2 + a_wy^2 + a_wz^2)`` (k = 1, 1, 1), m/s^2 (traceable).

    Arguments:
        aw_axes: (..., 3) weighted r.m.s. along x, y, z, m/s^2 (e.g. :func:`seat_axes_aw`).

    Returns:
        (...,) total value, m/s^2. :func:`ride_jax.total_value` is the checked numpy version.
    """
    return jnp.sqrt(jnp.sum(jnp.asarray(aw_axes) ** 2, axis=-1))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class WholeBodyMetrics(RideMetrics):
    """:class:`~ride_jax.RideMetrics` with the seat's fore-aft and lateral axes.

    Attributes (beyond those of :class:`~ride_jax.RideMetrics`, whose ``seat_aw`` is the z axis):
        seat_aw_x: Wd-weighted r.m.s. of ``seat_acc_x``, m/s^2.
        seat_aw_y: Wd-weighted r.m.s. of ``seat_acc_y``, m/s^2.
        seat_total_value: ``sqrt(seat_aw_x^2 + seat_aw_y^2 + seat_aw^2)``, m/s^2 (ISO 2631-1
            clause 6.5, comfort multipliers 1, 1, 1).
    """

    seat_aw_x: jax.Array
    seat_aw_y: jax.Array
    seat_total_value: jax.Array


def whole_body_metrics(
    vehicle, road, *, speed, grid: Grid = GRID, solver: str = "sparse"
) -> WholeBodyMetrics:
    """:func:`ride_jax.ride_metrics` plus the seat's x and y axes and the total value.

    Arguments and errors as :func:`seat_axes_aw`, ``solver`` as :func:`ride_jax.ride_metrics`;
    jit-able, vmappable, differentiable (what a :class:`ride_jax.DesignProblem` with
    ``objective="seat_total_value"`` evaluates).

    Returns:
        :class:`WholeBodyMetrics`.
    """
    _check_road(road)
    _check_speed(speed)
    _check_solver(solver)
    m = _whole_body_metrics_jit(vehicle, road, jnp.asarray(speed, dtype=float), grid, solver)
    return refuse_invalid(vehicle, m, "whole_body_metrics")


@functools.partial(jax.jit, static_argnames=("grid", "solver"))
def _whole_body_metrics_jit(vehicle, road, speed, grid, solver):
    # One model, one grid and one solve for the ride metrics and the seat's x and y axes.
    axes, weightings = SEAT_AXIS_CHANNELS[:2], SEAT_AXIS_WEIGHTINGS[:2]
    m, rms = model_ride_metrics(as_model(vehicle), road, speed, grid, solver, axes, weightings)
    xy = rms[len(METRIC_CHANNELS) :]
    total = jnp.sqrt(xy[0] ** 2 + xy[1] ** 2 + m.seat_aw**2)
    fields = {f.name: getattr(m, f.name) for f in dataclasses.fields(RideMetrics)}
    return WholeBodyMetrics(**fields, seat_aw_x=xy[0], seat_aw_y=xy[1], seat_total_value=total)


# What `ride-jax comfort --method frequency` reports, as (key, channel, weighting) rows: ISO 2631-1
# Wk for the vertical seat, head and floor, Wd for the seat's x and y axes, Wf (motion sickness)
# for the vertical seat; suspension deflection and dynamic tyre force unweighted.
_COMFORT_ROWS: tuple[tuple[str, str, str | None], ...] = (
    ("seat_aw", "seat_acc", "Wk"),
    ("head_aw", "head_acc", "Wk"),
    ("floor_aw", "floor_acc", "Wk"),
    ("seat_aw_x", "seat_acc_x", "Wd"),
    ("seat_aw_y", "seat_acc_y", "Wd"),
    ("seat_aw_wf", "seat_acc", "Wf"),
    *((f"susp_defl_rms_{i}", f"susp_defl_{i}", None) for i in range(1, 5)),
    *((f"tyre_force_rms_{i}", f"tyre_force_{i}", None) for i in range(1, 5)),
)


@functools.partial(jax.jit, static_argnames=("grid", "solver"))
def _stationary_comfort_jit(vehicle, road, speed, grid, solver):
    # One program, one model, one frequency kernel for every channel (the quadrature nodes
    # depend on the design only), and the seat resonance beside it: compiled (or loaded from
    # the persistent cache) once per command instead of once per metric.
    model = as_model(vehicle)
    idx = channel_index(tuple(r[1] for r in _COMFORT_ROWS))
    weightings = tuple(r[2] for r in _COMFORT_ROWS)
    rms = model_stationary_rms(model, road, speed, idx, weightings, grid, solver)
    out = {key: rms[i] for i, (key, _, _) in enumerate(_COMFORT_ROWS)}
    out["resonance_hz"], out["transmissibility_peak"] = seat_resonance(model)
    return out


def stationary_comfort(
    vehicle, road, *, speed, grid: Grid = GRID, solver: str = "sparse"
) -> dict[str, jax.Array]:
    """Every stationary number of a comfort report on an ISO 8608 road, in one compiled call.

    The values of :func:`ride_jax.ride_metrics`, :func:`ride_jax.seat_metrics`,
    :func:`seat_axes_aw` (and the Wf-weighted seat acceleration of motion sickness) and
    :func:`ride_jax.seat_resonance`, from one program instead of four (what ``ride-jax comfort``
    reads); jit-able, vmappable, differentiable. A concrete design with the compilation cache
    on (:func:`ride_jax.enable_compilation_cache`) runs a program traced once per machine and
    kept in the cache, as the optimiser's is, and compiled as a one-design program (LLVM's
    optimisation off; equal to 5e-15): the runner that cache installs (``ride_jax._programs``)
    decides that; without it this is a plain jitted call.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle` or its :class:`~ride_jax.Model`.
        road: :class:`~ride_jax.ISO8608Road`.
        speed: forward speed, m/s (> 0).
        grid: quadrature :class:`~ride_jax.Grid` (static).
        solver: the linear solve (static), as :func:`ride_jax.stationary_rms`'s.
            ``ride-jax comfort`` takes ``"dense"``, which compiles faster for one design.

    Returns:
        dict of scalars: ``seat_aw``, ``head_aw``, ``floor_aw`` (Wk), ``seat_aw_x``,
        ``seat_aw_y`` (Wd), ``seat_aw_wf`` (Wf), m/s^2; ``susp_defl_rms_1..4`` (m) and
        ``tyre_force_rms_1..4`` (N, dynamic), unweighted r.m.s.; ``resonance_hz`` (Hz) and
        ``transmissibility_peak`` of the occupied seat.

    Raises:
        ValueError: for a non-ISO-8608 road or a bad speed.
    """
    if not is_stationary(road):
        raise ValueError(f"stationary_comfort needs an ISO8608Road, got {type(road).__name__}")
    check_positive("speed", speed, "m/s")
    _check_solver(solver)
    if is_concrete(speed):  # jnp.asarray of a Python float compiles a convert_element_type
        speed = np.asarray(speed, dtype=float)
    # A concrete design (the command line, a notebook cell) with the cache on: traced once per
    # machine (tracing and lowering took 5 of the 8 s of a warm `ride-jax comfort`).
    args = (vehicle, road, jnp.asarray(speed, dtype=float))
    fingerprint = ["stationary_comfort", dataclasses.asdict(grid), solver]
    static = dict(grid=grid, solver=solver)
    out = _programs.call(
        _stationary_comfort_jit, args, static, fingerprint=fingerprint, one_design=True
    )
    return refuse_invalid(vehicle, out, "stationary_comfort")


def axis_keys(aw: Mapping[str, float]) -> dict:
    """The ``seat`` JSON keys shared by both methods: aw_x, aw_y, aw_z, total value and band."""
    tv = float(total_value(aw["x"], aw["y"], aw["z"], kind="comfort"))
    band = comfort_band(tv)
    return {
        "aw_x": aw["x"],
        "aw_y": aw["y"],
        "aw_z": aw["z"],
        "total_value": tv,
        "total_value_band": band.main,
        "total_value_bands": list(band.all),
    }


def seat_axes_report(vehicle, road, *, speed, grid: Grid = GRID) -> dict:
    """Seat-axis comfort of one design on an ISO 8608 road, as plain numbers.

    Arguments as :func:`seat_axes_aw`.

    Returns:
        ``{"aw_x", "aw_y", "aw_z" (m/s^2; aw_z is the seat's Wk a_w), "total_value" (m/s^2,
        ISO 2631-1 clause 6.5, k = 1, 1, 1), "total_value_band", "total_value_bands" (Annex C)}``.
    """
    aw = np.asarray(seat_axes_aw(vehicle, road, speed=speed, grid=grid), dtype=float)
    return axis_keys(dict(zip(SEAT_AXES, map(float, aw), strict=True)))


def seat_axes_time_report(signals: Mapping[str, np.ndarray], dt: float, keep=None) -> dict:
    """Seat-axis comfort of simulated (or measured) seat accelerations.

    Each axis is weighted over its whole history (the filter starting from rest) and evaluated
    on the samples ``keep``: a_w, MTVV, VDV, crest factor per axis, then the total value.

    Arguments:
        signals: unweighted accelerations ``{"seat_acc_x": (n,), "seat_acc_y": (n,),
            "seat_acc": (n,)}``, m/s^2.
        dt: sampling interval, s (> 0).
        keep: boolean mask (n,) of the samples to evaluate (default all).

    Returns:
        the keys of :func:`seat_axes_report` plus ``"x"``, ``"y"``: the
        :class:`ride_jax.ComfortMetrics` of those axes as dicts (without ``duration``).

    Raises:
        ValueError: for a missing channel or a bad signal (as :func:`ride_jax.weighted_rms`).
    """
    out: dict = {}
    aw: dict[str, float] = {}
    for axis, channel, wname in zip(
        SEAT_AXES, SEAT_AXIS_CHANNELS, SEAT_AXIS_WEIGHTINGS, strict=True
    ):
        if channel not in signals:
            raise ValueError(f"signals needs the channel {channel!r}")
        metrics = signal_report(signals[channel], dt, wname, keep)
        aw[axis] = float(metrics["aw"])
        if axis != "z":  # z is the seat's own entry (seat.aw, seat.vdv, ...)
            out[axis] = metrics
    return {**axis_keys(aw), **out}


# --- extra occupants (issue 16 item 3) -----------------------------------------------------------


def occupant_axis_channels(name: str) -> tuple[str, ...]:
    """The seat-axis channels (x, y, z) of extra occupant ``name``: ``seat_acc_x@name``, ..."""
    return tuple(f"{c}@{name}" for c in SEAT_AXIS_CHANNELS)


def _occupant_entry(vehicle, name: str, aw: Mapping[str, float], head: dict) -> dict:
    from .seat import seat_resonance

    body = next(o.body for o in vehicle.occupants if o.name == name)
    seat = axis_keys(aw)
    band = comfort_band(aw["z"])
    f_res, peak = (float(x) for x in seat_resonance(vehicle, occupant=name))
    seat.update(
        aw=aw["z"],
        band=band.main,
        bands=list(band.all),
        resonance_hz=f_res,
        transmissibility_peak=peak,
    )
    return {"name": name, "body": body, "seat": seat, "head": head}


def occupant_comfort(vehicle, road, *, speed, grid: Grid = GRID) -> list[dict]:
    """Comfort of every extra occupant on an ISO 8608 road (stationary frequency method).

    For each occupant of ``vehicle.occupants``: the seat's three axes (Wd, Wd, Wk), their total
    value and Annex C band (as :func:`seat_axes_report`), the seat a_w and band, the occupied
    seat's resonance (:func:`ride_jax.seat_resonance`), and the head's Wk a_w (a body response:
    no Annex C verdict). The driver is the ``seat``/``head`` of :func:`ride_jax.ride_metrics`.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle` (with extra occupants).
        road: :class:`~ride_jax.ISO8608Road`. speed: m/s (> 0). grid: static :class:`Grid`.

    Returns:
        list, one dict per occupant in ``vehicle.occupants`` order: ``{"name", "body", "seat":
        {"aw", "band", "bands", "aw_x", "aw_y", "aw_z", "total_value", "total_value_band",
        "total_value_bands", "resonance_hz", "transmissibility_peak"}, "head": {"aw"}}``
        (m/s^2, Hz); empty for the driver alone.

    Raises:
        ValueError: for a non-ISO-8608 road or a bad speed.
    """
    names = [o.name for o in vehicle.occupants]
    if not names:
        return []
    channels, weights = [], []
    for name in names:
        channels += [*occupant_axis_channels(name), f"head_acc@{name}"]
        weights += [*SEAT_AXIS_WEIGHTINGS, "Wk"]
    # One design: LAPACK's LU compiles faster than the sparse elimination of an occupant car
    # (two occupants, first call: 3.9-4.1 against 6.1-6.3 s on jaxlib 0.12.1; BENCHMARKS.md).
    rms = np.asarray(
        stationary_rms(
            vehicle,
            road,
            speed=speed,
            channels=tuple(channels),
            weightings=tuple(weights),
            grid=grid,
            solver=REPORT_SOLVER,
        ),
        dtype=float,
    ).reshape(len(names), 4)
    return [
        _occupant_entry(
            vehicle, name, dict(zip(SEAT_AXES, map(float, r[:3]), strict=True)), {"aw": float(r[3])}
        )
        for name, r in zip(names, rms, strict=True)
    ]


def occupant_comfort_time(vehicle, signals: Mapping[str, np.ndarray], dt: float, keep=None):
    """:func:`occupant_comfort` from simulated (or measured) accelerations.

    Each channel is weighted over its whole history and evaluated on the samples ``keep``.

    Arguments:
        vehicle: the :class:`~ride_jax.Vehicle` (its occupants' names and seat resonances).
        signals: unweighted ``seat_acc_x@name``, ``seat_acc_y@name``, ``seat_acc@name`` and
            ``head_acc@name`` of every extra occupant, (n,) m/s^2 each.
        dt: sampling interval, s. keep: boolean mask (n,) of the samples evaluated (default all).

    Returns:
        as :func:`occupant_comfort`; ``seat`` also has ``"x"``, ``"y"`` (as
        :func:`seat_axes_time_report`) and the z axis's VDV, MTVV and crest factor, ``head``
        those of the head.

    Raises:
        ValueError: for a missing channel or a bad signal.
    """
    out = []
    for o in vehicle.occupants:
        sfx = f"@{o.name}"
        axes = {c: signals.get(c + sfx) for c in SEAT_AXIS_CHANNELS}
        if any(v is None for v in axes.values()) or signals.get("head_acc" + sfx) is None:
            raise ValueError(f"signals needs the seat-axis and head_acc channels of {o.name!r}")
        rep = seat_axes_time_report(axes, dt, keep)
        parts = {}
        for what in ("seat_acc", "head_acc"):
            parts[what] = signal_report(signals[what + sfx], dt, "Wk", keep)
        aw = {"x": rep["aw_x"], "y": rep["aw_y"], "z": rep["aw_z"]}
        entry = _occupant_entry(vehicle, o.name, aw, parts["head_acc"])
        entry["seat"].update({k: v for k, v in parts["seat_acc"].items() if k != "aw"})
        entry["seat"].update(x=rep["x"], y=rep["y"])
        out.append(entry)
    return out
