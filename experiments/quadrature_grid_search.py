"""The stationary quadrature's breakpoints tuned at 252 nodes: measured, not adopted.

``benchmark_frequency.py`` matches accuracy: numpy's log grid gets the smallest size whose worst
error on its validation sample is no larger than ride_jax's. ride_jax's 252 nodes err 2.97e-4
there, and numpy needs 768 nodes (1.59e-4); 512 err 1.7e-3 and 1 024 1.2e-5. So a quadrature
below 1.59e-4 at the same cost would raise the ratio by up to 1 024 / 768. This asks whether
the breakpoints can get there, and whether what it finds holds on designs it was not tuned on.

It runs the library's own quadrature (``ride_jax._response.frequency.model_stationary_rms``:
``n_base``
equal panels in ln f, and around each mode breakpoints at ``ln f_k + zeta_k o`` for the offsets
``o`` and ``ln f_k + d`` for the span ``d``; ``order`` Gauss-Legendre points a panel) with the
offsets and span of its :class:`ride_jax.Grid` as traced arrays, so that one compiled program
serves every trial of a family. Nelder-Mead tunes the
offsets of two families of 252 nodes on a training set, the largest of (worst error on the
benchmark's sample) / 1e-4 and (worst error on lightly damped designs) / 1.3e-3:

- order 2, the library's structure: 9 symmetric offsets and a span;
- order 3: 7 symmetric offsets, no span, 14 base panels.

The training set is ``benchmark_frequency.py``'s validation sample (seat and head a_w against its
20 000-node numpy reference), and 60 designs whose lightest mode has a damping ratio of
0.002-0.02, each at a speed of 5-40 m/s, on identical, independent and coherent tracks (seat and
head a_w, a suspension deflection and a tyre force, against a 13 000-node library grid, itself
within 2e-14 of one twice as fine). The held-out set is the same from other seeds. It prints
each candidate's worst errors on both::

    python experiments/quadrature_grid_search.py

BENCHMARKS.md (2026-12-18, fifteenth session) has the figures: tuned offsets halve the error on
the training set and not on the held-out one; only a higher order everywhere (378 nodes) is
robustly better, and ``benchmark_frequency.py`` with it kept its ratio (65.9x / 69.0x on one
device / two, against 65.3x / 73.0x), as numpy's matched grid grew as much.
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import ride_jax as rj  # noqa: E402
from ride_jax._model.assembly import as_model  # noqa: E402
from ride_jax._response import frequency as F  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from benchmark_frequency import _numpy_inputs, _take, numpy_aw, random_designs  # noqa: E402
from quadrature_tangent_map import ROAD, SPEED, validation_sample  # noqa: E402

AW = (("seat_acc", "head_acc"), ("Wk", "Wk"))
MIXED = (("seat_acc", "head_acc", "susp_defl_1", "tyre_force_3"), ("Wk", "Wk", None, None))
TRACKS = ("identical", "independent", "coherent")
# Reference grid: 13 000 nodes (a grid twice as fine agreed to 2e-14).
FINE = (
    3000,
    np.concatenate([-np.geomspace(40, 0.05, 60), [0], np.geomspace(0.05, 40, 60)]),
    F.GRID.span,
    4,
)


def light_sample(n: int, seed: int) -> tuple[rj.Vehicle, np.ndarray]:
    """``n`` designs (every field 0.4-2.5x the paper's) with the dampers scaled so that the lightest
    mode has a damping ratio of 0.002-0.02 (log-uniform), and a speed of 5-40 m/s for each."""
    v = random_designs(n, seed=seed, spread=1.5)
    zeta = np.asarray(jax.vmap(lambda d: jnp.min(rj.modes(d).damping_ratio))(v))
    rng = np.random.default_rng(seed + 7)
    scale = jnp.asarray(np.exp(rng.uniform(np.log(0.002), np.log(0.02), n)) / zeta)
    dampers = ("c_susp", "c_seat", "c_body", "c_head")
    v = v.replace(
        **{k: getattr(v, k) * scale.reshape(-1, *[1] * (getattr(v, k).ndim - 1)) for k in dampers}
    )
    return v, np.exp(rng.uniform(np.log(5), np.log(40), n))


@functools.cache
def _rms_program(channels, n_base: int, order: int):
    """The library's ``model_stationary_rms`` over a batch (design and speed per row), with the
    grid's offsets and span as traced arrays: one compiled program serves every trial of a
    family (``_grid`` only needs ``n_base`` and ``order`` static)."""
    idx = F.channel_index(channels[0])

    def one(vehicle, road, speed, offsets, span):
        grid = F.Grid(n_base=n_base, offsets=offsets, span=span, order=order)
        return F.model_stationary_rms(as_model(vehicle), road, speed, idx, channels[1], grid)

    def batch(v, road, speed, offsets, span):
        row = lambda a: one(a[0], road, a[1], offsets, span)  # noqa: E731
        return jax.lax.map(row, (v, speed), batch_size=32)

    return jax.jit(batch)


def rms(grid, v, speed, road, channels) -> np.ndarray:
    """Seat-and-head (or ``channels``) r.m.s. of every design on ``grid``, ``(n_base, offsets,
    span, order)``."""
    n_base, offsets, span, order = grid
    program = _rms_program(channels, n_base, order)
    offsets, span = (jnp.asarray(x, dtype=float) for x in (offsets, span))
    return np.asarray(program(v, road, jnp.asarray(speed), offsets, span))


def cases(seed_benchmark: int, seed_light: int) -> list[tuple]:
    """(designs, speeds, road, channels, reference) for the benchmark's sample and three tracks."""
    v1 = validation_sample(seed_benchmark)
    n1 = len(v1.m_sprung)
    mats, rows, wb = _numpy_inputs(v1)
    gd = float(ROAD.gd_n0)
    ref = np.array(
        [numpy_aw(_take(mats, i), _take(rows, i), wb[i], SPEED, gd, 20000) for i in range(n1)]
    )
    out = [(v1, np.full(n1, SPEED), ROAD, AW, ref)]
    v2, speed = light_sample(60, seed_light)
    for tracks in TRACKS:
        road = rj.iso8608_road("C", tracks=tracks)
        out.append((v2, speed, road, MIXED, rms(FINE, v2, speed, road, MIXED)))
    return out


def worst_errors(case_list, grid) -> tuple[float, float]:
    """Worst relative error on the benchmark's sample, and on the lightly damped designs."""
    errors = [
        float(np.max(np.abs(rms(grid, v, speed, road, channels) / ref - 1)))
        for v, speed, road, channels, ref in case_list
    ]
    return errors[0], max(errors[1:])


def symmetric(o) -> tuple[float, ...]:
    return tuple(-x for x in o[::-1]) + (0.0,) + tuple(o)


FAMILIES = {  # name: (parameters -> (n_base, offsets, span, order), start)
    "order 2, 9 offsets + span": (
        lambda p: (16, symmetric(p[:4]), (-p[4], p[4]), 2),
        [*F.GRID.offsets[5:], F.GRID.span[1]],
    ),
    "order 3, 7 offsets": (lambda p: (14, symmetric(p), (), 3), [1.0, 4.0, 15.0]),
}


def main() -> int:
    train = cases(1, 3)
    held = cases(11, 5)
    library = (F.GRID.n_base, F.GRID.offsets, F.GRID.span, F.GRID.order)
    candidates = {
        "the library (order 2)": library,
        "order 3 everywhere (378 nodes)": (*library[:3], 3),
    }
    for name, (make, start) in FAMILIES.items():

        def objective(p, make=make):
            e1, e2 = worst_errors(train, make(np.exp(p)))
            return max(e1 / 1e-4, e2 / 1.3e-3)

        fit = minimize(objective, np.log(start), method="Nelder-Mead", options=dict(maxfev=150))
        candidates[f"{name}, tuned"] = make(np.exp(fit.x))
    print("worst relative error: benchmark sample / lightly damped designs")
    for name, grid in candidates.items():
        t1, t2 = worst_errors(train, grid)
        h1, h2 = worst_errors(held, grid)
        print(f"  {name:<34} train {t1:.2e} / {t2:.2e}   held out {h1:.2e} / {h2:.2e}")
        if "tuned" in name:
            print(
                f"    offsets {np.round(grid[1], 3).tolist()}, span {np.round(grid[2], 3).tolist()}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
