"""ISO 2631-1 metrics: closed forms on sines and pulses, bands, zones, bad input."""

import math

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
