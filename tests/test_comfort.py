"""ISO 2631-1 metrics: closed forms on sines and pulses, bands, zones, bad input."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ride_jax._app.plot import COMFORT_BANDS
from ride_jax._comfort import metrics as C


def test_metrics_of_a_sine_closed_form():
    # Unweighted sine of amplitude A: rms A/sqrt2, crest sqrt2, VDV (3/8 A^4 T)^(1/4).
    dt, T, A = 1e-3, 20.0, 0.8
    t = np.arange(0, T, dt)
    x = A * np.sin(2 * np.pi * 2.0 * t)
    m = C.comfort_metrics(x, dt, weighting=None)
    np.testing.assert_allclose(m.aw, A / math.sqrt(2), rtol=1e-6)
    np.testing.assert_allclose(m.crest_factor, math.sqrt(2), rtol=1e-5)
    np.testing.assert_allclose(m.vdv, (3 / 8 * A**4 * T) ** 0.25, rtol=1e-6)
    np.testing.assert_allclose(m.mtvv, A / math.sqrt(2), rtol=1e-3)  # whole periods per window
    assert m.basic_method_adequate


def test_weighted_rms_uses_the_weighting():
    from ride_jax._comfort.weighting import weighting

    dt = 1e-3
    t = np.arange(0, 30.0, dt)
    x = np.sin(2 * np.pi * 6.3 * t)
    aw = C.weighted_rms(x[None, :], dt, "Wk")[0]
    np.testing.assert_allclose(aw, float(weighting("Wk", 6.3)) / math.sqrt(2), rtol=5e-3)


def test_shock_trips_the_clause_6_3_rule():
    dt = 1e-3
    t = np.arange(0, 60.0, dt)
    x = 0.05 * np.sin(2 * np.pi * 1.0 * t)
    x[30000:30050] += 20.0  # one 50 ms shock
    m = C.comfort_metrics(x, dt, weighting=None)
    assert m.crest_factor > 9 and m.mtvv_ratio > 1.5 and m.vdv_ratio > 1.75
    assert not m.basic_method_adequate


def test_running_rms_window():
    dt = 0.01
    x = np.zeros(500)
    x[200:300] = 2.0  # a 1 s block of 2 m/s^2
    r = C.running_rms(x, dt, tau=1.0, weighting=None)
    assert r.shape == (401,)
    np.testing.assert_allclose(r.max(), 2.0)
    np.testing.assert_allclose(C.mtvv(x, dt, weighting=None), 2.0)


def test_total_value_k_factors():
    np.testing.assert_allclose(C.total_value(0.3, 0.4, 0.0), 0.5)
    np.testing.assert_allclose(
        C.total_value(0.3, 0.4, 1.0, kind="health"), math.sqrt(0.42**2 + 0.56**2 + 1)
    )


@pytest.mark.parametrize(
    "aw, main, all_",
    [
        (0.1, "not uncomfortable", ("not uncomfortable",)),
        (0.4, "a little uncomfortable", ("a little uncomfortable",)),
        (0.55, "a little uncomfortable", ("a little uncomfortable", "fairly uncomfortable")),
        (0.6, "fairly uncomfortable", ("a little uncomfortable", "fairly uncomfortable")),
        (0.85, "fairly uncomfortable", ("fairly uncomfortable", "uncomfortable")),
        (1.3, "uncomfortable", ("uncomfortable", "very uncomfortable")),
        (2.2, "very uncomfortable", ("very uncomfortable", "extremely uncomfortable")),
        (5.0, "extremely uncomfortable", ("extremely uncomfortable",)),
    ],
)
def test_comfort_band(aw, main, all_):
    band = C.comfort_band(aw)
    assert band.main == main
    assert band.all == all_


def test_bands_agree_with_the_plot_shading():
    assert C.ANNEX_C_BANDS == COMFORT_BANDS


def test_health_caution_zone():
    np.testing.assert_allclose(C.health_caution_zone(8.0), (0.43, 0.86))
    lo, hi = C.health_caution_zone(2.0)  # B.1: a_w T^1/2 constant
    np.testing.assert_allclose((lo, hi), (0.86, 1.72))
    lo4, _ = C.health_caution_zone(0.5, equation="B.2")
    np.testing.assert_allclose(lo4, 0.43 * 16**0.25)
    assert C.health_assessment(0.3, 8.0) == "below"
    assert C.health_assessment(0.6, 8.0) == "caution"
    assert C.health_assessment(1.0, 8.0) == "above"


def test_griffin_bands():
    g = C.griffin_assessment(0.121, 9.43)  # the paper's seat
    assert g == {"within_24h_band": True, "seat_frequency_amplifies": False}
    assert C.griffin_assessment(0.6, 2.0) == {
        "within_24h_band": False,
        "seat_frequency_amplifies": True,
    }


def test_bad_input():
    with pytest.raises(ValueError, match="NaN"):
        C.weighted_rms(np.array([0.0, np.nan, 1.0]), 0.01)
    with pytest.raises(ValueError, match="shorter than"):
        C.running_rms(np.ones(50), 0.01, tau=1.0)
    with pytest.raises(ValueError, match="dt"):
        C.vdv(np.ones(50), 0.0)
    with pytest.raises(ValueError, match="dt"):
        C.crest_factor(np.ones(50), -1.0)
    with pytest.raises(ValueError, match="unknown weighting"):
        C.weighted_rms(np.ones(50), 0.01, "Wz")
    with pytest.raises(ValueError, match="aw"):
        C.comfort_band(-0.1)
    with pytest.raises(ValueError, match="exposure_h"):
        C.health_caution_zone(30.0)


# --- jit, vmap and grad give the eager values ---------------------------------------------------

DT = 2e-3


def _batch(n=2500, batch=3, seed=3):
    """Random signals with a shock each (so that MTVV, crest factor and VDV see a peak)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(batch, n)) * np.array([0.3, 1.0, 2.5])[:batch, None]
    x[:, n // 2 : n // 2 + 20] += 4.0
    return x


SCALAR_METRICS = {
    "weighted_rms": lambda s, w="Wk": C.weighted_rms(s, DT, w),
    "vdv": lambda s, w="Wk": C.vdv(s, DT, w),
    "mtvv": lambda s, w="Wk": C.mtvv(s, DT, weighting=w),
    "crest_factor": lambda s, w="Wk": C.crest_factor(s, DT, w),
}


@pytest.mark.parametrize("weighting", ["Wk", "Wd", None])
@pytest.mark.parametrize("name", sorted(SCALAR_METRICS))
def test_jit_and_vmap_equal_eager(name, weighting):
    f = SCALAR_METRICS[name]
    x = _batch()
    loop = np.array([float(f(s, weighting)) for s in x])  # eager, one signal at a time
    batched = np.asarray(f(x, weighting))
    jitted = np.asarray(jax.jit(lambda s: f(s, weighting))(x))
    vmapped = np.asarray(jax.vmap(lambda s: f(s, weighting))(x))
    np.testing.assert_allclose(batched, loop, rtol=1e-12)
    np.testing.assert_allclose(jitted, loop, rtol=1e-12)
    np.testing.assert_allclose(vmapped, loop, rtol=1e-12)


def test_running_rms_and_comfort_metrics_under_jit_and_vmap():
    x = _batch()
    run = lambda s: C.running_rms(s, DT, tau=1.0)  # noqa: E731
    loop = np.stack([np.asarray(run(s)) for s in x])
    np.testing.assert_allclose(np.asarray(jax.jit(run)(x)), loop, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(jax.vmap(run)(x)), loop, rtol=1e-12)
    eager = [C.comfort_metrics(s, DT).to_dict() for s in x]
    batched = jax.vmap(jax.jit(lambda s: C.comfort_metrics(s, DT)))(x).to_dict()
    for key in eager[0]:
        want = [e[key] for e in eager]
        if key == "duration":
            assert batched[key] == want[0] == x.shape[1] * DT
        elif key == "basic_method_adequate":
            assert batched[key] == want
        else:
            np.testing.assert_allclose(batched[key], want, rtol=1e-12, err_msg=key)


def _central_difference(f, x, direction):
    """Directional derivative by central differences, step sqrt(eps) times the signal's scale,
    and the round-off bound of the difference (about eps |f| / h)."""
    eps = np.finfo(float).eps
    h = math.sqrt(eps) * float(np.max(np.abs(x)))
    fd = (float(f(x + h * direction)) - float(f(x - h * direction))) / (2 * h)
    return fd, 10 * eps * abs(float(f(x))) / h


@pytest.mark.parametrize("name", ["weighted_rms", "vdv", "mtvv", "crest_factor"])
def test_grad_against_central_differences(name):
    f = lambda s: SCALAR_METRICS[name](s)  # noqa: E731
    x = _batch(n=1500)[1]
    rng = np.random.default_rng(7)
    g = np.asarray(jax.grad(f)(jnp.asarray(x)))
    for _ in range(3):
        v = rng.normal(size=x.shape)
        fd, round_off = _central_difference(f, x, v)
        # Truncation (h^2 times the third derivative, about 1e-8 relative) and round-off.
        np.testing.assert_allclose(g @ v, fd, rtol=1e-6, atol=round_off)
    # and the gradient of the jitted function is the same
    np.testing.assert_allclose(np.asarray(jax.jit(jax.grad(f))(x)), g, rtol=1e-12, atol=1e-15)


def test_a_metric_compiles_once_for_repeated_shapes():
    x = _batch()
    f = jax.jit(lambda s: C.vdv(s, DT))
    f(x)
    f(x + 1.0)
    assert f._cache_size() == 1


def test_bad_input_under_jit():
    # A traced step cannot set the FFT length; a traced signal is not checked for NaN (it cannot
    # be), but its shape is.
    with pytest.raises(ValueError, match="dt must be a concrete number"):
        jax.jit(C.weighted_rms)(np.ones(50), 0.01)
    with pytest.raises(ValueError, match="tau must be a concrete number"):
        jax.jit(lambda s, t: C.mtvv(s, 0.01, tau=t))(np.ones(500), 1.0)
    with pytest.raises(ValueError, match="at least 2 samples"):
        jax.jit(lambda s: C.vdv(s, 0.01))(np.ones(1))
    with pytest.raises(ValueError, match="one signal"):
        jax.jit(lambda s: C.comfort_metrics(s, 0.01))(np.ones((2, 500)))
