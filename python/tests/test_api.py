"""The API on magloc's own simulated readings: shapes, units, statuses, warm/cold starts,
the three localizers, covariance, and the GIL released while solving."""
import pathlib
import threading

import numpy as np
import pytest

import magloc


def test_rig_arrays_are_si(rig):
    assert rig.sensor_positions.shape == (16, 3)
    assert rig.sensor_axes.shape == (16, 3, 3)
    assert rig.coil_centres.shape == (27, 3)
    assert rig.coil_axes.shape == (27, 3)
    # Sensors in the plane z = 0, a few centimetres apart (metres, not millimetres).
    assert np.all(rig.sensor_positions[:, 2] == 0)
    assert 0.01 < np.ptp(rig.sensor_positions[:, 0]) < 0.5
    # Coil centres above the sensors, a few centimetres up.
    assert np.all((rig.coil_centres[:, 2] > 0.005) & (rig.coil_centres[:, 2] < 0.2))
    # The 1/4" x 1/4" N42-class cylinder: B_r V / mu0 ~ 0.2 A m^2.
    d = rig.to_dict()
    v = np.pi / 4 * d["magnet"]["diameter_m"] ** 2 * d["magnet"]["length_m"]
    assert rig.magnet_moment == pytest.approx(d["magnet"]["remanence_T"] * v / (4e-7 * np.pi),
                                              rel=1e-12)
    assert d["sensors"]["positions_m"].shape == (16, 3)
    assert d["workspace"]["z_min_m"] < d["workspace"]["z_max_m"]


def test_rig_load_path_and_errors(rig, tmp_path):
    again = magloc.Rig.load(pathlib.Path(rig.path))
    assert np.array_equal(again.sensor_positions, rig.sensor_positions)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsensors: 3\n")
    with pytest.raises(ValueError, match="bad.yaml"):
        magloc.Rig.load(str(bad))
    with pytest.raises(ValueError, match="nope.yaml"):
        magloc.Rig.load(str(tmp_path / "nope.yaml"))


def test_gain_matrix_is_coil_fields_at_sensors(rig):
    G = magloc.field.gain_matrix(rig)
    assert G.shape == (48, 27)
    for i in (0, 13, 26):
        b = magloc.field.coil(rig, i, 1.0, rig.sensor_positions, model="table")
        projected = np.einsum("sab,sb->sa", rig.sensor_axes, b).reshape(-1)
        np.testing.assert_allclose(G[:, i], projected, rtol=0, atol=1e-12 * np.abs(G).max())


def test_wrench_torque_is_m_cross_b(rig):
    p, u = np.array([0.005, -0.01, 0.08]), np.array([0.0, 0.3, 1.0])
    A = magloc.field.wrench_matrix(rig, p, u)
    assert A.shape == (6, 27)
    m = rig.magnet_moment * u / np.linalg.norm(u)
    for i in (0, 5):
        b = magloc.field.coil(rig, i, 1.0, p[None, :], model="table")[0]
        np.testing.assert_allclose(A[3:, i], np.cross(m, b), atol=1e-14 * np.linalg.norm(m) *
                                   np.linalg.norm(b))
        # Torque is perpendicular to the magnet's axis (5 DOF).
        assert abs(A[3:, i] @ u) < 1e-12 * np.linalg.norm(A[3:, i]) * np.linalg.norm(u)


def _trajectory(rig, n, sensor="future", currents=False, seed=3):
    p, u = magloc.simulate.hand_trajectory(rig, n, dt=0.002, seed=seed)
    I = np.random.default_rng(seed).uniform(-4, 4, (n, 27)) if currents else None
    B = magloc.simulate.readings(rig, p, u, sensor=sensor, seed=seed, currents=I)
    return p, u, I, B


def test_status_and_reason_are_whole_strings(rig):
    # On NumPy 2 a module built with pybind11 < 2.12 once filled these with the wrong stride
    # ('ld-startok' for 'cold-start') and list() of them raised SystemError.
    _, _, _, B = _trajectory(rig, 4)
    B[2] = np.nan
    est = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B)
    status, reason = list(est["status"]), list(est["reason"])
    assert status[:2] == ["cold-start", "ok"] and status[2] == "no-data"
    assert len(reason) == 4 and all(isinstance(r, str) for r in reason)
    assert est["status"].dtype.kind == "U" and est["status"].shape == (4,)
    assert est["iterations"].dtype == np.int32 and np.all(est["iterations"][[0, 1, 3]] > 0)


