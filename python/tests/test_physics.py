"""Physics through the Python path: the Sedov blast against the exact
solution, momentum conservation, the external acceleration."""

import numpy as np

import simd_sph
from simd_sph import problems

from conftest import lattice, periodic_box

# Shock-radius coefficient of the 2D Sedov-Taylor blast for gamma = 5/3:
# R(t) = xi0 (E t^2 / rho0)^(1/4) with xi0 = 1.1538, from the library's exact
# solution (src/exact/sedov.rs, `Sedov::xi0`, checked there against the
# published value in the test `shock_radius_coefficients`).
XI0_2D_GAMMA_5_3 = 1.1538


def cubic_w2d(r, h):
    """The library's M4 cubic spline in 2D, support radius h (docs/SCHEMES.md)."""
    q = r / h
    sigma = 80.0 / (7.0 * np.pi * h * h)
    return sigma * np.where(
        q < 0.5, 1.0 - 6.0 * q**2 + 6.0 * q**3, np.where(q < 1.0, 2.0 * (1.0 - q) ** 3, 0.0)
    )


def density_peak_radius(radius, rho, width, max_radius):
    """Radius of the peak of the radially averaged density: bins of `width`
    (a particle spacing), the fullest bin refined by the parabola through
    it and its neighbours (the measurement of `simd-sph run`)."""
    bins = int(max_radius / width)
    index = np.floor(radius / width).astype(int)
    keep = index < bins
    count = np.bincount(index[keep], minlength=bins)
    total = np.bincount(index[keep], weights=rho[keep], minlength=bins)
    mean = np.where(count > 0, total / np.maximum(count, 1), -np.inf)
    i = int(np.argmax(mean))
    shift = 0.0
    if 0 < i < bins - 1:
        a, b, c = mean[i - 1], mean[i], mean[i + 1]
        curvature = a - 2.0 * b + c
        if curvature < 0.0:
            shift = float(np.clip(0.5 * (a - c) / curvature, -0.5, 0.5))
    return (i + 0.5 + shift) * width


def test_sedov_radius_from_own_arrays():
    # The blast of `simd-sph run sedov` built from the caller's arrays: E = 1
    # spread with kernel weights (support 2.4 spacings) over the centre of
    # the periodic box [-0.5, 0.5)^2 of density 1, cold background.
    n, energy, rho0, gamma, t_end = 64, 1.0, 1.0, 5.0 / 3.0, 0.1
    pos = lattice(n, 2, -0.5, 0.5)
    count = len(pos)
    mass = np.full(count, rho0 / count)
    weights = cubic_w2d(np.linalg.norm(pos, axis=1), 2.4 / n)
    u = 1e-6 / (gamma - 1.0) + energy * weights / (weights.sum() * mass)
    sim = simd_sph.Simulation(
        pos, np.zeros_like(pos), mass, u, box=([-0.5, -0.5], [0.5, 0.5]),
        gamma=gamma, timestep="bins", threads=2,
    )
    assert sim.run_until(t_end)
    assert sim.time == t_end
    radius = np.linalg.norm(sim.pos, axis=1)
    r = density_peak_radius(radius, sim.rho, 1.0 / n, 0.5)
    r_exact = XI0_2D_GAMMA_5_3 * (energy * t_end**2 / rho0) ** 0.25
    error = r / r_exact - 1.0
    assert abs(error) < 0.03, f"shock radius {r:.4f}, exact {r_exact:.4f}, error {error:+.2%}"
    d = sim.diagnostics()
    e0 = float(np.sum(mass * u))
    assert abs(d["total"] / e0 - 1.0) < 1e-2, f"energy {d['total']} vs {e0}"


def test_sedov_problem_radius():
    sim = problems.sedov(n=48, threads=2)
    t_end = sim.end_time
    assert t_end == 0.1
    sim.run_until(t_end)
    r = density_peak_radius(np.linalg.norm(sim.pos, axis=1), sim.rho, 1.0 / 48, 0.5)
    r_exact = XI0_2D_GAMMA_5_3 * t_end**0.5
    assert abs(r / r_exact - 1.0) < 0.03, f"shock radius {r:.4f}, exact {r_exact:.4f}"


def test_momentum_conserved_to_round_off_in_f64():
    pos, vel, mass, u = periodic_box(n=24)
    sim = simd_sph.Simulation(pos, vel, mass, u, box=1.0, timestep="global", threads=2)
    assert sim.precision == "f64"
    p0 = (mass[:, None] * vel).sum(axis=0)
    for _ in range(20):
        sim.step()
    v = sim.vel
    scale = float(np.sum(mass * np.linalg.norm(v, axis=1)))
    drift = np.abs((mass[:, None] * v).sum(axis=0) - p0).max() / scale
    assert drift < 1e-12, f"momentum drift {drift:.3e} of sum m|v| = {scale:.3e}"
    d = sim.diagnostics()
    assert d["steps"] == 20
    assert np.abs(np.asarray(d["momentum"]) - p0).max() / d["momentum_scale"] < 1e-12


def test_kh_momentum_f64():
    sim = problems.kh(n=32, timestep="global", threads=2)
    p0 = np.asarray(sim.diagnostics()["momentum"])
    for _ in range(10):
        sim.step()
    d = sim.diagnostics()
    drift = np.abs(np.asarray(d["momentum"]) - p0).max() / d["momentum_scale"]
    assert drift < 1e-12, f"momentum drift {drift:.3e}"


def test_external_acceleration_accelerates_a_box_at_rest():
    pos, vel, mass, u = periodic_box(n=16, speed=0.0, jitter=0.0)
    sim = simd_sph.Simulation(pos, vel, mass, u, box=1.0, timestep="global", dt=1e-3)
    g = np.zeros_like(pos)
    g[:, 1] = -2.0
    sim.ext_acc = g
    np.testing.assert_array_equal(sim.ext_acc, g)
    for _ in range(5):
        sim.step()
    # A uniform lattice feels no SPH force, so v = g t.
    np.testing.assert_allclose(sim.vel[:, 1], -2.0 * sim.time, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sim.vel[:, 0], 0.0, atol=1e-12)


def test_interpolated_density_of_a_uniform_box():
    pos, vel, mass, u = periodic_box(n=32, speed=0.0, jitter=0.0)
    sim = simd_sph.Simulation(pos, vel, mass, u, box=1.0)
    sim.step()
    points = np.array([[0.5, 0.5], [0.1, 0.9], [0.33, 0.71]])
    rho = sim.interpolate("rho", points)
    assert rho.shape == (3,)
    np.testing.assert_allclose(rho, 1.0, rtol=1e-2)
