"""Modal analysis against the paper's Table 3, scipy, and finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from helpers import reference_matrices

import ride_jax as rj
from ride_jax._app import paper as _paper
from ride_jax._model.modes import assign_labels

# Table 3 prints four decimals; ride_jax reproduces the MATLAB column to within one unit of the
# last printed decimal (the largest difference is 5.5e-5 Hz, on the lowest wheel mode).
TABLE3_ABS_HZ = 1e-4


@pytest.mark.parametrize(
    ("label", "matlab_hz"), [(lab, f) for lab, f, _ in _paper.TABLE3 if lab != "wheel"]
)
def test_table3_body_modes_match_paper_matlab(label, matlab_hz):
    m = rj.modes(rj.paper_vehicle())
    f = float(m.frequency_hz[m.labels.index(label)])
    assert f == pytest.approx(matlab_hz, abs=TABLE3_ABS_HZ), f"{label}: {f:.5f} Hz vs {matlab_hz}"


def test_table3_wheel_modes_match_paper_matlab_as_sorted_set():
    m = rj.modes(rj.paper_vehicle())
    ours = sorted(
        float(f) for f, lab in zip(m.frequency_hz, m.labels, strict=True) if lab.startswith("wheel")
    )
    paper = sorted(f for lab, f, _ in _paper.TABLE3 if lab == "wheel")
    for i, (a, b) in enumerate(zip(ours, paper, strict=True)):
        assert a == pytest.approx(b, abs=TABLE3_ABS_HZ), f"wheel mode {i}: {a:.5f} vs {b}"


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


def _reference_labelled_frequencies(v):
    """scipy eigh of the reference matrices, labelled by the largest remaining energy share."""
    M, _, K, _, _ = reference_matrices(v)
    w2, vec = scipy.linalg.eigh(K, M)  # mass-normalised: vec^T M vec = I
    energy = np.diag(M)[:, None] * vec**2  # (DOF, mode)
    out = np.full(10, np.nan)
    e = energy.copy()
    for _ in range(10):
        dof, mode = np.unravel_index(np.argmax(e), e.shape)
        out[dof] = np.sqrt(w2[mode]) / (2 * np.pi)
        e[dof, :] = -np.inf
        e[:, mode] = -np.inf
    return out


LABEL_DESIGNS = [
    rj.paper_vehicle(),
    rj.paper_vehicle().replace(k_arb_front=8000.0, k_susp=[14e3, 15e3, 26e3, 27e3], k_seat=4e4),
]


@pytest.mark.parametrize("v", LABEL_DESIGNS, ids=["paper", "other"])
def test_labelled_frequencies_match_an_independent_labelling(v):
    ours = np.asarray(rj.labelled_frequencies(v))
    ref = _reference_labelled_frequencies(v)
    body = slice(0, 6)  # wheel modes are nearly degenerate: compare them as a sorted set
    np.testing.assert_allclose(ours[body], ref[body], rtol=1e-10)
    np.testing.assert_allclose(np.sort(ours[6:]), np.sort(ref[6:]), rtol=1e-10)
    # The same labelling as modes(): entry i is the mode modes() calls MODE_LABELS[i].
    m = rj.modes(v)
    by_label = dict(zip(m.labels, np.asarray(m.frequency_hz), strict=True))
    np.testing.assert_array_equal(ours, [by_label[lab] for lab in rj.MODE_LABELS])


def _greedy(score):
    """The greedy assignment one entry at a time, in numpy: the first largest entry (row-major,
    NaN largest) takes its row and column."""
    s = np.array(score, dtype=float)
    out = np.full(s.shape[1], -1)
    for _ in range(s.shape[1]):
        key = np.where(np.isnan(s), np.inf, s)
        r, c = np.unravel_index(np.argmax(key), s.shape)
        out[c] = r
        s[r, :] = -np.inf
        s[:, c] = -np.inf
    return out


def test_assign_labels_equals_the_greedy_order_with_ties_nan_and_more_rows():
    rng = np.random.default_rng(3)
    cases = [rng.integers(0, 3, size=(10, 10)).astype(float) for _ in range(150)]  # many ties
    cases += [rng.random((20, 10)) for _ in range(30)]  # modes(): 20 eigenvalues, 10 shapes
    cases += [np.ones((10, 10)), np.where(rng.random((10, 10)) < 0.2, np.nan, rng.random((10, 10)))]
    assign = jax.jit(assign_labels)
    for score in cases:
        np.testing.assert_array_equal(assign(jnp.asarray(score)), _greedy(score))


def test_labelled_frequencies_table3_gradient_and_vmap():
    v = rj.paper_vehicle()
    f = np.asarray(rj.labelled_frequencies(v))
    for label, matlab_hz, _ in _paper.TABLE3[:6]:
        assert f[rj.MODE_LABELS.index(label)] == pytest.approx(matlab_hz, abs=TABLE3_ABS_HZ)
    pitch = rj.MODE_LABELS.index("pitch")

    def g(k):
        return rj.labelled_frequencies(v.replace(k_susp=k))[pitch]

    # A step well above eps^(1/3), as in test_frequency_gradient_matches_central_differences:
    # eigh's round-off scales with the largest eigenvalue, so a sqrt(eps) step measures noise.
    h = 1e-4 * 15000.0
    fd = (float(g(15000.0 + h)) - float(g(15000.0 - h))) / (2 * h)
    assert float(jax.grad(g)(15000.0)) == pytest.approx(fd, rel=1e-6)
    batch = jax.tree.map(lambda *x: jnp.stack(x), *LABEL_DESIGNS)
    batched = jax.jit(jax.vmap(rj.labelled_frequencies))(batch)
    for i, d in enumerate(LABEL_DESIGNS):
        np.testing.assert_allclose(batched[i], rj.labelled_frequencies(d), rtol=1e-12)
    # A Model works as well as a Vehicle.
    np.testing.assert_array_equal(rj.labelled_frequencies(rj.assemble(v)), f)


def test_natural_frequencies_match_scipy_on_the_reference_matrices():
    v = LABEL_DESIGNS[1]
    M, _, K, _, _ = reference_matrices(v)
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    np.testing.assert_allclose(rj.natural_frequencies(v), np.sqrt(w2) / (2 * np.pi), rtol=1e-12)


def test_plot_modes_places_each_mode_at_its_frequency_with_its_label():
    v = LABEL_DESIGNS[1]
    fig = rj.plot_modes(v)
    ax = fig.axes[0]
    points = ax.collections[-1].get_offsets()  # the ride_jax scatter, one point per mode
    names = [t.get_text() for t in ax.get_yticklabels()]
    ref = dict(zip(rj.MODE_LABELS, _reference_labelled_frequencies(v), strict=True))
    body = [(x, names[int(round(y))]) for x, y in np.asarray(points)]
    for x, name in body:
        if not name.startswith("wheel"):
            assert x == pytest.approx(ref[name], rel=1e-10), name
    np.testing.assert_allclose(
        np.sort(np.asarray(points)[:, 0]), np.sort(list(ref.values())), rtol=1e-10
    )
    fig = rj.plot_modes(rj.paper_vehicle(), paper=True)  # marks Table 3 beside ride_jax
    marks = [c.get_offsets() for c in fig.axes[0].collections if c.get_label() == "paper, MATLAB"]
    np.testing.assert_allclose(
        np.sort(np.asarray(marks[0])[:, 0]), np.sort([r[1] for r in _paper.TABLE3])
    )


def test_modes_of_a_concrete_design_are_one_program_that_matches_scipy():
    # One implementation (jnp), compiled once per vehicle structure: a second design of the same
    # structure reuses the program. Frequencies against scipy's generalised symmetric eigenvalue
    # problem K v = w^2 M v, damped frequencies and damping ratios against scipy's eigenvalues of
    # the state matrix A (each complex pair once: |Im| / 2 pi and -Re / |lambda|).
    from ride_jax._model.modes import _modes

    vehicle = rj.paper_vehicle()
    m = rj.modes(vehicle)
    compiled = _modes._cache_size()
    other = rj.modes(vehicle.replace(c_seat=500.0, k_susp=[15e3, 15.5e3, 16e3, 16.5e3]))
    assert _modes._cache_size() == compiled
    assert not np.allclose(other.damping_ratio, m.damping_ratio)
    mats = rj.matrices(vehicle)
    w2 = scipy.linalg.eigh(np.asarray(mats.K), np.asarray(mats.M), eigvals_only=True)
    np.testing.assert_allclose(m.frequency_hz, np.sqrt(w2) / (2 * np.pi), rtol=1e-12)
    lam = scipy.linalg.eigvals(np.asarray(rj.state_space(vehicle).A))
    up = lam[lam.imag > 0]  # the paper's car has no overdamped mode
    order = np.argsort(np.abs(up.imag))
    got = np.argsort(np.asarray(m.damped_frequency_hz))
    np.testing.assert_allclose(
        np.asarray(m.damped_frequency_hz)[got], np.abs(up.imag)[order] / (2 * np.pi), rtol=1e-12
    )
    np.testing.assert_allclose(
        np.asarray(m.damping_ratio)[got], (-up.real / np.abs(up))[order], rtol=1e-10
    )
    # The eager entry point and the same function under jit give one answer.
    jitted = jax.jit(rj.modes)(vehicle)
    np.testing.assert_allclose(jitted.frequency_hz, m.frequency_hz, rtol=1e-14)
    np.testing.assert_allclose(jitted.damping_ratio, m.damping_ratio, rtol=1e-12)
