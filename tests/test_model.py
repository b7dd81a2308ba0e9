"""Model assembly: symmetry, definiteness, static equilibrium, stability (property tests)."""

import hypothesis.strategies as st
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings

import ride_jax as rj


def _check_structure(v):
    mats = rj.matrices(v)
    for name in ("M", "C", "K"):
        a = np.asarray(getattr(mats, name))
        np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-12 * np.abs(a).max(), err_msg=name)
    assert np.all(np.linalg.eigvalsh(np.asarray(mats.M)) > 0)
    assert np.all(np.linalg.eigvalsh(np.asarray(mats.K)) > 0)
    return mats


def test_paper_matrices_symmetric_and_positive_definite():
    _check_structure(rj.paper_vehicle())


def test_matrices_match_paper_equations_where_printed_correctly():
    """Entries of eqs. (1)-(4) and (7)-(10), which the paper prints without typos."""
    v = rj.paper_vehicle()
    K = np.asarray(rj.matrices(v).K)
    ks, kb, kc, kh = 15000.0, 13000.0, 13000.0, 13000.0
    ld, lt, b, xb, yb = 1.2218, 1.2886, 0.5, 0.1, 0.1
    assert K[0, 0] == kh and K[0, 1] == -kh  # eq. (1)
    assert K[1, 1] == kh + kc and K[1, 2] == -kc  # eq. (2)
    np.testing.assert_allclose(K[2, 3:6], [-kb, xb * kb, -yb * kb])  # eq. (3)
    np.testing.assert_allclose(K[3, 3], 4 * ks + kb)  # eq. (4)
    np.testing.assert_allclose(K[3, 4], -2 * ld * ks + 2 * lt * ks - xb * kb)
    np.testing.assert_allclose(K[3, 5], yb * kb)  # -b ks + b ks + b ks - b ks + yb kb
    np.testing.assert_allclose(K[4, 4], 2 * ld**2 * ks + 2 * lt**2 * ks + xb**2 * kb)  # eq. (6)
    np.testing.assert_allclose(K[5, 5], 4 * b**2 * ks + yb**2 * kb)  # eq. (5)
    np.testing.assert_allclose(K[6, 3:7], [-ks, ld * ks, b * ks, ks + 150000.0])  # eq. (7)
    np.testing.assert_allclose(K[8, 3:6], [-ks, -lt * ks, -b * ks])  # eq. (9)
    np.testing.assert_allclose(np.asarray(rj.matrices(v).K_road)[6:10], 150000.0 * np.eye(4))


def test_static_deflection_matches_hand_computation():
    """Symmetric car (seat on the CG, equal axle distances): loads split in four."""
    v = rj.paper_vehicle().replace(x_seat=0.0, y_seat=0.0, l_front=1.25, l_rear=1.25)
    eq = rj.static_equilibrium(v)
    g = rj.GRAVITY
    driver = (7.7 + 63.0 + 5.5) * g
    body_load = (1513.0 * g + driver) / 4  # per suspension spring
    tyre_load = body_load + 50.0 * g
    np.testing.assert_allclose(eq.tyre_load, [tyre_load] * 4, rtol=1e-12)
    np.testing.assert_allclose(eq.susp_load, [body_load] * 4, rtol=1e-12)
    z_wheel = -tyre_load / 150000.0
    z_body = z_wheel - body_load / 15000.0
    z_seat = z_body - driver / 13000.0
    z_drv = z_seat - (63.0 + 5.5) * g / 13000.0
    z_head = z_drv - 5.5 * g / 13000.0
    expected = [z_head, z_drv, z_seat, z_body, 0.0, 0.0, *([z_wheel] * 4)]
    np.testing.assert_allclose(eq.q, expected, rtol=1e-12, atol=1e-15)


