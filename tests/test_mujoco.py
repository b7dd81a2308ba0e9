"""Cross-validation against MuJoCo: an independent multibody build of the same vehicle.

The MuJoCo model is generated from the vehicle's parameters only (bodies, joints, spring-damper
tendons); ride_jax's side is its element-assembled linear model. Acceptance (issue 8): natural
frequencies within 0.5 % for all 10 modes, steady-state peaks of the paper scenario within 5 %.
The measured agreement is far tighter, and is asserted too.
"""

import numpy as np
import pytest
from helpers import lsim_reference

import ride_jax as rj
from ride_jax._app import paper as _paper

mujoco = pytest.importorskip("mujoco")

PEAK_CHANNELS = ("head_acc", "seat_acc", "bounce", "pitch", "roll")


def _other_vehicle() -> rj.Vehicle:
    """An asymmetric design exercising every element: per-corner values, tyre damping, bars."""
    return rj.paper_vehicle().replace(
        m_unsprung=[45.0, 48.0, 55.0, 52.0],
        k_susp=[18000.0, 17000.0, 14000.0, 15000.0],
        c_susp=[1500.0, 1400.0, 1200.0, 1300.0],
        k_tyre=[160000.0, 155000.0, 150000.0, 145000.0],
        c_tyre=[150.0, 100.0, 80.0, 120.0],
        k_arb_front=9000.0,
        k_arb_rear=4000.0,
        half_track=[0.75, 0.72, 0.70, 0.73],
        x_seat=-0.3,
        y_seat=-0.35,
        c_seat=400.0,
    )


def _lsim_reference(vehicle, t, u, u_dot):
    """The linear model of tests/helpers integrated by scipy, from rest (u(0) = 0)."""
    y = lsim_reference(vehicle, t, u, rj.CHANNELS, x0=np.zeros(20), Ud=u_dot)
    return {name: y[:, i] for i, name in enumerate(rj.CHANNELS)}


def _paper_road(vehicle, t):
    delay = float(vehicle.wheelbase) / (80.0 / 3.6)
    w = 2 * np.pi * 0.8
    tau = t[:, None] - np.array([0.0, 0.0, delay, delay])
    on = tau >= 0
    return np.where(on, 1e-3 * np.sin(w * tau), 0.0), np.where(on, 1e-3 * w * np.cos(w * tau), 0.0)


@pytest.mark.parametrize("vehicle", [rj.paper_vehicle(), _other_vehicle()], ids=["paper", "other"])
def test_natural_frequencies_match_ride_jax(vehicle):
    ours = rj.modes(vehicle)
    theirs = rj.mujoco_modes(vehicle)
    assert sorted(theirs.labels) == sorted(ours.labels)
    f_ours = dict(zip(ours.labels, np.asarray(ours.frequency_hz), strict=True))
    zeta_ours = dict(zip(ours.labels, np.asarray(ours.damping_ratio), strict=True))
    for label, f, zeta in zip(
        theirs.labels, theirs.frequency_hz, theirs.damping_ratio, strict=True
    ):
        rel = abs(f / f_ours[label] - 1)
        assert rel < 0.005, (label, f, f_ours[label])  # acceptance: 0.5 %
        assert rel < 1e-7, (label, f, f_ours[label])  # measured: ~1e-10 (finite differences)
        assert zeta == pytest.approx(zeta_ours[label], rel=1e-6), label


def test_mujoco_frequencies_match_paper_matlab_column():
    # Independent of ride_jax: MuJoCo against the paper's printed Table 3 (4 decimals).
    theirs = rj.mujoco_modes(rj.paper_vehicle())
    got = dict(zip(theirs.labels, theirs.frequency_hz, strict=True))
    wheels = sorted(f for label, f in got.items() if label.startswith("wheel"))
    paper_wheels = sorted(matlab for label, matlab, _ in _paper.TABLE3 if label == "wheel")
    np.testing.assert_allclose(wheels, paper_wheels, atol=1.5e-4)
    for label, matlab, _ in _paper.TABLE3:
        if label != "wheel":
            assert got[label] == pytest.approx(matlab, abs=1e-4), label


def test_linearised_mass_and_stiffness_are_ride_jax_matrices():
    # MuJoCo's finite-difference stiffness and its mass matrix, element by element.
    vehicle = _other_vehicle()
    theirs = rj.mujoco_modes(vehicle)
    mats = rj.matrices(vehicle)
    K = np.asarray(mats.K)
    np.testing.assert_allclose(theirs.stiffness, K, atol=1e-7 * np.abs(K).max())
    np.testing.assert_allclose(theirs.mass, np.asarray(mats.M), rtol=1e-12, atol=1e-9)


def test_transition_damped_frequencies_converge_first_order():
    # mjd_transitionFD with implicitfast: error against the continuous linearisation is O(dt).
    vehicle = rj.paper_vehicle()
    exact = rj.mujoco_modes(vehicle).damped_frequency_hz
    errs = [
        np.max(np.abs(rj.mujoco_modes(vehicle, damped="transition", timestep=dt)
                      .damped_frequency_hz / exact - 1))
        for dt in (2e-3, 1e-3)
    ]  # fmt: skip
    assert errs[1] < 0.01
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.1)


