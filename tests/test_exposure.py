"""Exposure: A(8) and VDV closed forms, Annex B zones from eqs. B.1/B.2, MSDV of a sine through
|Wf| written here from ISO 2631-1 Table A.2, the exponential running r.m.s. against the integral
evaluated by quadrature and against the tone-burst responses derived analytically, bad input."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

import ride_jax as rj
from ride_jax._comfort import exposure as E

HOUR = 3600.0


def wf_magnitude(f):
    """|Wf(f)| from ISO 2631-1 Table A.2 (f1 0.08, f2 0.63, f4 0.25 Q4 0.86, f5 0.0625 Q5 0.80,
    f6 0.10 Q6 0.80), written independently of ride_jax._comfort.weighting."""
    s = 2j * np.pi * f
    w = {k: 2 * np.pi * v for k, v in dict(f1=0.08, f2=0.63, f4=0.25, f5=0.0625, f6=0.10).items()}
    q = 1 / math.sqrt(2)
    hh = s**2 / (s**2 + w["f1"] * s / q + w["f1"] ** 2)
    hl = 1 / (1 + s / (q * w["f2"]) + (s / w["f2"]) ** 2)
    ht = 1 / (1 + s / (0.86 * w["f4"]) + (s / w["f4"]) ** 2)
    hs = (s**2 + w["f5"] * s / 0.80 + w["f5"] ** 2) / (s**2 + w["f6"] * s / 0.80 + w["f6"] ** 2)
    return abs(hh * hl * ht * hs)


# --- A(8) and VDV ------------------------------------------------------------------------------


def test_daily_exposure_closed_forms():
    # A(8) = k a_w sqrt(T / 8 h), k = 1.4 horizontal, 1 vertical (Directive 2002/44/EC Annex B).
    np.testing.assert_allclose(rj.daily_exposure(0.4, 8.0, axis="x"), 0.56, rtol=1e-15)
    np.testing.assert_allclose(rj.daily_exposure(0.4, 2.0, axis="z"), 0.2, rtol=1e-15)
    np.testing.assert_allclose(rj.daily_exposure([0.1, 0.3], 4.5, axis="y"), [0.105, 0.315])
    # Time at which a constant a_w reaches 0.5 m/s^2 on a horizontal axis: 8 h (0.5/(1.4 a_w))^2.
    for aw in (0.2, 0.357, 0.9):
        t = rj.exposure_time_to_reach(aw, 0.5, axis="x")
        np.testing.assert_allclose(t, 8.0 * (0.5 / (1.4 * aw)) ** 2, rtol=1e-14)
        np.testing.assert_allclose(rj.exposure_time_to_reach(aw, 1.15), 8 * (1.15 / aw) ** 2)
        if t <= 24:
            np.testing.assert_allclose(rj.daily_exposure(aw, t, axis="x"), 0.5, rtol=1e-14)
    assert rj.exposure_time_to_reach(0.0) == math.inf


def test_daily_vdv_closed_forms():
    # VDV(T) = k VDV_meas (T / T_meas)^(1/4): a 10-minute VDV of 4 m/s^1.75 over a 4 h day.
    np.testing.assert_allclose(rj.daily_vdv(4.0, 600.0, 4.0), 4.0 * 24.0**0.25, rtol=1e-15)
    np.testing.assert_allclose(rj.daily_vdv(4.0, 600.0, 4.0, axis="y"), 1.4 * 4.0 * 24.0**0.25)
    # Time to the VDV action value: T_meas (9.1 / (k VDV))^4, and back.
    t = rj.vdv_exposure_time_to_reach(4.0, 600.0, 9.1, axis="x")
    np.testing.assert_allclose(t, 600.0 / HOUR * (9.1 / 5.6) ** 4, rtol=1e-14)
    np.testing.assert_allclose(rj.daily_vdv(4.0, 600.0, t, axis="x"), 9.1, rtol=1e-14)
    # A sine of amplitude B over T has VDV (3/8 B^4 T)^(1/4); doubling T multiplies it by 2^(1/4).
    b, t_meas = 0.9, 100.0
    v = (3 / 8 * b**4 * t_meas) ** 0.25
    np.testing.assert_allclose(rj.daily_vdv(v, t_meas, 2 * t_meas / HOUR), v * 2**0.25)


def test_directive_values_agree_with_the_estimated_vdv():
    # The directive's VDV values are the estimated VDV (1.4 a_w T^(1/4), ISO 2631-1 6.3.3) of its
    # A(8) values over 8 h: 1.4 * 0.5 * 28800^(1/4) = 9.12, 1.4 * 1.15 * 28800^(1/4) = 20.98.
    np.testing.assert_allclose(rj.estimated_vdv(rj.EU_A8_ACTION, 8 * HOUR), 9.1, rtol=3e-3)
    np.testing.assert_allclose(rj.estimated_vdv(rj.EU_A8_LIMIT, 8 * HOUR), 21.0, rtol=3e-3)
    np.testing.assert_allclose(rj.estimated_vdv(1.0, 16.0, factor=3**0.25), 2 * 3**0.25)


def test_assessment_verdicts_and_governing_axis():
    # Exactly the action value is not "exceeded" (Article 5).
    r = rj.exposure_assessment(0.5, 8.0)
    assert r.a8 == pytest.approx(0.5, rel=1e-15) and r.a8_verdict == "below action value"
    assert r.time_to_action_h == pytest.approx(8.0, rel=1e-14)
    r = rj.exposure_assessment({"x": 0.4, "z": 0.5}, 8.0)  # x: 1.4 * 0.4 = 0.56 > 0.5
    assert r.a8_axis == "x" and r.a8 == pytest.approx(0.56)
    assert r.a8_verdict == "above action value"
    assert r.time_to_action_h == pytest.approx(8 * (0.5 / 0.56) ** 2)
    assert r.time_to_limit_h == pytest.approx(8 * (1.15 / 0.56) ** 2)
    assert r.health_aw == pytest.approx(0.56)
    r = rj.exposure_assessment({"y": 0.83}, 8.0)  # 1.162 > 1.15
    assert r.a8_verdict == "above limit value" and list(r.aw) == ["y"]
    # Estimated VDV over 8 h: 1.4 * 1.4 * 0.83 * 28800^(1/4) > 21 m/s^1.75.
    assert r.vdv_source == "estimated"
    assert r.vdv == pytest.approx(1.4 * 1.4 * 0.83 * (8 * HOUR) ** 0.25)
    assert r.vdv_verdict == "above limit value"
    # Measured VDV: extrapolated from its own duration.
    r = rj.exposure_assessment({"z": 0.3}, 2.0, vdv={"z": 3.0}, measured_s=300.0)
    assert r.vdv_source == "measured"
    assert r.vdv == pytest.approx(3.0 * (2 * HOUR / 300.0) ** 0.25)
    assert r.vdv_time_to_action_h == pytest.approx(300.0 / HOUR * (9.1 / 3.0) ** 4)


def test_assessment_to_dict_is_json():
    r = rj.exposure_assessment({"x": 0.0, "z": 0.2}, 1.0, aw_wf=0.05)
    d = r.to_dict()
    text = json.dumps(d, allow_nan=False)  # inf times became None
    assert json.loads(text)["caution_zone_b1"] == list(r.caution_zone_b1)
    assert d["msdv"] == pytest.approx(0.05 * math.sqrt(HOUR))
    assert d["time_to_action_h"] == pytest.approx(8 * (0.5 / 0.2) ** 2)
    r0 = rj.exposure_assessment({"z": 0.0}, 1.0).to_dict()
    assert r0["time_to_action_h"] is None and r0["vdv_time_to_limit_h"] is None


# --- Annex B ------------------------------------------------------------------------------------


def test_annex_b_zones_for_the_exposure_time():
    r = rj.exposure_assessment(0.5, 8.0)
    np.testing.assert_allclose(r.caution_zone_b1, (0.43, 0.86))  # ISO 2631-1 Annex B at 8 h
    np.testing.assert_allclose(r.caution_zone_b2, (0.43, 0.86))
    assert r.health_b1 == r.health_b2 == "caution"
    for t in (1 / 6, 0.5, 2.0, 4.0, 13.0, 24.0):
        r = rj.exposure_assessment({"x": 0.3, "z": 0.2}, t)
        # eq. B.1: a_w T^(1/2) constant, eq. B.2: a_w T^(1/4) constant, through the 8 h zone.
        b1 = (0.43 * math.sqrt(8 / t), 0.86 * math.sqrt(8 / t))
        b2 = (0.43 * (8 / t) ** 0.25, 0.86 * (8 / t) ** 0.25)
        np.testing.assert_allclose(r.caution_zone_b1, b1, rtol=1e-14)
        np.testing.assert_allclose(r.caution_zone_b2, b2, rtol=1e-14)
        a = 1.4 * 0.3  # the highest k a_w
        assert r.health_b1 == ("below" if a < b1[0] else "caution" if a <= b1[1] else "above")
        assert r.health_b2 == ("below" if a < b2[0] else "caution" if a <= b2[1] else "above")
    r = rj.exposure_assessment(0.5, 0.1)  # 6 min: outside the zone's 10 min-24 h
    assert r.caution_zone_b1 is None and r.health_b2 is None
    assert r.a8 == pytest.approx(0.5 * math.sqrt(0.1 / 8))


# --- motion sickness ---------------------------------------------------------------------------


def test_msdv_of_a_sine_through_wf():
    # a = A sin(2 pi f t) weighted by Wf: steady state |Wf(f)| A sin(...), so between T1 and T2
    # (whole periods) MSDV^2 grows by |Wf(f)|^2 A^2 / 2 (T2 - T1) exactly; the start-up transient
    # (shared by both) cancels in the difference.
    f, amp, dt = 0.2, 1.5, 0.05
    t = np.arange(0, 2000.0, dt)
    x = amp * np.sin(2 * np.pi * f * t)
    m2 = rj.motion_sickness_dose(x, dt) ** 2
    m1 = rj.motion_sickness_dose(x[: t.size // 2], dt) ** 2
    expected = wf_magnitude(f) ** 2 * amp**2 / 2 * 1000.0
    # The weighting is causal, so both runs share the transient to the FFT padding's exp(-30).
    np.testing.assert_allclose(m2 - m1, expected, rtol=1e-9)
    # The whole-signal MSDV differs from the stationary form only by the transient, whose energy
    # (a few seconds of the Wf poles' decay) is 0.07 % of 2000 s here: asserted to 0.2 %.
    stationary = rj.motion_sickness_dose_stationary(wf_magnitude(f) * amp / math.sqrt(2), 2000.0)
    np.testing.assert_allclose(math.sqrt(m2), stationary, rtol=2e-3)
    # Pre-weighted input, no weighting: (int a^2 dt)^(1/2) of the samples.
    np.testing.assert_allclose(
        rj.motion_sickness_dose(x, dt, weighting=None), math.sqrt(np.sum(x**2) * dt)
    )


def test_illness_percentage():
    # ISO 2631-1 Annex D: K_m MSDV with K_m = 1/3 for a mixed adult population, clipped at 100 %.
    np.testing.assert_allclose(rj.illness_percentage([0.0, 30.0, 600.0]), [0.0, 10.0, 100.0])
    np.testing.assert_allclose(rj.illness_percentage(30.0, k_m=0.5), 15.0)
    r = rj.exposure_assessment(0.2, 2.0, aw_wf=0.25)
    assert r.msdv == pytest.approx(0.25 * math.sqrt(2 * HOUR))
    assert r.illness_percent == pytest.approx(r.msdv / 3)


# --- exponential running r.m.s. ----------------------------------------------------------------


def _analytic_signal(t):
    return 1.3 * np.sin(2 * np.pi * 0.7 * t) + 0.6 * np.sin(2 * np.pi * 3.1 * t + 0.4) + 0.2


@pytest.mark.parametrize("tau", [1.0, 0.05])
def test_exponential_running_rms_against_the_integral(tau):
    # a_w(t0)^2 = 1/tau int_0^t0 a^2(t) exp((t - t0)/tau) dt by adaptive quadrature of the
    # continuous signal. The recursion integrates a^2 linear between samples: error about
    # (2 pi f dt)^2 / 12 of the part of a^2 at f <= 6.2 Hz: 1.3e-4 at dt = 1 ms. tau = 0.05 s
    # forgets the start within 2 s: the later samples check the steady recursion.
    dt = 1e-3
    t = np.arange(0, 40.0, dt)
    y = rj.exponential_running_rms(_analytic_signal(t), dt, tau=tau, weighting=None)
    assert y.shape == t.shape and y[0] == 0.0
    for k in (700, 5003, 15000, 15001, 29999, 39999):
        t0 = t[k]
        lo = max(0.0, t0 - 40 * tau)  # exp(-40) below double precision of the sum
        ref, _ = integrate.quad(
            lambda s, t0=t0: _analytic_signal(s) ** 2 * math.exp((s - t0) / tau) / tau,
            lo,
            t0,
            limit=400,
            epsabs=0,
            epsrel=1e-12,
        )
        np.testing.assert_allclose(y[k], math.sqrt(ref), rtol=2e-4)


def test_hold_coefficients_against_quadrature():
    # c_new = int_0^1 h e^{-h(1-x)} x dx, c_old = int_0^1 h e^{-h(1-x)} (1-x) dx, both branches.
    for h in (1e-6, 5e-5, 2e-4, 0.01, 1.0):
        alpha, c_new, c_old = E._hold_coefficients(h)
        ref_new = integrate.quad(lambda x, h=h: h * math.exp(-h * (1 - x)) * x, 0, 1)[0]
        ref_old = integrate.quad(lambda x, h=h: h * math.exp(-h * (1 - x)) * (1 - x), 0, 1)[0]
        np.testing.assert_allclose([alpha, c_new, c_old], [math.exp(-h), ref_new, ref_old], 1e-12)


def _burst(n_cycles, f, dt, amp=1.0, pad=3.0):
    t = np.arange(0, pad + n_cycles / f + pad, dt)
    on = (t >= pad) & (t < pad + n_cycles / f - dt / 2)
    return np.where(on, amp * np.sin(2 * np.pi * f * (t - pad)), 0.0)


def _exponential_burst_peak(tb, f, tau):
    """Max over t of the exact exponential mean square of a unit sine burst, over A^2/2.

    For 0 <= t <= Tb: y(t)/(A^2/2) = 1 - e^{-t/tau} - Re[(e^{i W t} - e^{-t/tau}) / (1 + i W tau)]
    with W = 4 pi f; after the burst y only decays, so the peak lies in [0, Tb].
    """
    t = np.linspace(0, tb, 400_001)
    w = 4 * np.pi * f
    y = 1 - np.exp(-t / tau) - np.real((np.exp(1j * w * t) - np.exp(-t / tau)) / (1 + 1j * w * tau))
    return math.sqrt(y.max())


@pytest.mark.parametrize("n_cycles", [1, 2, 4, 8, 20, 80])
def test_tone_bursts_linear_and_exponential(n_cycles):
    # ISO 8041 signal-burst test: a burst of N cycles of a sine (4 Hz, amplitude A) after and
    # before silence; MTVV relative to the steady r.m.s. A/sqrt(2), tau = 1 s.
    # Linear integration: sqrt(Tb / tau) for Tb <= tau, 1 for longer bursts (here an integer
    # number of periods fits in tau, so no ripple): exact for the sampled sine.
    # Exponential: the exact peak above (ripple included); it is within 1 / (2 W tau) of the
    # reference form sqrt(1 - exp(-Tb / tau)) that ISO 8041 / IEC 61672 write as
    # 10 lg(1 - e^(-Tb/tau)) dB.
    f, dt, tau = 4.0, 1e-3, 1.0
    tb = n_cycles / f
    x = _burst(n_cycles, f, dt)
    steady = 1 / math.sqrt(2)
    lin = rj.mtvv(x, dt, tau=tau, weighting=None) / steady
    np.testing.assert_allclose(lin, min(1.0, math.sqrt(tb / tau)), rtol=1e-10)
    expo = rj.exponential_mtvv(x, dt, tau=tau, weighting=None) / steady
    exact = _exponential_burst_peak(tb, f, tau)
    # The recursion's error is (2 pi 8 Hz * 1 ms)^2 / 12 = 2e-4 of the ripple, itself <= 2 % of
    # the mean square, and the peak sits where dy/dt = 0 (sampling it costs second order): 5e-5.
    np.testing.assert_allclose(expo, exact, rtol=5e-5)
    # The ripple term of y is at most (1 + e^(-Tb/tau)) / sqrt(1 + (W tau)^2); sqrt is concave.
    iso_form = math.sqrt(1 - math.exp(-tb / tau))
    w_tau = 4 * math.pi * f * tau
    ripple = (1 + math.exp(-tb / tau)) / math.sqrt(1 + w_tau**2)
    assert 0 <= exact / iso_form - 1 <= ripple / (2 * iso_form**2)
    # Both integrators agree for a long steady signal (and the exponential carries the ripple).
    if n_cycles == 80:
        assert abs(expo - lin) < 0.01


def test_signal_assessment_of_sines():
    # z: 4 Hz (Wk) plus 0.2 Hz (motion sickness), x: 2 Hz (Wd); 600 s, 8 h day.
    from ride_jax import weighting

    dt, dur = 0.01, 600.0
    t = np.arange(0, dur, dt)
    z = 0.8 * np.sin(2 * np.pi * 4.0 * t) + 1.2 * np.sin(2 * np.pi * 0.2 * t)
    x = 0.5 * np.sin(2 * np.pi * 2.0 * t)
    r = rj.signal_exposure_assessment({"z": z, "x": x}, dt, 8.0)
    wk = float(weighting("Wk", 4.0)) * 0.8
    wk_low = float(weighting("Wk", 0.2)) * 1.2
    wd = float(weighting("Wd", 2.0)) * 0.5
    # Start-up transients of Wk/Wd (~ a few seconds) against 600 s: 0.5 %.
    np.testing.assert_allclose(r.aw["z"], math.hypot(wk, wk_low) / math.sqrt(2), rtol=5e-3)
    np.testing.assert_allclose(r.aw["x"], wd / math.sqrt(2), rtol=5e-3)
    np.testing.assert_allclose(r.a8_axes["x"], 1.4 * r.aw["x"], rtol=1e-14)  # T = 8 h
    # Measured VDV of the weighted x sine (3/8 B^4 T)^(1/4), extrapolated to 8 h, times 1.4.
    vdv_x = (3 / 8 * wd**4 * dur) ** 0.25 * (8 * HOUR / dur) ** 0.25 * 1.4
    np.testing.assert_allclose(r.vdv_axes["x"], vdv_x, rtol=5e-3)
    assert r.vdv_source == "measured"
    # MTVV of each axis's own weighting (the integrators themselves are checked above; here the
    # Wd start-up overshoot lifts both MTVVs 4 % above the steady r.m.s. in the first second).
    assert r.mtvv_linear["x"] == pytest.approx(float(rj.mtvv(x, dt, weighting="Wd")), rel=1e-14)
    assert r.mtvv_exponential["z"] == pytest.approx(float(rj.exponential_mtvv(z, dt)), rel=1e-14)
    assert 1 <= r.mtvv_linear["x"] / (wd / math.sqrt(2)) < 1.05
    # MSDV: Wf of both components over the whole 8 h day.
    aw_wf = math.hypot(wf_magnitude(4.0) * 0.8, wf_magnitude(0.2) * 1.2) / math.sqrt(2)
    np.testing.assert_allclose(r.aw_wf, aw_wf, rtol=5e-3)
    np.testing.assert_allclose(r.msdv, aw_wf * math.sqrt(8 * HOUR), rtol=5e-3)
    assert json.dumps(r.to_dict(), allow_nan=False)


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: rj.daily_exposure(0.5, 0.0), "exposure_h must be > 0 h"),
        (lambda: rj.daily_exposure(0.5, 25.0), r"exposure_h must be a daily exposure within"),
        (lambda: rj.daily_exposure(0.5, float("nan")), "exposure_h"),
        (lambda: rj.daily_exposure(-0.1, 8.0), "aw must be >= 0 m/s"),
        (lambda: rj.daily_exposure(0.5, 8.0, axis="w"), "axis must be one of x, y, z"),
        (lambda: rj.daily_exposure("fast", 8.0), "aw must be a number"),
        (lambda: rj.daily_vdv(1.0, 0.0, 8.0), "measured_s must be > 0 s"),
        (lambda: rj.exposure_time_to_reach(0.5, -1.0), "a8 must be > 0"),
        (lambda: rj.exposure_assessment({}, 8.0), "at least one of the axes"),
        (lambda: rj.exposure_assessment({"q": 0.1}, 8.0), "axis must be"),
        (lambda: rj.exposure_assessment(0.3, 8.0, vdv=2.0), "vdv needs measured_s"),
        (lambda: rj.exposure_assessment(0.3, 8.0, measured_s=60.0), "give vdv as well"),
        (
            lambda: rj.exposure_assessment({"x": 0.3}, 8.0, vdv={"z": 1.0}, measured_s=9.0),
            "vdv must have the axes of aw",
        ),
        (lambda: rj.exposure_assessment(0.3, 8.0, aw_wf=-1.0), "aw_wf must be >= 0"),
        (lambda: rj.exponential_running_rms(np.ones(10), 0.1, tau=0.01), "tau must be >= dt"),
        (lambda: rj.exponential_running_rms(np.ones(10), 0.1, tau=0.0), "tau must be > 0"),
        (lambda: rj.exponential_running_rms([1.0, np.nan], 0.1), "NaN"),
        (lambda: rj.exponential_running_rms(np.ones(10), 0.1, weighting="Wz"), "unknown weighting"),
        (lambda: rj.illness_percentage(-1.0), "msdv must be >= 0"),
        (
            lambda: rj.signal_exposure_assessment({"x": np.ones(10), "z": np.ones(11)}, 0.1, 1.0),
            "same length",
        ),
        (lambda: rj.signal_exposure_assessment({"z": np.ones((2, 9))}, 0.1, 1.0), "one signal"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# --- jit, vmap and grad -------------------------------------------------------------------------


def test_signal_functions_under_jit_and_vmap_equal_eager():
    dt = 0.01
    rng = np.random.default_rng(5)
    x = rng.normal(size=(3, 4000)) * np.array([0.5, 1.0, 2.0])[:, None]
    calls = {
        "exponential_running_rms": lambda s: rj.exponential_running_rms(s, dt, tau=0.5),
        "exponential_mtvv": lambda s: rj.exponential_mtvv(s, dt),
        "motion_sickness_dose": lambda s: rj.motion_sickness_dose(s, dt),
    }
    for name, f in calls.items():
        loop = np.stack([np.asarray(f(s)) for s in x])
        np.testing.assert_allclose(np.asarray(jax.jit(f)(x)), loop, rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(np.asarray(jax.vmap(f)(x)), loop, rtol=1e-12, err_msg=name)


def test_exposure_formulas_take_traced_values():
    # d A(8) / d a_w = k sqrt(T / 8 h); d MSDV / d a_wf = sqrt(T); the clip at 100 % has slope 0.
    g = jax.grad(lambda a: rj.daily_exposure(a, 2.0, axis="x"))(0.3)
    np.testing.assert_allclose(g, 1.4 * math.sqrt(2.0 / 8.0), rtol=1e-15)
    g = jax.grad(lambda a: rj.motion_sickness_dose_stationary(a, 100.0))(0.2)
    np.testing.assert_allclose(g, 10.0, rtol=1e-15)
    f = jax.jit(rj.illness_percentage)
    np.testing.assert_allclose(f(jnp.array([30.0, 600.0])), [10.0, 100.0], rtol=1e-15)