def test_paper_static_loads_sum_to_weight():
    eq = rj.static_equilibrium(rj.paper_vehicle())
    total = (1513.0 + 4 * 50.0 + 7.7 + 63.0 + 5.5) * rj.GRAVITY
    np.testing.assert_allclose(float(jnp.sum(eq.tyre_load)), total, rtol=1e-12)
    # More load on the front axle (CG nearer the front, seat forward of the CG).
    assert eq.tyre_load[0] + eq.tyre_load[1] > eq.tyre_load[2] + eq.tyre_load[3]


positive = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)  # noqa: E731
corner = lambda lo, hi: st.lists(positive(lo, hi), min_size=4, max_size=4)  # noqa: E731

vehicles = st.builds(
    rj.Vehicle,
    m_sprung=positive(300, 3000),
    I_roll=positive(100, 2000),
    I_pitch=positive(300, 6000),
    m_unsprung=corner(10, 120),
    k_susp=corner(5e3, 2e5),
    c_susp=corner(50, 1e4),
    k_tyre=corner(5e4, 5e5),
    c_tyre=corner(0, 500),
    k_arb_front=positive(0, 5e4),
    k_arb_rear=positive(0, 5e4),
    m_seat=positive(2, 40),
    k_seat=positive(5e3, 2e5),
    c_seat=positive(10, 5e3),
    m_body=positive(20, 120),
    k_body=positive(5e3, 2e5),
    c_body=positive(10, 5e3),
    m_head=positive(2, 10),
    k_head=positive(5e3, 2e5),
    c_head=positive(10, 5e3),
    l_front=positive(0.5, 2.5),
    l_rear=positive(0.5, 2.5),
    half_track=corner(0.4, 1.0),
    x_seat=positive(-1.0, 1.0),
    y_seat=positive(-0.6, 0.6),
).filter(lambda v: bool(rj.design_check(v).ok))  # a car that stands: every tyre load > 0


@settings(max_examples=40, deadline=None)
@given(vehicles)
def test_random_vehicles_symmetric_definite_and_stable(v):
    _check_structure(v)
    A = np.asarray(rj.state_space(v).A)
    poles = np.linalg.eigvals(A)
    assert np.all(poles.real < 0), poles[poles.real >= 0]


@settings(max_examples=20, deadline=None)
@given(vehicles)
def test_static_transmissibility_is_one(v):
    """A uniform road lift of 1 m lifts every body by 1 m and tilts nothing."""
    mats = rj.matrices(v)
    q = np.linalg.solve(np.asarray(mats.K), np.asarray(mats.K_road) @ np.ones(4))
    np.testing.assert_allclose(q, [1, 1, 1, 1, 0, 0, 1, 1, 1, 1], atol=1e-9)


def test_outputs_reproduce_definitions():
    """C, D rows agree with the channel definitions for a random state."""
    v = rj.paper_vehicle().replace(c_tyre=100.0)
    ss = rj.state_space(v)
    mats = rj.matrices(v)
    rng = np.random.default_rng(0)
    q, qd, u, ud = rng.normal(size=10), rng.normal(size=10), rng.normal(size=4), rng.normal(size=4)
    y = np.asarray(ss.C) @ np.concatenate([q, qd]) + np.asarray(ss.D) @ np.concatenate([u, ud])
    out = dict(zip(rj.CHANNELS, y, strict=True))
    M, C, K, Kr, Cr = (np.asarray(a) for a in mats)
    qdd = np.linalg.solve(M, -K @ q - C @ qd + Kr @ u + Cr @ ud)
    np.testing.assert_allclose([out["head_acc"], out["body_acc"], out["seat_acc"]], qdd[:3])
    np.testing.assert_allclose([out[f"wheel_acc_{i}"] for i in range(1, 5)], qdd[6:])
    # Seat attachment point: 0.1 m forward of and 0.1 m right of the CG (paper x rearward).
    np.testing.assert_allclose(out["floor_acc"], qdd[3] - 0.1 * qdd[4] + 0.1 * qdd[5])
    assert out["bounce"] == q[3] and out["pitch"] == q[4] and out["roll"] == q[5]
    x = np.array([-1.2218, -1.2218, 1.2886, 1.2886])
    y_ = np.array([-0.5, 0.5, 0.5, -0.5])
    defl = q[3] + x * q[4] + y_ * q[5] - q[6:]
    np.testing.assert_allclose([out[f"susp_defl_{i}"] for i in range(1, 5)], defl)
    force = 150000.0 * (u - q[6:]) + 100.0 * (ud - qd[6:])
    np.testing.assert_allclose([out[f"tyre_force_{i}"] for i in range(1, 5)], force)


