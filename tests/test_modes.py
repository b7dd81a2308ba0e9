"""Modal analysis against the paper's Table 3, scipy, and finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import ride_jax as rj
from ride_jax import _paper

TABLE3_TOL = 5e-4  # acceptance: within 0.05 % of the MATLAB column


@pytest.mark.parametrize(
    ("label", "matlab_hz"), [(lab, f) for lab, f, _ in _paper.TABLE3 if lab != "wheel"]
)
def test_table3_body_modes_match_paper_matlab(label, matlab_hz):
    m = rj.modes(rj.paper_vehicle())
    f = float(m.frequency_hz[m.labels.index(label)])
    assert f == pytest.approx(matlab_hz, rel=TABLE3_TOL), f"{label}: {f:.5f} Hz vs {matlab_hz}"


def test_table3_wheel_modes_match_paper_matlab_as_sorted_set():
    m = rj.modes(rj.paper_vehicle())
    ours = sorted(
        float(f) for f, lab in zip(m.frequency_hz, m.labels, strict=True) if lab.startswith("wheel")
    )
    paper = sorted(f for lab, f, _ in _paper.TABLE3 if lab == "wheel")
    for i, (a, b) in enumerate(zip(ours, paper, strict=True)):
        assert a == pytest.approx(b, rel=TABLE3_TOL), f"wheel mode {i}: {a:.5f} vs {b}"


def test_labels_are_unique_and_cover_every_dof():
    m = rj.modes(rj.paper_vehicle())
    assert sorted(m.labels) == sorted(rj.MODE_LABELS)


def test_undamped_frequencies_match_scipy_generalised_eigh():
    v = rj.paper_vehicle().replace(k_arb_front=8000.0, k_susp=[14e3, 15e3, 16e3, 17e3])
    mats = rj.matrices(v)
    w2 = scipy.linalg.eigh(np.asarray(mats.K), np.asarray(mats.M), eigvals_only=True)
    np.testing.assert_allclose(rj.modes(v).frequency_hz, np.sqrt(w2) / (2 * np.pi), rtol=1e-12)


def test_damped_modes_match_state_space_eigenvalues():
    v = rj.paper_vehicle().replace(c_susp=1500.0, c_seat=400.0)
    lam = scipy.linalg.eigvals(np.asarray(rj.state_space(v).A))
    upper = lam[lam.imag > 0]
    m = rj.modes(v)
    ours = np.sort(np.asarray(m.damped_frequency_hz))
    np.testing.assert_allclose(ours, np.sort(upper.imag / (2 * np.pi)), rtol=1e-10)
    zeta_ref = np.sort(-upper.real / np.abs(upper))
    np.testing.assert_allclose(np.sort(np.asarray(m.damping_ratio)), zeta_ref, rtol=1e-10)


def test_overdamped_mode_reports_zero_damped_frequency():
    # A seat damper this large makes the seat-body mode overdamped.
    v = rj.paper_vehicle().replace(c_body=20000.0)
    m = rj.modes(v)
    assert np.any(np.asarray(m.damped_frequency_hz) == 0.0)
    assert np.all(np.isfinite(np.asarray(m.damping_ratio)))
    assert np.max(np.asarray(m.damping_ratio)) > 1.0


@pytest.mark.parametrize("field", ["k_susp", "k_seat", "m_sprung"])
@pytest.mark.parametrize("label", ["bounce", "seat", "pitch"])
def test_frequency_gradient_matches_central_differences(field, label):
    v = rj.paper_vehicle()
    idx = rj.modes(v).labels.index(label)
    x0 = float(np.asarray(getattr(v, field)).ravel()[0])

    def f(x):
        return rj.modes(v.replace(**{field: x})).frequency_hz[idx]

    grad = float(jax.grad(f)(x0))
    # Central differences: truncation ~ (h/x)^2, round-off ~ eps |f| / h; eigh's round-off scales
    # with the largest eigenvalue, so take a step well above eps^(1/3).
    h = 1e-4 * x0
    fd = (float(f(x0 + h)) - float(f(x0 - h))) / (2 * h)
    assert grad == pytest.approx(fd, rel=1e-6, abs=1e-12 * abs(float(f(x0))) / x0)


def test_modes_vmap_over_100_vehicles_equals_loop():
    rng = np.random.default_rng(1)
    vs = [
        rj.paper_vehicle().replace(
            k_susp=rng.uniform(1e4, 6e4),
            c_susp=rng.uniform(200, 6000),
            k_seat=rng.uniform(1e4, 1e5),
            c_seat=rng.uniform(50, 2000),
        )
        for _ in range(100)
    ]
    batch = jax.tree.map(lambda *x: jnp.stack(x), *vs)
    batched = jax.jit(jax.vmap(rj.modes))(batch)
    for i in range(0, 100, 7):
        single = rj.modes(vs[i])
        np.testing.assert_allclose(batched.frequency_hz[i], single.frequency_hz, rtol=1e-12)
        np.testing.assert_allclose(batched.damping_ratio[i], single.damping_ratio, rtol=1e-9)
        # Wheel modes are nearly degenerate (9.14-9.15 Hz): which corner each is named after can
        # differ with the eigensolver's path, so only the body-mode labels must agree exactly.
        body = np.asarray(single.label_index) < 6
        np.testing.assert_array_equal(batched.label_index[i][body], single.label_index[body])
