"""Designs that cannot exist are invalid everywhere (issue 39 item 4).

Four designs: ``x_seat = 30`` m (the car tips over: negative static tyre loads), ``k_susp =
1e-3`` N/m (a 0.0002 Hz mechanism), ``k_susp = -2e4`` N/m and ``m_sprung = 0`` (fields out of
range). Concrete: a ValueError naming the problem. Traced (jit, vmap): NaN, each invalid design
of a batch NaN and the valid ones equal to their unbatched values. ``jax.grad``: NaN, not 0 and
not a finite number. The references are independent: the static tyre loads by hand statics, the
lowest frequency from scipy's ``eigh`` of the numpy matrices of tests/helpers.py, a valid
design's response from the dense numpy reference and its gradient by central differences.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from helpers import (
    central_difference,
    frequency_response_reference,
    reference_matrices,
    stationary_rms_reference,
)

import ride_jax as rj

BASE = rj.paper_vehicle()
ROAD = rj.iso8608_road("C")
SPEED = 20.0  # m/s
# (field, invalid value, a valid value of the same field for the batch beside it)
CASES = [
    ("x_seat", 30.0, 0.3),
    ("k_susp", 1e-3, 2.0e4),
    ("k_susp", -2.0e4, 2.0e4),
    ("m_sprung", 0.0, 1200.0),
]
IDS = [f"{name}={value:g}" for name, value, _ in CASES]


def seat_aw(v):
    return rj.stationary_rms(v, ROAD, speed=SPEED, channels=("seat_acc",), weightings="Wk")[0]


def with_field(name):
    """``x -> seat a_w of BASE with field ``name`` = x`` (traceable: ``replace`` on a traced
    value only checks it as jit would)."""
    return lambda x: seat_aw(BASE.replace(**{name: x}))


# --- the independent facts the check rests on -----------------------------------------------


def test_the_cases_are_what_they_say():
    # x_seat = 30 m: moments about the front axle put the rear tyres in tension (hand statics
    # of the numpy reference matrices: K q = weight, then each tyre's k (u - z_wheel)).
    v = BASE.replace(x_seat=30.0)
    M, _, K, _, _ = reference_matrices(v)
    on = np.ones(10)
    on[4:6] = 0.0
    q = np.linalg.solve(K, -np.diag(M) * on * 9.80665)
    tyre_load = -np.asarray(v.k_tyre) * q[6:10]  # compression positive, flat road
    assert np.min(tyre_load) < 0
    np.testing.assert_allclose(rj.design_check(v).tyre_load, tyre_load, rtol=1e-10)
    # k_susp = 1e-3 N/m: scipy's generalised eigenvalues give a mode far below 0.01 Hz.
    M, _, K, _, _ = reference_matrices(BASE.replace(k_susp=1e-3))
    f_min = np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)[0]) / (2 * np.pi)
    assert f_min < 1e-3
    np.testing.assert_allclose(
        rj.design_check(BASE.replace(k_susp=1e-3)).min_frequency_hz, f_min, rtol=1e-6
    )


# --- concrete: a ValueError naming the problem ----------------------------------------------

ENTRY_POINTS = {
    "stationary_rms": seat_aw,
    "ride_metrics": lambda v: rj.ride_metrics(v, ROAD, speed=SPEED),
    "seat_metrics": lambda v: rj.seat_metrics(v, ROAD, speed=SPEED),
    "whole_body_metrics": lambda v: rj.whole_body_metrics(v, ROAD, speed=SPEED),
    "stationary_psd": lambda v: rj.stationary_psd(
        v, ROAD, np.array([1.0, 5.0]), speed=SPEED, channels=("seat_acc",)
    ),
    "frequency_response": lambda v: rj.frequency_response(v, np.array([1.0, 5.0])),
    "seat_transmissibility": lambda v: rj.seat_transmissibility(v, np.array([1.0, 5.0])),
    "modes": rj.modes,
    "assemble": rj.assemble,
    "simulate_metrics": lambda v: rj.simulate_metrics(
        v, rj.SineRoad(0.01, 2.0), speed=10.0, duration=0.5, dt=0.005
    ),
}


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
def test_tipping_car_refused_by_every_entry_point(entry):
    v = BASE.replace(x_seat=30.0)
    with pytest.raises(ValueError, match=r"static tyre load at corner 3 is -1\d\d\.\d N.*x_seat"):
        ENTRY_POINTS[entry](v)


@pytest.mark.parametrize("entry", ["stationary_rms", "ride_metrics", "modes", "simulate_metrics"])
def test_mechanism_refused(entry):
    with pytest.raises(ValueError, match=r"lowest natural frequency is 0.000\d+ Hz.*k_susp"):
        ENTRY_POINTS[entry](BASE.replace(k_susp=1e-3))


@pytest.mark.parametrize("name,value", [("k_susp", -2.0e4), ("m_sprung", 0.0)])
def test_out_of_range_fields_refused_concrete(name, value):
    with pytest.raises(ValueError, match=name):
        BASE.replace(**{name: value})


def test_occupant_car_that_tips_refused():
    passenger = rj.Occupant(name="passenger", x=60.0, y=-0.45)
    v = BASE.replace(occupants=(passenger,))
    tips = r"static tyre load.*occupant 'passenger' x = \d\d\.?\d* m, outside"
    with pytest.raises(ValueError, match=tips):
        seat_aw(v)
    assert not bool(rj.design_check(v).ok)


def test_nonlinear_simulate_refuses_tipping_car():
    v = BASE.replace(x_seat=30.0, bump_stop_gap=0.05, bump_stop_k=2.0e5)
    with pytest.raises(ValueError, match=r"simulate\(\): the static tyre load at corner 3"):
        rj.simulate(v, rj.SineRoad(0.01, 2.0), speed=10.0, duration=0.2, dt=0.002)


# --- traced: NaN, the rest of a batch untouched -----------------------------------------------


@pytest.mark.parametrize("name,value,_", CASES, ids=IDS)
def test_nan_under_jit(name, value, _):
    assert np.isnan(jax.jit(with_field(name))(value))
    assert not bool(jax.jit(lambda x: rj.assemble(BASE.replace(**{name: x})).valid)(value))


def test_vmapped_batch_invalid_nan_valid_untouched():
    for name, value, ok in CASES:
        x = jnp.array([ok, value])
        out = np.asarray(jax.vmap(with_field(name))(x))
        expect = float(seat_aw(BASE.replace(**{name: ok})))
        np.testing.assert_allclose(out[0], expect, rtol=1e-12, err_msg=name)
        assert np.isnan(out[1]), name


def test_concrete_batch_is_nan_not_refused():
    # A sweep's concrete batch: the invalid design's row is NaN, the valid one as unbatched.
    batch = jax.tree.map(lambda *a: jnp.stack(a), BASE, BASE.replace(x_seat=30.0))
    run = dict(speed=10.0, duration=0.5, dt=0.005)
    m = rj.simulate_metrics(batch, rj.SineRoad(0.01, 2.0), **run)
    one = rj.simulate_metrics(BASE, rj.SineRoad(0.01, 2.0), **run)
    np.testing.assert_allclose(m.rms["seat_acc"][0], one.rms["seat_acc"], rtol=1e-12)
    assert np.isnan(m.rms["seat_acc"][1])


# --- gradients: NaN, never 0 or finite --------------------------------------------------------


@pytest.mark.parametrize("name,value,_", CASES, ids=IDS)
def test_gradient_nan(name, value, _):
    g = jax.grad(with_field(name))(jnp.asarray(value))
    assert np.isnan(g), g
    # Forward mode too (the optimiser's jacfwd).
    assert np.isnan(jax.jacfwd(with_field(name))(jnp.asarray(value)))


def test_gradient_nan_time_domain():
    def aw(x):
        v = BASE.replace(x_seat=x)
        r = rj.simulate_metrics(v, rj.SineRoad(0.01, 2.0), speed=10.0, duration=0.5, dt=0.005)
        return r.rms["seat_acc"]

    assert np.isnan(jax.grad(aw)(30.0))
    assert np.isfinite(jax.grad(aw)(0.3))


def test_batch_gradient_nan_only_for_the_invalid_design():
    f = with_field("k_susp")
    x = jnp.array([2.0e4, -2.0e4, 3.0e4])
    g = np.asarray(jax.grad(lambda x: jnp.sum(jax.vmap(f)(x)))(x))
    assert np.isnan(g[1]) and np.all(np.isfinite(g[[0, 2]]))
    np.testing.assert_allclose(g[0], jax.grad(f)(2.0e4), rtol=1e-12)
    fd = central_difference(lambda k: float(f(k)), 3.0e4)
    np.testing.assert_allclose(g[2], fd, rtol=1e-5)


# --- a valid design: unchanged ------------------------------------------------------------------


def test_valid_design_values_match_the_references():
    model = rj.assemble(BASE)
    assert bool(model.valid) and bool(rj.design_check(BASE).ok)
    for got, ref in zip(model.matrices, reference_matrices(BASE), strict=True):
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
    f = np.array([0.5, 1.2, 4.0, 11.0])
    h = rj.frequency_response(BASE, f, channels=("seat_acc", "tyre_force_3"))
    ref = frequency_response_reference(BASE, f, ("seat_acc", "tyre_force_3"))
    np.testing.assert_allclose(h, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    # The dense reference samples the resonances on a fixed grid: 5e-3 (as test_frequency).
    aw = seat_aw(BASE)
    ref = stationary_rms_reference(BASE, ROAD, SPEED, ("seat_acc",), ("Wk",))[0]
    np.testing.assert_allclose(aw, ref, rtol=5e-3)


def test_design_check_agrees_with_assemble():
    for name, value, _ in CASES[:2]:
        v = BASE.replace(**{name: value})
        assert not bool(rj.design_check(v).ok)
        model = jax.jit(rj.assemble)(v)
        assert not bool(model.valid) and np.all(np.isnan(model.matrices.K))
        assert not bool(rj.design_check(model).ok)
    assert bool(rj.design_check(rj.assemble(BASE)).ok)