def test_matrices_vmap_equals_loop():
    vs = [rj.paper_vehicle().replace(k_seat=1e4 + 1e3 * i, x_seat=0.05 * i) for i in range(5)]
    batch = jax.tree.map(lambda *x: jnp.stack(x), *vs)
    batched = jax.vmap(rj.matrices)(batch)
    for i, v in enumerate(vs):
        np.testing.assert_allclose(batched.K[i], rj.matrices(v).K, rtol=1e-15)


# --- the assembled Model -----------------------------------------------------------------------

from helpers import reference_matrices  # noqa: E402

import ride_jax._model.assembly as model_mod  # noqa: E402


@settings(max_examples=15, deadline=None)
@given(vehicles)
def test_matrices_match_the_reference_derivation(v):
    """M, C, K, K_road, C_road equal the energy-function derivation written in tests/helpers."""
    ours = rj.matrices(v)
    for name, a, b in zip(
        ("M", "C", "K", "K_road", "C_road"), ours, reference_matrices(v), strict=True
    ):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max(), err_msg=name)


def test_model_holds_every_part_once():
    v = rj.paper_vehicle().replace(c_tyre=80.0, k_arb_front=3000.0)
    m = rj.assemble(v)
    assert bool(m.valid)
    e = m.elements
    assert e.r.shape == (len(rj.ELEMENT_NAMES), 10) and e.s.shape == (len(rj.ELEMENT_NAMES), 4)
    # The element table sums to the matrices.
    np.testing.assert_allclose(e.r.T @ (e.k[:, None] * e.r), m.matrices.K, rtol=1e-14)
    np.testing.assert_allclose(e.r.T @ (e.c[:, None] * e.s), m.matrices.C_road, rtol=1e-14)
    tyres, susp = np.array(model_mod.TYRE_ELEMENTS), np.array(model_mod.SUSP_ELEMENTS)
    assert [rj.ELEMENT_NAMES[i] for i in tyres] == [f"tyre_{i}" for i in range(1, 5)]
    np.testing.assert_allclose(e.k[tyres], v.k_tyre)
    np.testing.assert_allclose(e.c[susp], v.c_susp)
    # Static: tyre loads from the tyre elongations, summing to the weight.
    np.testing.assert_allclose(-e.k[tyres] * m.static_elongation[tyres], m.static.tyre_load)
    total = (1513.0 + 4 * 50.0 + 7.7 + 63.0 + 5.5) * rj.GRAVITY
    np.testing.assert_allclose(float(jnp.sum(m.static.tyre_load)), total, rtol=1e-12)
    np.testing.assert_allclose(m.wheelbase, 1.2218 + 1.2886)
    np.testing.assert_allclose(m.track_width, 1.0)
    np.testing.assert_allclose(m.corner_y, [-0.5, 0.5, 0.5, -0.5])
    # The wrappers return the Model's parts.
    np.testing.assert_array_equal(rj.state_space(v).C, m.state_space.C)
    np.testing.assert_array_equal(rj.static_equilibrium(m).q, m.static.q)


