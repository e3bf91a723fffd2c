"""Bad input raises ValueError (or OSError for a missing file) with a message that names the
argument and says what is wrong; never a crash, never a silent wrong answer."""
import numpy as np
import pytest

import magloc


@pytest.fixture(scope="module")
def loc(rig):
    return magloc.Localizer(rig, algo="dipole")


@pytest.fixture(scope="module")
def maglev(rig):
    return magloc.Localizer(rig, algo="maglev")


@pytest.mark.parametrize("shape", [(5, 16, 2), (5, 15, 3), (5, 47), (48,), (2, 2, 16, 3)])
def test_localize_wrong_shape(loc, shape):
    with pytest.raises(ValueError, match=r"B: expected shape \(N, 16, 3\) or \(N, 48\)"):
        loc.localize(np.zeros(shape))


@pytest.mark.parametrize("bad", [np.zeros((2, 48), dtype=complex), np.array([["a"] * 48] * 2),
                                 np.zeros((2, 48), dtype=bool), [[object()] * 48] * 2, None,
                                 "B"])
def test_localize_wrong_dtype(loc, bad):
    with pytest.raises(ValueError, match="B: expected"):
        loc.localize(bad)


def test_localize_converts_other_real_dtypes(loc):
    B = magloc.simulate.readings(loc.rig, [[0, 0, 0.08]], [[0, 0, 1]])
    a = loc.localize(B.astype(np.float32), warm=False)
    b = loc.localize(np.asfortranarray(B.reshape(1, 48)), warm=False)  # not C-contiguous
    c = loc.localize(B.tolist(), warm=False)
    assert np.linalg.norm(a["position"][0] - [0, 0, 0.08]) < 1e-3
    np.testing.assert_array_equal(b["position"], c["position"])


def test_localize_infinite_reading(loc):
    B = np.zeros((3, 48))
    B[2, 7] = np.inf
    with pytest.raises(ValueError, match="B: frame 2 axis 7 is infinite"):
        loc.localize(B)


def test_maglev_needs_currents_of_the_right_shape(maglev):
    B = np.zeros((4, 48))
    with pytest.raises(ValueError, match="currents: the maglev localizer needs"):
        maglev.localize(B)
    with pytest.raises(ValueError, match=r"currents: expected shape \(4, 27\)"):
        maglev.localize(B, currents=np.zeros((3, 27)))
    with pytest.raises(ValueError, match=r"currents: expected shape \(4, 27\)"):
        maglev.localize(B, currents=np.zeros((4, 26)))
    I = np.zeros((4, 27))
    I[1, 3] = np.nan
    with pytest.raises(ValueError, match="currents: row 1 is not finite"):
        maglev.localize(B, currents=I)


def test_given_orientation_needs_directions(rig):
    g = magloc.Localizer(rig, algo="given-orientation")
    B = np.zeros((2, 48))
    with pytest.raises(ValueError, match="direction: the given-orientation localizer needs"):
        g.localize(B)
    with pytest.raises(ValueError, match="direction: row 1 is the zero vector"):
        g.localize(B, direction=[[0, 0, 1], [0, 0, 0]])
    with pytest.raises(ValueError, match="direction: row 0 is not finite"):
        g.localize(B, direction=[[np.nan, 0, 1], [0, 0, 1]])


@pytest.mark.parametrize("kwargs,match", [
    ({"algo": "kalman"}, "algo: "), ({"sensor": "hmc9999"}, "sensor: "),
    ({"weighting": "some"}, "weighting: "), ({"noise": -0.1}, "noise: "),
    ({"algo": "maglev", "coil_model": np.zeros((48, 26))}, "coil_model: gain matrix is 48x26"),
    ({"algo": "maglev", "coil_model": "/nonexistent/model.yaml"}, "coil_model: "),
])
def test_localizer_bad_options(rig, kwargs, match):
    with pytest.raises(ValueError, match=match):
        magloc.Localizer(rig, **kwargs)


