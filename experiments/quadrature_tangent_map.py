"""The stationary quadrature's resonance panels by a tangent map: measured, not adopted.

Near a mode the integrand is close to a Lorentzian in ``x = ln f``, ``1 / (1 + u^2)`` with
``u = (x - x_k) / zeta_k``, which ``u = tan(theta)`` makes flat. This places the library's
breakpoints (``ride_jax._response.frequency._grid``'s) and, in each panel that lies inside a lightly
damped mode's local region (``|u| <= max(GRID.offsets)`` at both ends; the panel's mode is the
one whose Lorentzian is largest at its midpoint), takes the Gauss-Legendre nodes in ``theta``
instead of ``x``: the same number of nodes. It prints the worst relative error of the seat and
head a_w on ``benchmark_frequency.py``'s validation sample (its 20 000-node numpy reference),
for the library's quadrature and for the map applied to modes below each damping ratio::

    python experiments/quadrature_tangent_map.py

BENCHMARKS.md (2026-12-18, fourteenth session) has the figures: every mapped variant is worse.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import ride_jax as rj  # noqa: E402
from ride_jax._model.assembly import as_model  # noqa: E402
from ride_jax._response import frequency as F  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from benchmark_frequency import _numpy_inputs, _take, numpy_aw, random_designs  # noqa: E402

ROAD = rj.iso8608_road("C")
SPEED = 80 / 3.6
IDX = F.channel_index(("seat_acc", "head_acc"))


def validation_sample(seed: int = 1) -> rj.Vehicle:
    """benchmark_frequency.py's (seed 1): 40 designs and the same with 0.35x damping, lightest
    >= 0.02."""
    val = random_designs(40, seed=seed, spread=1.0)
    light = val.replace(
        **{n: getattr(val, n) * 0.35 for n in ("c_susp", "c_seat", "c_body", "c_head")}
    )
    val = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), val, light)
    zeta = np.asarray(jax.vmap(lambda v: jnp.min(rj.modes(v).damping_ratio))(val))
    return _take(val, np.flatnonzero(zeta >= 0.02))


def nodes(x_k, zeta, light: float, grid=F.GRID):
    """Nodes (Hz) and weights (Hz) on the library's breakpoints, the panels of modes with damping
    ratio below ``light`` mapped (0: none, the library's quadrature)."""
    x_lo, x_hi = np.log(ROAD.n_min * SPEED), np.log(ROAD.n_max * SPEED)
    base = x_lo + (x_hi - x_lo) * np.linspace(0, 1, grid.n_base + 1)
    w = np.clip(zeta, F.ZETA_UNDAMPED, grid.zeta_ref)
    local = x_k[:, None] + w[:, None] * np.asarray(grid.offsets)[None]
    outer = x_k[:, None] + np.asarray(grid.span)[None]
    pts = np.clip(np.concatenate([local.ravel(), outer.ravel()]), x_lo, x_hi)
    breaks = np.sort(np.concatenate([base, pts]))
    reach = max(grid.offsets) * (1 + 1e-9)
    xi, wi = np.polynomial.legendre.leggauss(grid.order)
    xs, ws = [], []
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        mid = 0.5 * (a + b)
        inside = [
            (1 / (1 + ((mid - x_k[j]) / w[j]) ** 2), j)
            for j in range(len(x_k))
            if zeta[j] < light and max(abs(a - x_k[j]), abs(b - x_k[j])) <= reach * w[j]
        ]
        if not inside:
            h = 0.5 * (b - a)
            xs.append(mid + h * xi)
            ws.append(h * wi)
            continue
        k = max(inside)[1]
        ta, tb = np.arctan((a - x_k[k]) / w[k]), np.arctan((b - x_k[k]) / w[k])
        h = 0.5 * (tb - ta)
        u = np.tan(0.5 * (ta + tb) + h * xi)
        xs.append(x_k[k] + w[k] * u)
        ws.append(h * wi * w[k] * (1 + u * u))  # dx = w (1 + u^2) dtheta
    f = np.exp(np.concatenate(xs))
    return f, np.concatenate(ws) * f  # df = f dx


def main() -> int:
    val = validation_sample()
    n = len(val.m_sprung)
    mats, rows, wb = _numpy_inputs(val)
    gd = float(ROAD.gd_n0)
    ref = np.array(
        [numpy_aw(_take(mats, i), _take(rows, i), wb[i], SPEED, gd, 20000) for i in range(n)]
    )
    resonances = jax.jit(lambda v: F._modal_resonances(as_model(v))[:2])
    psd = jax.jit(lambda v, f: F._output_psd(as_model(v), ROAD, SPEED, f, IDX, ("Wk", "Wk")))
    print(f"{n} designs; worst relative error of seat and head a_w")
    for light in (0.0, 0.05, 0.03):
        got = []
        for i in range(n):
            v = _take(val, i)
            f, w = nodes(*map(np.asarray, resonances(v)), light)
            got.append(np.sqrt(w @ np.asarray(psd(v, jnp.asarray(f)))))
        err = float(np.max(np.abs(np.array(got) / ref - 1)))
        label = "none mapped (the library)" if light == 0 else f"modes below {light} mapped"
        print(f"  {label:<28} {len(f)} nodes  {err:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
