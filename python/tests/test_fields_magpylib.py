"""magloc's field models against magpylib (an independent implementation) at the tolerances
of the C++ tests (tests/physics): dipole 1e-12, cylinder 1e-10, thick coil 1e-9 against a
2-D (20 x 30) Gauss-Legendre quadrature of magpylib current loops, the shipped coil table 1e-4.

magpylib uses the 2019 SI mu0 for dipoles and currents, magloc the pre-2019 exact 4 pi 1e-7
(5e-10 apart, see core/units.h): the references are rescaled by that ratio."""
import magpylib
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import magloc

MU0_RATIO = 4e-7 * np.pi / magpylib.mu_0


def _rotation_z_to(u):
    u = np.asarray(u, float) / np.linalg.norm(u)
    if np.allclose(u, [0, 0, 1]):
        return Rotation.identity()
    if np.allclose(u, [0, 0, -1]):
        return Rotation.from_rotvec([np.pi, 0, 0])
    axis = np.cross([0, 0, 1], u)
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.arccos(u[2]))


def _points(rng, n=40):
    # Sensor-plane points and workspace points, away from any source.
    plane = np.c_[rng.uniform(-0.08, 0.08, (n, 2)), np.zeros(n)]
    space = np.c_[rng.uniform(-0.05, 0.05, (n, 2)), rng.uniform(-0.03, 0.03, n)]
    return plane, space


def _rel(a, b):
    return np.max(np.linalg.norm(a - b, axis=1) / np.linalg.norm(b, axis=1))


def test_dipole(rng):
    for _ in range(5):
        m = rng.normal(size=3) * 0.2
        p = rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.08]
        plane, _ = _points(rng)
        ref = magpylib.misc.Dipole(moment=m, position=p).getB(plane) * MU0_RATIO
        assert _rel(magloc.field.dipole(m, p, plane), ref) < 1e-12


def test_cylinder(rig, rng):
    d = rig.to_dict()["magnet"]
    for u in ([0, 0, 1], [0, 0, -1], [0.3, -0.2, 0.9], [1, 0, 0]):
        p = np.r_[rng.uniform(-0.03, 0.03, 2), rng.uniform(0.06, 0.1)]
        magnet = magpylib.magnet.Cylinder(polarization=(0, 0, d["remanence_T"]),
                                          dimension=(d["diameter_m"], d["length_m"]),
                                          position=p, orientation=_rotation_z_to(u))
        plane, _ = _points(rng)
        near = p + rng.normal(size=(20, 3)) * 0.01  # a centimetre around it
        near = near[np.linalg.norm(near - p, axis=1) > 0.008]
        for pts in (plane, near):
            ref = magnet.getB(pts)  # polarization in tesla: no mu0 involved
            assert _rel(magloc.field.cylinder(rig, p, u, pts), ref) < 1e-10


def _magpylib_coil(rig, i, current, nr=20, nz=30):
    d = rig.to_dict()["coils"]
    r1, r2, h = d["inner_radius_m"][i], d["outer_radius_m"][i], d["height_m"][i]
    turns, gain = d["turns"][i], d["gain"][i]
    xr, wr = np.polynomial.legendre.leggauss(nr)
    xz, wz = np.polynomial.legendre.leggauss(nz)
    r = r1 + (xr + 1) * (r2 - r1) / 2
    z = xz * h / 2
    density = turns / ((r2 - r1) * h)  # turns per m^2 of cross-section
    loops = [magpylib.current.Circle(current=current * gain * density * wr[a] * (r2 - r1) / 2 *
                                     wz[b] * h / 2, diameter=2 * r[a], position=(0, 0, z[b]))
             for a in range(nr) for b in range(nz)]
    coil = magpylib.Collection(*loops)
    coil.orientation = _rotation_z_to(rig.coil_axes[i])
    coil.position = rig.coil_centres[i]
    return coil


@pytest.mark.parametrize("i", [0, 13, 26])
def test_coil_exact_and_table(rig, rng, i):
    coil = _magpylib_coil(rig, i, 2.5)
    plane, space = _points(rng, 15)
    pts = np.r_[rig.sensor_positions, plane, space + [0, 0, 0.08]]
    pts = pts[np.linalg.norm(pts - rig.coil_centres[i], axis=1) > 0.02]
    ref = coil.getB(pts) * MU0_RATIO
    assert _rel(magloc.field.coil(rig, i, 2.5, pts, model="exact"), ref) < 1e-9
    assert _rel(magloc.field.coil(rig, i, 2.5, pts, model="table"), ref) < 1e-4


def test_gain_matrix_against_magpylib(rig):
    G = magloc.field.gain_matrix(rig, model="exact")
    for i in (4, 22):
        b = _magpylib_coil(rig, i, 1.0, 12, 16).getB(rig.sensor_positions) * MU0_RATIO
        ref = np.einsum("sab,sb->sa", rig.sensor_axes, b).reshape(-1)
        assert np.max(np.abs(G[:, i] - ref)) < 1e-6 * np.max(np.abs(ref))


def test_wrench_matrix_against_magpylib(rig):
    p, u = np.array([0.004, 0.007, 0.08]), np.array([0.2, 0.1, 1.0])
    u = u / np.linalg.norm(u)
    m = rig.magnet_moment * u
    A = magloc.field.wrench_matrix(rig, p, u, model="exact")
    for i in (1, 12):
        coil = _magpylib_coil(rig, i, 1.0, 12, 16)
        b = coil.getB(p) * MU0_RATIO
        np.testing.assert_allclose(A[3:, i], np.cross(m, b), rtol=0,
                                   atol=1e-6 * np.linalg.norm(m) * np.linalg.norm(b))
        # Force = grad(m . B), by central differences of magpylib's field.
        h = 1e-5
        f = [(m @ coil.getB(p + h * e) - m @ coil.getB(p - h * e)) / (2 * h) * MU0_RATIO
             for e in np.eye(3)]
        np.testing.assert_allclose(A[:3, i], f, rtol=0, atol=1e-5 * np.linalg.norm(f))