def test_field_bad_points(rig):
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\), got \(4, 2\)"):
        magloc.field.dipole([0, 0, 1], [0, 0, 0], np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\), got \(3,\)"):
        magloc.field.cylinder(rig, [0, 0, 0.08], [0, 0, 1], np.zeros(3))
    pts = np.zeros((3, 3))
    pts[2, 0] = np.nan
    with pytest.raises(ValueError, match="points: row 2 is not finite"):
        magloc.field.coil(rig, 0, 1.0, pts)
    with pytest.raises(ValueError, match="points: row 0 is at the dipole position"):
        magloc.field.dipole([0, 0, 1], [0, 0, 0], np.zeros((1, 3)))
    with pytest.raises(ValueError, match="moment_vec: expected shape"):
        magloc.field.dipole([0, 1], [0, 0, 0], np.ones((1, 3)))
    with pytest.raises(ValueError, match="direction: must be a non-zero vector"):
        magloc.field.cylinder(rig, [0, 0, 0.08], [0, 0, 0], np.ones((1, 3)))
    with pytest.raises(ValueError, match="index: coil 27 out of range 0..26"):
        magloc.field.coil(rig, 27, 1.0, np.ones((1, 3)))
    with pytest.raises(ValueError, match="model: expected 'exact' or 'table'"):
        magloc.field.gain_matrix(rig, model="fast")
    with pytest.raises(ValueError, match="position: is not finite"):
        magloc.field.wrench_matrix(rig, [np.inf, 0, 0.08], [0, 0, 1])


def test_field_empty_points(rig):
    assert magloc.field.dipole([0, 0, 1], [0, 0, 0], np.zeros((0, 3))).shape == (0, 3)


def test_simulate_bad_input(rig):
    p = np.array([[0, 0, 0.08], [0.01, 0, 0.08]])
    u = np.array([[0, 0, 1], [0, 0, 1]])
    with pytest.raises(ValueError, match=r"directions: expected shape \(2, 3\)"):
        magloc.simulate.readings(rig, p, u[:1])
    with pytest.raises(ValueError, match="directions: row 1 is the zero vector"):
        magloc.simulate.readings(rig, p, [[0, 0, 1], [0, 0, 0]])
    with pytest.raises(ValueError, match="positions: row 1 is not finite"):
        magloc.simulate.readings(rig, [[0, 0, 0.08], [np.nan, 0, 0.08]], u)
    inside = rig.sensor_positions[[5]]
    with pytest.raises(ValueError, match="positions: row 0 puts sensor 5 inside the magnet"):
        magloc.simulate.readings(rig, inside, u[:1])
    with pytest.raises(ValueError, match="sensor: "):
        magloc.simulate.readings(rig, p, u, sensor="best")
    with pytest.raises(ValueError, match=r"currents: expected shape \(2, 27\)"):
        magloc.simulate.readings(rig, p, u, currents=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="noise: "):
        magloc.simulate.readings(rig, p, u, noise=2.0)


def test_recording_bad_files(tmp_path):
    with pytest.raises(OSError):
        magloc.Recording.open(str(tmp_path / "missing.lcmlog"))
    junk = tmp_path / "junk.lcmlog"
    junk.write_bytes(b"\x00not an lcm log at all" * 10)
    rec = magloc.Recording.open(str(junk))  # readable prefix (none) and a report, no crash
    assert len(rec) == 0 and rec.frames.shape[0] == 0


def test_dipole_checks_currents_it_ignores(loc):
    with pytest.raises(ValueError, match=r"currents: expected shape \(2, 27\)"):
        loc.localize(np.zeros((2, 48)), currents=np.zeros((2, 3)))


def test_readings_in_gauss_and_positions_in_millimetres_are_refused(rig):
    p, u = magloc.simulate.random_poses(rig, 5, seed=4)
    B = magloc.simulate.readings(rig, p, u, sensor="future", seed=4)
    loc = magloc.Localizer(rig, algo="dipole", sensor="future")
    assert set(loc.localize(B)["status"]) <= {"ok", "cold-start"}  # tesla: fine
    with pytest.raises(ValueError, match="look like gauss"):
        loc.localize(B * 1e4)
    with pytest.raises(ValueError, match="look like millimetres"):
        magloc.simulate.readings(rig, p * 1e3, u, sensor="future")
