"""Model assembly: symmetry, definiteness, static equilibrium, stability (property tests)."""

import hypothesis.strategies as st
import jax
import jax.numpy as jnp
import numpy as np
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
)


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