def test_paper_scenario_steady_state_peaks():
    # MuJoCo against ride_jax.simulate on the paper's road test, peaks over the last 10 s.
    vehicle = rj.paper_vehicle()
    duration, dt = 30.0, 2e-3
    res = rj.mujoco_simulate(vehicle, duration=duration, timestep=dt, integrator="RK4")
    u, _ = _paper_road(vehicle, res.t)
    np.testing.assert_allclose(res.road, u, atol=1e-15)
    ours = rj.simulate(
        vehicle, rj.SineRoad(amplitude=1e-3, frequency_hz=0.8), speed=80.0 / 3.6,
        duration=duration, dt=dt, channels=PEAK_CHANNELS,
    )  # fmt: skip
    np.testing.assert_allclose(np.asarray(ours.t), res.t, atol=1e-9)
    ref = {name: np.asarray(y) for name, y in ours.channels.items()}
    steady = res.t >= duration - 10.0
    for name in PEAK_CHANNELS:
        peak_mj = np.max(np.abs(res.channels[name][steady]))
        peak_rj = np.max(np.abs(ref[name][steady]))
        rel = abs(peak_mj / peak_rj - 1)
        assert rel < 0.05, (name, peak_mj, peak_rj)  # acceptance: 5 %
        assert rel < 1e-4, (name, peak_mj, peak_rj)  # measured: ~1e-5 at dt = 2 ms
    # The seat peak is the paper's quoted 0.121 m/s^2 within its plot-reading accuracy.
    peak_seat = np.max(np.abs(res.channels["seat_acc"][steady]))
    assert peak_seat == pytest.approx(_paper.STEADY_STATE["seat_acc_peak"], rel=0.1)


def test_time_history_with_tyre_damping_and_callable_road():
    # Road velocity reaches the wheels through c_tyre: a road given as a callable, all 4 wheels
    # different, checked sample by sample against ride_jax's state space.
    vehicle = _other_vehicle()
    w = 2 * np.pi * np.array([1.3, 2.1, 3.7, 5.2])
    amp = np.array([2e-3, 1.5e-3, 1e-3, 0.8e-3])

    def road(t):
        return amp * np.sin(w * t), amp * w * np.cos(w * t)

    res = rj.mujoco_simulate(vehicle, road, duration=2.0, timestep=1e-3, sample_every=2)
    assert res.t[1] == pytest.approx(2e-3)
    u, u_dot = road(res.t[:, None])
    ref = _lsim_reference(vehicle, res.t, u, u_dot)
    for name in (*PEAK_CHANNELS, "z_wheel_1", "z_wheel_4"):
        scale = np.max(np.abs(ref[name]))
        np.testing.assert_allclose(res.channels[name], ref[name], atol=2e-3 * scale, err_msg=name)


def test_sign_conventions_follow_ride_jax():
    # Raising the road under the front right wheel lifts the right side (roll > 0 in ride_jax's
    # z_s + x theta + y phi, y to the right) and the nose (pitch < 0, positive is nose down).
    vehicle = rj.paper_vehicle()
    lift = np.array([0.0, 1e-3, 0.0, 0.0])
    res = rj.mujoco_simulate(
        vehicle.replace(c_susp=3000.0, c_seat=500.0, c_body=500.0, c_head=300.0),
        lambda t: (lift * min(t / 0.5, 1.0), lift / 0.5 * (t < 0.5)),
        duration=15.0,
        timestep=2e-3,
        sample_every=50,
    )
    mats = rj.matrices(vehicle)
    q = np.linalg.solve(np.asarray(mats.K), np.asarray(mats.K_road) @ lift)
    assert q[5] > 0 and q[4] < 0
    assert res.channels["roll"][-1] == pytest.approx(q[5], rel=1e-3)
    assert res.channels["pitch"][-1] == pytest.approx(q[4], rel=1e-3)
    assert res.channels["bounce"][-1] == pytest.approx(q[3], rel=1e-3)


def test_mjcf_is_generated_from_the_vehicle():
    vehicle = rj.paper_vehicle().replace(k_arb_front=5000.0)
    model = rj.mujoco_model(vehicle)
    assert [model.joint(i).name for i in range(model.njnt)] == list(
        ("bounce", "pitch", "roll", "z_seat", "z_body", "z_head",
         "z_wheel_1", "z_wheel_2", "z_wheel_3", "z_wheel_4")
    )  # fmt: skip
    assert model.body("sprung").mass[0] == pytest.approx(1513.0)
    np.testing.assert_allclose(model.body("sprung").inertia[:2], [637.26, 2443.26])
    assert model.tendon_stiffness[model.tendon("arb_front").id] == pytest.approx(5000.0)
    assert model.ntendon == 3 + 8 + 1  # driver chain, suspensions and tyres, one bar
    assert "arb_rear" not in rj.mujoco_xml(vehicle)
    np.testing.assert_allclose(model.opt.gravity, 0.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(timestep=0.0), "timestep"),
        (dict(timestep=float("nan")), "timestep"),
        (dict(integrator="leapfrog"), "integrator"),
        (dict(duration=-1.0), "duration"),
        (dict(speed_kmh=0.0), "speed_kmh"),
        (dict(sample_every=0), "sample_every"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rj.mujoco_simulate(rj.paper_vehicle(), **kwargs)


def test_bad_vehicle_and_mode_options_raise():
    import jax

    batch = jax.tree.map(lambda *x: np.stack(x), rj.paper_vehicle(), rj.paper_vehicle())
    with pytest.raises(ValueError, match="single vehicle"):
        rj.mujoco_xml(batch)
    with pytest.raises(ValueError, match="RK4"):
        rj.mujoco_modes(rj.paper_vehicle(), damped="transition", integrator="RK4")
    with pytest.raises(ValueError, match="eps"):
        rj.mujoco_modes(rj.paper_vehicle(), eps=-1.0)