def test_dipole_localizes_simulated_trajectory(rig):
    p, u, _, B = _trajectory(rig, 300)
    assert B.shape == (300, 16, 3)
    est = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B)
    assert set(est) >= {"position", "direction", "status", "iterations", "cost", "covariance"}
    assert est["position"].shape == (300, 3) and est["covariance"].shape == (300, 5, 5)
    assert est["status"][0] == "cold-start"
    assert np.mean(est["status"] == "ok") > 0.99
    err = np.linalg.norm(est["position"] - p, axis=1)
    assert np.median(err) < 0.5e-3  # metres
    ang = np.degrees(np.arccos(np.clip(np.sum(est["direction"] * u, axis=1), -1, 1)))
    assert np.median(ang) < 1.0
    assert np.all(est["iterations"] >= 0)
    # Covariance: symmetric positive definite, position variance in m^2 (sub-mm sigmas).
    c = est["covariance"][10]
    np.testing.assert_allclose(c, c.T, atol=1e-20)
    assert np.all(np.linalg.eigvalsh(c) > 0)
    assert np.all(np.sqrt(np.diag(c)[:3]) < 1e-3)


def test_flat_and_per_sensor_layouts_agree(rig):
    _, _, _, B = _trajectory(rig, 20)
    a = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B)
    b = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B.reshape(20, 48))
    np.testing.assert_array_equal(a["position"], b["position"])


def test_maglev_removes_coil_field(rig):
    p, u, I, B = _trajectory(rig, 200, currents=True)
    good = magloc.Localizer(rig, algo="maglev", sensor="future").localize(B, currents=I)
    err = np.linalg.norm(good["position"] - p, axis=1)
    assert np.mean(good["status"] == "ok") > 0.99 and np.median(err) < 0.5e-3
    # The dipole localizer does not know the coils: the same readings fool it.
    bad = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B)
    assert np.median(np.linalg.norm(bad["position"] - p, axis=1)) > 5 * np.median(err)
    # An explicit gain matrix gives the same answer as the default coil model.
    G = magloc.field.gain_matrix(rig)
    same = magloc.Localizer(rig, algo="maglev", sensor="future", coil_model=G).localize(B, I)
    np.testing.assert_allclose(same["position"], good["position"], atol=1e-12)


def test_given_orientation(rig):
    p, u, _, B = _trajectory(rig, 100)
    est = magloc.Localizer(rig, algo="given-orientation", sensor="future").localize(
        B, direction=u)
    np.testing.assert_allclose(est["direction"], u, atol=1e-12)
    assert np.median(np.linalg.norm(est["position"] - p, axis=1)) < 0.5e-3


def test_warm_false_cold_starts_every_frame(rig):
    _, _, _, B = _trajectory(rig, 30)
    loc = magloc.Localizer(rig, algo="dipole", sensor="future")
    cold = loc.localize(B, warm=False)
    assert np.all(cold["status"] == "cold-start")
    warm = loc.localize(B)  # continues from the last estimate of the previous call
    assert warm["status"][0] == "ok"
    loc.reset()
    assert loc.localize(B[:1])["status"][0] == "cold-start"


def test_missing_axes_are_nan_and_saturation_is_reported(rig):
    p, u, _, B = _trajectory(rig, 50)
    B = B.copy()
    B[:, 3, :] = np.nan  # one sensor lost
    est = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B)
    assert np.median(np.linalg.norm(est["position"] - p, axis=1)) < 1e-3
    empty = magloc.Localizer(rig, algo="dipole").localize(np.full((2, 16, 3), np.nan))
    assert list(empty["status"]) == ["no-data", "no-data"]
    # The HMC5983 saturates (+-8.1 G) under strong coil currents: NaN, never a fake reading.
    I = np.full((1, 27), 4.0)
    sat = magloc.simulate.readings(rig, p[:1], u[:1], sensor="hmc5983", currents=I)
    assert np.isnan(sat).any()
    assert np.all(np.abs(sat[~np.isnan(sat)]) <= 8.1e-4)


def test_simulate_is_seeded(rig):
    p, u = magloc.simulate.random_poses(rig, 5, seed=2)
    a = magloc.simulate.readings(rig, p, u, sensor="hmc5983", noise=0.01, seed=7)
    b = magloc.simulate.readings(rig, p, u, sensor="hmc5983", noise=0.01, seed=7)
    c = magloc.simulate.readings(rig, p, u, sensor="hmc5983", noise=0.01, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # Ideal readings are exactly the cylinder field projected on the sensor axes.
    ideal = magloc.simulate.readings(rig, p, u)
    for k in range(5):
        f = magloc.field.cylinder(rig, p[k], u[k], rig.sensor_positions)
        np.testing.assert_allclose(ideal[k], np.einsum("sab,sb->sa", rig.sensor_axes, f),
                                   rtol=0, atol=1e-15)


def test_gil_is_released_while_solving(rig):
    _, _, _, B = _trajectory(rig, 400)
    loc = magloc.Localizer(rig, algo="dipole", sensor="future")
    spins = 0
    t = threading.Thread(target=lambda: loc.localize(B, warm=False))
    t.start()
    while t.is_alive():
        spins += 1
    t.join()
    # With the GIL held for the whole C++ loop this thread could not run at all meanwhile.
    assert spins > 1000
