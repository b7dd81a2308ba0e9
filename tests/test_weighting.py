"""ISO 2631-1 weightings: the Table A.2 constants, formulas, ISO 8041 reference values, the
sampled-signal filter (eager, jit, vmap, grad)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ride_jax._comfort import weighting as W

INF = math.inf
# ISO 2631-1:1997 Table A.2 (the same in ISO 8041), typed from the standard: Hz, and the quality
# factors; "-" in the table (a stage that is absent) is inf here, and a Q of an absent stage
# is None (not compared). Q1 = Q2 = 1/sqrt(2) for every weighting.
#           f1    f2     f3    f4    Q4    f5      Q5    f6    Q6
TABLE_A2 = {
    "Wk": (0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "Wd": (0.4, 100.0, 2.0, 2.0, 0.63, INF, None, INF, None),
    "Wf": (0.08, 0.63, INF, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80),
    "Wc": (0.4, 100.0, 8.0, 8.0, 0.63, INF, None, INF, None),
    "We": (0.4, 100.0, 1.0, 1.0, 0.63, INF, None, INF, None),
    "Wj": (0.4, 100.0, INF, INF, None, 3.75, 0.91, 5.32, 0.91),
}
FIELDS = ("f1", "f2", "f3", "f4", "q4", "f5", "q5", "f6", "q6")


def test_constants_are_those_of_table_a2():
    assert set(W.WEIGHTINGS) == set(TABLE_A2)
    for name, row in TABLE_A2.items():
        p = W.WEIGHTINGS[name]
        for field, value in zip(FIELDS, row, strict=True):
            if value is not None:
                assert getattr(p, field) == value, (name, field)
        assert p.k == 1.0


def _iso_formula(name, f):
    """Annex A written out directly from TABLE_A2 (independent of ride_jax's constants and of the
    module's polynomial assembly)."""
    f1, f2, f3, f4, q4, f5, q5, f6, q6 = TABLE_A2[name]
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w = lambda x: 2 * np.pi * x  # noqa: E731
    q = 1 / math.sqrt(2)
    h = s**2 / (s**2 + w(f1) / q * s + w(f1) ** 2)
    h = h / (1 + s / (q * w(f2)) + (s / w(f2)) ** 2)
    if math.isfinite(f4):
        num = 1 + s / w(f3) if math.isfinite(f3) else 1.0
        h = h * num / (1 + s / (q4 * w(f4)) + (s / w(f4)) ** 2)
    if math.isfinite(f5):
        h = h * (s**2 + w(f5) / q5 * s + w(f5) ** 2) / (s**2 + w(f6) / q6 * s + w(f6) ** 2)
    return h


@pytest.mark.parametrize("name", sorted(TABLE_A2))
def test_magnitude_and_phase_follow_the_formulas(name):
    f = np.geomspace(0.01, 400, 200)
    ref = _iso_formula(name, f)
    np.testing.assert_allclose(np.asarray(W.weighting_response(name, f)), ref, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(W.weighting(name, f)), np.abs(ref), rtol=1e-12)


def test_iso8041_reference_values():
    f_ref = 100 / (2 * np.pi)  # 15.915 Hz
    assert round(float(W.weighting("Wd", f_ref)), 4) == 0.1261
    assert round(float(W.weighting("Wc", f_ref)), 4) == 0.5145
    # ISO 2631-1 Table 3 (Wk, at the nominal frequencies): 1 Hz 0.482, 8 Hz 1.036.
    np.testing.assert_allclose(np.asarray(W.weighting("Wk", [1.0, 8.0])), [0.482, 1.036], atol=5e-4)


@pytest.mark.parametrize("name", ["Wk", "Wd", "Wc", "We", "Wf", "Wj"])
def test_sampled_sine_is_weighted_by_the_magnitude(name):
    dt = 1e-3
    freqs = [0.5, 0.8, 1.0, 2.0, 4.0, 8.0, 12.5, 16.0, 31.5, 50.0, 80.0]
    # Wf's 0.08 Hz high-pass settles slowly: give it a longer signal.
    t_end = 60.0 if name == "Wf" else 24.0
    t = np.arange(0, t_end, dt)
    x = np.sin(2 * np.pi * np.array(freqs)[:, None] * t[None, :] + 0.3)
    y = W.weight_signal(x, dt, name)
    keep = t >= t_end / 2  # after the start-up transient of the high-pass
    rms_out = np.sqrt(np.mean(y[:, keep] ** 2, axis=1))
    rms_in = np.sqrt(np.mean(x[:, keep] ** 2, axis=1))
    # 1 % of the weighted r.m.s.; where a weighting is below 1e-6 (Wf above ~20 Hz, -120 dB) the
    # start-up transient's leakage (~1e-8 absolute) is what remains, so allow 1e-6 absolute.
    expected = np.asarray(W.weighting(name, freqs)) * rms_in
    np.testing.assert_allclose(rms_out, expected, rtol=0.01, atol=1e-6)


def test_state_space_filter_matches_frequency_response():
    # FOH discretisation: its discrete frequency response is close to |W| at low dt f.
    dt = 1e-3
    ad, b0, b1, c, d = W.weighting_state_space("Wk", dt)
    f = np.array([1.0, 5.0, 20.0])
    z = np.exp(2j * np.pi * f * dt)
    n = ad.shape[0]
    h = np.array([c @ np.linalg.solve(zi * np.eye(n) - ad, b0 + zi * b1) + d for zi in z])
    np.testing.assert_allclose(
        np.abs(h), np.asarray(W.weighting("Wk", f)), rtol=(np.pi * 20 * dt) ** 2
    )


def test_bad_input():
    with pytest.raises(ValueError, match="unknown weighting"):
        W.weighting("Wq", 1.0)
    with pytest.raises(ValueError, match="freq_hz"):
        W.weighting("Wk", [-1.0])
    with pytest.raises(ValueError, match="freq_hz"):
        W.weighting("Wk", [np.inf])
    with pytest.raises(ValueError, match="dt"):
        W.weight_signal(np.ones(10), 0.0)
    with pytest.raises(ValueError, match="NaN"):
        W.weight_signal(np.array([0.0, np.nan, 1.0]), 0.01)


def _signals(n=3000, batch=4, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(batch, n)) * np.linspace(0.5, 2.0, batch)[:, None]


@pytest.mark.parametrize("name", ["Wk", "Wd", "Wf"])
def test_weight_signal_jit_vmap_equal_eager(name):
    dt = 2e-3
    x = _signals()
    eager = np.asarray(W.weight_signal(x, dt, name))
    jitted = jax.jit(lambda s: W.weight_signal(s, dt, name))(x)
    np.testing.assert_allclose(np.asarray(jitted), eager, rtol=1e-12, atol=1e-12 * abs(eager).max())
    vmapped = jax.vmap(lambda s: W.weight_signal(s, dt, name))(x)
    loop = np.stack([np.asarray(W.weight_signal(s, dt, name)) for s in x])
    np.testing.assert_allclose(np.asarray(vmapped), loop, rtol=1e-12, atol=1e-12 * abs(loop).max())
    np.testing.assert_allclose(loop, eager, rtol=1e-12, atol=1e-12 * abs(eager).max())


def test_weight_signal_is_linear_and_its_vjp_is_the_adjoint():
    # <W x, y> = <x, W^T y>: jax.vjp of the filter against the filter applied to basis vectors.
    dt, n = 5e-3, 64
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=n), rng.normal(size=n)
    matrix = np.stack([np.asarray(W.weight_signal(e, dt, "Wk")) for e in np.eye(n)], axis=1)
    np.testing.assert_allclose(np.asarray(W.weight_signal(x, dt, "Wk")), matrix @ x, atol=1e-12)
    _, vjp = jax.vjp(lambda s: W.weight_signal(s, dt, "Wk"), jnp.asarray(x))
    np.testing.assert_allclose(np.asarray(vjp(jnp.asarray(y))[0]), matrix.T @ y, atol=1e-12)


def test_traced_step_is_refused_by_name():
    with pytest.raises(ValueError, match="dt must be a concrete number"):
        jax.jit(W.weight_signal)(np.ones(10), 0.01)
