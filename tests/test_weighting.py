"""ISO 2631-1 weightings: formulas, ISO 8041 reference values, the sampled-signal filter."""

import math

import numpy as np
import pytest

from ride_jax._comfort import weighting as W


def _iso_formula(name, f):
    """Annex A written out directly (independent of the module's polynomial assembly)."""
    p = W.WEIGHTINGS[name]
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w = lambda x: 2 * np.pi * x  # noqa: E731
    q = 1 / math.sqrt(2)
    h = s**2 / (s**2 + w(p.f1) / q * s + w(p.f1) ** 2)
    h = h / (1 + s / (q * w(p.f2)) + (s / w(p.f2)) ** 2)
    num = 1 + s / w(p.f3) if math.isfinite(p.f3) else 1.0
    h = h * p.k * num / (1 + s / (p.q4 * w(p.f4)) + (s / w(p.f4)) ** 2)
    if math.isfinite(p.f5):
        h = (
            h
            * (s**2 + w(p.f5) / p.q5 * s + w(p.f5) ** 2)
            / (s**2 + w(p.f6) / p.q6 * s + w(p.f6) ** 2)
        )
    return h


@pytest.mark.parametrize("name", sorted(W.WEIGHTINGS))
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


@pytest.mark.parametrize("name", ["Wk", "Wd", "Wc", "We", "Wf"])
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
