"""Figures of the nonlinear elements: the damper curve and the events of one run (bump-stop and
rebound-stop contact, tyre lift-off)."""

from __future__ import annotations

import numpy as np

from .._checks import check_scalar
from .._response.nonlinear import damper_force
from .._vehicle.vehicle import Vehicle
from .plot import new_figure, save_figure

__all__ = ["plot_damper_curve", "plot_nonlinear_events"]

_C4 = range(1, 5)


def plot_damper_curve(vehicle: Vehicle, path, *, max_velocity: float = 1.0):
    """Damper force against suspension velocity, front and rear, as a PNG.

    Draws each axle's table (dots at its points, the linear extrapolation beyond), the linear
    ``c_susp`` damper it replaces (dashed) and, for a semi-active vehicle, the band of forces
    ``c rate`` with ``c`` in ``[c_min, c_max]`` that the law chooses from.

    Arguments:
        vehicle: a single :class:`Vehicle`.
        path: PNG file.
        max_velocity: the plot spans ``[-max_velocity, max_velocity]`` m/s.

    Returns:
        ``path``.
    """
    max_velocity = check_scalar("max_velocity", max_velocity, "pos", "m/s")
    if vehicle.batch_shape:
        raise ValueError(f"plot_damper_curve takes a single vehicle, got {vehicle.batch_shape}")
    velocity = np.linspace(-max_velocity, max_velocity, 401)
    fig, axes = new_figure(1, 2, width=9.0, height=3.8, sharey=True)
    for ax, axle, corner in zip(axes, ("front", "rear"), (0, 2), strict=True):
        c = float(np.asarray(vehicle.c_susp)[corner])
        ax.plot(velocity, c * velocity, "k--", lw=1, label=f"linear c_susp = {c:g} N s/m")
        vt, ft = (
            getattr(vehicle, f"damper_{axle}_velocity"),
            getattr(vehicle, f"damper_{axle}_force"),
        )
        if vt is not None:
            ax.plot(velocity, np.asarray(damper_force(vt, ft, velocity)), "C0", label="table")
            ax.plot(np.asarray(vt), np.asarray(ft), "C0o", ms=4)
        if vehicle.semi_active is not None:
            lo = float(np.asarray(vehicle.c_min)[corner])
            hi = float(np.asarray(vehicle.c_max)[corner])
            ax.fill_between(
                velocity,
                lo * velocity,
                hi * velocity,
                color="C1",
                alpha=0.3,
                label=f"{vehicle.semi_active}: c in [{lo:g}, {hi:g}] N s/m",
            )
        ax.axhline(0, color="grey", lw=0.5)
        ax.axvline(0, color="grey", lw=0.5)
        ax.set_title(f"{axle} damper")
        ax.set_xlabel("suspension velocity (m/s), rebound +")
        ax.legend(fontsize=8, loc="upper left")
    axes[0].set_ylabel("damper force (N), tension +")
    return save_figure(fig, path)


def plot_nonlinear_events(response, path, *, title: str | None = None):
    """Seat acceleration, suspension deflection, stop forces and tyre loads of one run, as a PNG.

    Intervals where a tyre is off the ground (``lift_off_i``) are shaded on the tyre-load panel;
    bump-stop and rebound-stop forces get their own panel.

    Arguments:
        response: a single-run :class:`ride_jax.Response` of a nonlinear vehicle holding
            ``seat_acc``, ``susp_defl_i``, ``bump_stop_force_i``, ``rebound_stop_force_i``,
            ``tyre_load_i`` and ``lift_off_i`` (the default channels of :func:`ride_jax.simulate`).
        path: PNG file.
        title: figure title.

    Returns:
        ``path``.
    """
    need = (
        "seat_acc",
        *(f"{p}_{i}" for p in ("susp_defl", "bump_stop_force", "rebound_stop_force") for i in _C4),
        *(f"{p}_{i}" for p in ("tyre_load", "lift_off") for i in _C4),
    )
    missing = [c for c in need if c not in response.channels]
    if missing:
        raise ValueError(f"plot_nonlinear_events needs channel {missing[0]!r} in the response")
    t = np.asarray(response.t)
    fig, axes = new_figure(4, 1, width=9.0, height=9.0, sharex=True)
    axes[0].plot(t, np.asarray(response["seat_acc"]), lw=0.8)
    axes[0].set_ylabel("seat acc.\n(m/s^2)")
    for i in _C4:
        axes[1].plot(t, 1e3 * np.asarray(response[f"susp_defl_{i}"]), lw=0.8, label=f"corner {i}")
        axes[2].plot(t, np.asarray(response[f"bump_stop_force_{i}"]), lw=0.8, color=f"C{i - 1}")
        axes[2].plot(
            t, -np.asarray(response[f"rebound_stop_force_{i}"]), lw=0.8, ls="--", color=f"C{i - 1}"
        )
        axes[3].plot(t, np.asarray(response[f"tyre_load_{i}"]), lw=0.8, color=f"C{i - 1}")
        off = np.asarray(response[f"lift_off_{i}"]) > 0.5
        if np.any(off):
            axes[3].fill_between(
                t,
                0,
                1,
                where=off,
                transform=axes[3].get_xaxis_transform(),
                color=f"C{i - 1}",
                alpha=0.15,
                lw=0,
            )
    axes[1].set_ylabel("susp. defl.\n(mm, extension +)")
    axes[1].legend(fontsize=8, ncol=4, loc="upper right")
    axes[2].set_ylabel("stop force (N)\nbump +, rebound -")
    axes[3].axhline(0, color="black", lw=0.8)
    axes[3].set_ylabel("tyre load (N)\nshaded: lift-off")
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