def test_assemble_refuses_a_batch_and_an_invalid_concrete_vehicle():
    batch = jax.tree.map(lambda x: jnp.stack([x, x]), rj.paper_vehicle())
    with pytest.raises(ValueError, match="single vehicle"):
        rj.assemble(batch)
    bad = jax.tree.map(lambda x: x, rj.paper_vehicle())
    object.__setattr__(bad, "k_susp", jnp.array([15000.0, -5.0, 15000.0, 15000.0]))
    with pytest.raises(ValueError, match=r"k_susp must be > 0 N/m and finite, got -5.0"):
        rj.assemble(bad)
    with pytest.raises(ValueError, match="k_susp must be > 0"):
        rj.paper_vehicle().replace(k_susp=-5.0)


# --- invalid designs inside jit / vmap -----------------------------------------------------------


# Module-level jitted functions so that every parametrised case reuses one compile.
_assemble_batch = jax.jit(jax.vmap(rj.assemble))
_frequencies_batch = jax.jit(jax.vmap(rj.labelled_frequencies))
_damping_batch = jax.jit(jax.vmap(lambda v: rj.modes(v).damping_ratio))


def _batch_with(field, value, index=1, n=3):
    """A batch of n paper-car variants, design ``index`` given an invalid ``field`` value."""
    vs = [rj.paper_vehicle().replace(c_susp=300.0 + 100.0 * i) for i in range(n)]
    good = jax.tree.map(lambda *x: jnp.stack(x), *vs)
    arr = jnp.asarray(getattr(good, field))
    bad = jax.tree.map(lambda x: x, good)
    object.__setattr__(bad, field, arr.at[index].set(value))
    return good, bad


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("k_susp", -15000.0),  # stiffness
        ("m_sprung", jnp.nan),  # mass
        ("I_roll", -1.0),  # inertia
        ("c_seat", -1.0),  # damping
        ("half_track", 0.0),  # geometry
        ("x_seat", jnp.inf),  # seat position
    ],
)
def test_invalid_design_is_flagged_and_its_matrices_are_nan(field, value):
    good, bad = _batch_with(field, value)
    m = _assemble_batch(bad)
    assert list(m.valid) == [True, False, True]
    for part in (*m.matrices, *m.state_space, m.static.tyre_load):
        assert np.all(np.isnan(part[1]))
    ok = _assemble_batch(good)
    np.testing.assert_array_equal(
        np.asarray(m.matrices.K)[[0, 2]], np.asarray(ok.matrices.K)[[0, 2]]
    )


@pytest.mark.parametrize(("field", "value"), [("k_susp", -15000.0), ("m_sprung", jnp.nan)])
def test_invalid_design_in_a_vmapped_batch_has_nan_modes_and_the_others_unchanged(field, value):
    good, bad = _batch_with(field, value)
    for fn in (_frequencies_batch, _damping_batch):
        ok, out = np.asarray(fn(good)), np.asarray(fn(bad))
        assert np.all(np.isnan(out[1])) and np.all(np.isfinite(ok))
        np.testing.assert_array_equal(np.asarray(out)[[0, 2]], np.asarray(ok)[[0, 2]])


def test_invalid_design_gives_nan_metrics_in_frequency_and_time_domain():
    good, bad = _batch_with("k_susp", -15000.0)
    road = rj.iso8608_road("C")
    ride = jax.vmap(lambda v: rj.ride_metrics(v, road, speed=20.0).seat_aw)
    ok, out = np.asarray(ride(good)), np.asarray(ride(bad))
    assert np.isnan(out[1]) and np.all(np.isfinite(ok))
    np.testing.assert_array_equal(np.asarray(out)[[0, 2]], np.asarray(ok)[[0, 2]])
    # Time domain: simulate_metrics takes the batch directly (traced inside its jit).
    run = dict(speed=20.0, duration=0.5, dt=5e-3, channels=("seat_acc",))
    sim = lambda v: rj.simulate_metrics(v, rj.SineRoad(), **run).rms["seat_acc"]  # noqa: E731
    ok, out = np.asarray(sim(good)), np.asarray(sim(bad))
    assert np.isnan(out[1]) and np.all(np.isfinite(ok))
    np.testing.assert_array_equal(out[[0, 2]], ok[[0, 2]])
