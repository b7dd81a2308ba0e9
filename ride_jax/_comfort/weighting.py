"""ISO 2631-1 (1997) Annex A frequency weightings Wk, Wd, Wc, We, Wf and Wj, in the frequency
domain and as a filter for sampled signals.

Each weighting is the product of four analog filters (``s = j 2 pi f``, ``w_i = 2 pi f_i``,
``Q1 = Q2 = 1/sqrt(2)``)::

    high-pass    H_h = s^2 / (s^2 + w1 s / Q1 + w1^2)
    low-pass     H_l = 1 / (1 + s / (Q2 w2) + (s / w2)^2)
    transition   H_t = K (1 + s / w3) / (1 + s / (Q4 w4) + (s / w4)^2)     (f3 = inf: numerator 1)
    upward step  H_s = (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2)  (f5 = f6 = inf: 1)

with the parameters of ISO 2631-1 Table A.2 (the same as ISO 8041).

Sampled signals are weighted in the FFT domain (:func:`weight_signal`): the signal is zero-padded
(the filter starts from rest, like the causal analog filter), multiplied by the exact complex
response ``H(j 2 pi f)`` at every FFT bin and transformed back. This is the analog filter applied
to the band-limited interpolation of the samples: no bilinear warping and no hold error. Its only
error is the tail of the impulse response beyond the padding, which the padding makes smaller than
``exp(-30)``; a sine of frequency ``f`` below Nyquist is weighted by ``|W(f)|`` to better than
0.1 % once the start-up transient (a few times ``1 / (2 pi f1)``) has passed, plus the spectral
leakage of a non-integer number of periods. :func:`weighting_state_space` gives the same filter as
a first-order-hold exact discretisation for streaming use; its magnitude error for a sine is about
``(pi f dt)^2 / 3`` (1.6 % at 80 Hz with dt = 1 ms), which is why it is not the default.

:func:`weight_signal` is jnp and traceable in the signal (``jax.jit``, ``jax.vmap``,
``jax.grad``); the step ``dt`` and the weighting name are static (they set the FFT length and the
response), so they must be concrete Python values. A concrete signal is validated at the boundary
(NaN, infinity, too few samples) before anything is traced.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import check_nonnegative, check_scalar, is_concrete

__all__ = [
    "WEIGHTINGS",
    "WeightingParameters",
    "weighting",
    "weighting_response",
    "weighting_squared",
    "apply_weighting",
    "check_signal",
    "check_step",
    "check_weighting",
    "weight_signal",
    "weighting_state_space",
]

_INF = math.inf


class WeightingParameters(NamedTuple):
    """Parameters of one ISO 2631-1 weighting (Hz; ``inf`` switches a stage off)."""

    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float
    q5: float
    f6: float
    q6: float
    k: float


# ISO 2631-1 Table A.2 (identical in ISO 8041).
WEIGHTINGS: dict[str, WeightingParameters] = {
    "Wk": WeightingParameters(0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0),
    "Wd": WeightingParameters(0.4, 100.0, 2.0, 2.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0),
    "Wc": WeightingParameters(0.4, 100.0, 8.0, 8.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0),
    "We": WeightingParameters(0.4, 100.0, 1.0, 1.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0),
    "Wf": WeightingParameters(0.08, 0.63, _INF, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80, 1.0),
    # Head of a recumbent person (x): no transition stage (f3 = f4 = inf), an upward step only.
    "Wj": WeightingParameters(0.4, 100.0, _INF, _INF, 0.63, 3.75, 0.91, 5.32, 0.91, 1.0),
}
_Q12 = 1.0 / math.sqrt(2.0)


def _parameters(name: str) -> WeightingParameters:
    if name not in WEIGHTINGS:
        raise ValueError(f"unknown weighting {name!r}; valid: {', '.join(WEIGHTINGS)}")
    return WEIGHTINGS[name]


def check_frequencies(freq_hz) -> None:
    """Raise ValueError unless concrete frequencies are finite and >= 0 Hz (tracers pass)."""
    check_nonnegative("freq_hz", freq_hz, "Hz")


def _polynomials(name: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Numerator and denominator polynomials in ``s`` (highest power first) of each stage."""
    p = _parameters(name)
    w = {k: 2 * math.pi * getattr(p, k) for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    nums = [np.array([1.0, 0.0, 0.0]), np.array([1.0])]
    dens = [
        np.array([1.0, w["f1"] / _Q12, w["f1"] ** 2]),
        np.array([1.0 / w["f2"] ** 2, 1.0 / (_Q12 * w["f2"]), 1.0]),
    ]
    nums.append(p.k * (np.array([1.0 / w["f3"], 1.0]) if math.isfinite(p.f3) else np.array([1.0])))
    dens.append(np.array([1.0 / w["f4"] ** 2, 1.0 / (p.q4 * w["f4"]), 1.0]))
    if math.isfinite(p.f5):
        nums.append(np.array([1.0, w["f5"] / p.q5, w["f5"] ** 2]))
        dens.append(np.array([1.0, w["f6"] / p.q6, w["f6"] ** 2]))
    return nums, dens


def weighting_response(name: str, freq_hz) -> jax.Array:
    """Complex frequency response ``H(j 2 pi f)`` of an ISO 2631-1 weighting.

    Arguments:
        name: ``"Wk"``, ``"Wd"``, ``"Wc"``, ``"We"`` or ``"Wf"`` (static).
        freq_hz: frequencies, Hz, any shape, finite and >= 0.

    Returns:
        complex array of the shape of ``freq_hz`` (dimensionless).

    Raises:
        ValueError: for an unknown weighting or a negative or non-finite frequency.
    """
    nums, dens = _polynomials(name)
    check_frequencies(freq_hz)
    s = 2j * jnp.pi * jnp.asarray(freq_hz)
    h = jnp.ones_like(s)
    for num, den in zip(nums, dens, strict=True):
        h = h * _horner(num, s) / _horner(den, s)
    return h


def _horner(coeffs: np.ndarray, x):
    out = float(coeffs[0]) * jnp.ones_like(x)
    for c in coeffs[1:]:
        out = out * x + float(c)
    return out


def _abs_sq_on_axis(coeffs: np.ndarray, omega2):
    """``|p(j w)|^2`` of a real polynomial (highest power first) as a polynomial in ``w^2``."""
    c = coeffs[::-1]  # lowest power first
    re = sum(float(c[k]) * (-1) ** (k // 2) * omega2 ** (k // 2) for k in range(0, len(c), 2))
    im = sum(float(c[k]) * (-1) ** (k // 2) * omega2 ** (k // 2) for k in range(1, len(c), 2))
    return re**2 + im**2 * omega2


def weighting(name: str, freq_hz) -> jax.Array:
    """Magnitude ``|W(f)|`` of an ISO 2631-1 weighting (dimensionless), shape of ``freq_hz``.

    See :func:`weighting_response` for the arguments and errors; differentiable in ``freq_hz``.
    """
    return jnp.sqrt(weighting_squared(name, freq_hz))


def weighting_squared(name: str, freq_hz) -> jax.Array:
    """``|W(f)|^2``, computed in real arithmetic (cheap inside the stationary response)."""
    nums, dens = _polynomials(name)
    check_frequencies(freq_hz)
    omega2 = (2 * jnp.pi * jnp.asarray(freq_hz)) ** 2
    out = jnp.ones_like(omega2)
    for num, den in zip(nums, dens, strict=True):
        out = out * _abs_sq_on_axis(num, omega2) / _abs_sq_on_axis(den, omega2)
    return out


@functools.cache
def _min_decay_rate(name: str) -> float:
    """Slowest pole decay rate of the weighting, 1/s (sets the zero padding)."""
    _, dens = _polynomials(name)
    rates = [-np.real(r) for den in dens if len(den) > 1 for r in np.roots(den)]
    return float(min(rates))


# ISO 2631-1 (1997) evaluates 0.5-80 Hz for health, comfort and perception (its weightings'
# band-limiting filters reach 100 Hz, where Wk has fallen to ~0.1): a sampled signal carries
# frequencies up to the Nyquist 1 / (2 dt), so a time-domain comfort value needs 1/(2 dt) >= 80 Hz.
WEIGHTING_BAND_HZ = 80.0


# The longest sample step whose Nyquist frequency reaches the band: 1 / (2 x 80 Hz) = 6.25 ms.
MAX_WEIGHTING_DT = 1.0 / (2.0 * WEIGHTING_BAND_HZ)


def carries_weighting_band(dt: float) -> bool:
    """Whether samples ``dt`` apart carry ISO 2631-1's weighting band (``1 / (2 dt) >= 80 Hz``)."""
    return dt <= MAX_WEIGHTING_DT * (1 + 1e-12)


def check_weighting_dt(dt, name: str = "dt") -> float:
    """``dt`` if its samples can carry ISO 2631-1's weighting band (``1 / (2 dt) >= 80 Hz``),
    else a ``ValueError`` naming ``name`` (``"--dt"`` at the command line)."""
    dt = float(dt)
    limit = MAX_WEIGHTING_DT
    if not carries_weighting_band(dt):
        raise ValueError(
            f"{name} must be <= {limit:g} s for a time-domain comfort value (its Nyquist "
            f"frequency 1/(2 {name}) must reach {WEIGHTING_BAND_HZ:g} Hz, the top of ISO "
            f"2631-1's weighting band), got {dt!r} s"
        )
    return dt


def check_step(dt) -> float:
    """``dt`` (s) as a float: concrete, finite and > 0 (static under ``jax.jit``)."""
    if not is_concrete(dt):
        raise ValueError(
            "dt must be a concrete number > 0 s (it sets the filter's FFT length, so it is static "
            "under jax.jit: close over it or mark it static), got a traced value"
        )
    return check_scalar("dt", dt, "pos", "s")


def check_signal(signal, dt) -> tuple[np.ndarray | jax.Array, float]:
    """Validate a sampled signal (samples along the last axis) and its step ``dt`` (s).

    A concrete signal is checked for NaN and infinite samples and returned as a float numpy
    array; a traced one (inside ``jax.jit``/``vmap``/``grad``) has only its shape checked.

    Returns:
        ``(signal, dt)``, ``dt`` as a float.

    Raises:
        ValueError: for ``dt`` traced, not finite or not > 0, fewer than 2 samples, or a NaN or
            infinite sample.
    """
    dt = check_step(dt)
    x = np.asarray(signal, dtype=float) if is_concrete(signal) else signal
    if jnp.ndim(x) == 0 or jnp.shape(x)[-1] < 2:
        raise ValueError(f"signal needs at least 2 samples along its last axis, got {jnp.shape(x)}")
    if isinstance(x, np.ndarray) and not np.all(np.isfinite(x)):
        raise ValueError("signal contains NaN or infinite values")
    return x, dt


def check_weighting(name: str | None) -> None:
    """Raise ValueError unless ``name`` is a weighting of :data:`WEIGHTINGS` or ``None``."""
    if name is not None and name not in WEIGHTINGS:
        raise ValueError(f"unknown weighting {name!r}; valid: {', '.join(WEIGHTINGS)} or None")


def _fft_length(name: str, n: int, dt: float) -> int:
    """Power-of-two FFT length: the impulse response decays below exp(-30) before it wraps."""
    n_pad = n + int(math.ceil(30.0 / (_min_decay_rate(name) * dt)))
    return 1 << (n_pad - 1).bit_length()


def apply_weighting(x, dt: float, name: str) -> jax.Array:
    """The FFT-domain weighting of an already validated signal (traceable; ``dt`` static)."""
    n = x.shape[-1]
    n_fft = _fft_length(name, n, dt)
    h = weighting_response(name, jnp.fft.rfftfreq(n_fft, dt))
    return jnp.fft.irfft(jnp.fft.rfft(x, n_fft, axis=-1) * h, n_fft, axis=-1)[..., :n]


_apply_jit = jax.jit(apply_weighting, static_argnames=("dt", "name"))


def weight_signal(signal, dt: float, name: str = "Wk") -> jax.Array:
    """Apply an ISO 2631-1 weighting to a sampled signal (FFT-domain, exact analog response).

    The filter starts from rest at the first sample (zero history), as a causal analog filter
    would. See the module docstring for the error. Traceable in ``signal`` (jit, vmap, grad).

    Arguments:
        signal: samples, any leading shape, time along the last axis (e.g. m/s^2).
        dt: sampling interval, s (> 0; a concrete number, static under ``jax.jit``).
        name: weighting name (static).

    Returns:
        array of the shape of ``signal``, the weighted signal (same unit).

    Raises:
        ValueError: for an unknown weighting, dt traced or <= 0, fewer than 2 samples, or NaN/inf
            samples of a concrete signal.
    """
    _parameters(name)
    x, dt = check_signal(signal, dt)
    return _apply_jit(x, dt=dt, name=name)


def weighting_state_space(name: str, dt: float) -> tuple[np.ndarray, ...]:
    """First-order-hold exact discretisation of a weighting, for streaming (recursive) use.

    The discrete filter is ``x[k+1] = Ad x[k] + Bd0 u[k] + Bd1 u[k+1]``, ``y[k] = C x[k] + D u[k]``:
    exact when the input is linear between samples. Magnitude error for a sine about
    ``(pi f dt)^2 / 3``.

    Arguments:
        name: weighting name.
        dt: sampling interval, s (> 0).

    Returns:
        ``(Ad, Bd0, Bd1, C, D)`` numpy arrays, shapes (n, n), (n,), (n,), (n,), ().

    Raises:
        ValueError: for an unknown weighting or dt <= 0.
    """
    # scipy.signal takes ~0.3 s to import; only this function needs it, so `import ride_jax`
    # stays light.
    from scipy.linalg import expm
    from scipy.signal import tf2ss

    nums, dens = _polynomials(name)
    dt = check_scalar("dt", dt, "pos", "s")
    num = np.array([1.0])
    den = np.array([1.0])
    for a, b in zip(nums, dens, strict=True):
        num, den = np.polymul(num, a), np.polymul(den, b)
    A, B, C, D = tf2ss(num, den)
    n = A.shape[0]
    # Augmented exponential gives Phi, Gamma0 = int e^{A s} B ds, Gamma1 = int e^{A s} B s ds / dt.
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = A * dt
    big[:n, n] = B[:, 0] * dt
    big[n, n + 1] = 1.0
    e = expm(big)
    phi, g0, g1 = e[:n, :n], e[:n, n], e[:n, n + 1]
    return phi, g0 - g1, g1, C[0], D[0, 0]
