"""The Python interface: the caller's order, errors, the GIL, checkpoints,
snapshots, options and callbacks."""

import threading
import time

import numpy as np
import pytest

import simd_sph
from simd_sph import problems

from conftest import periodic_box


def shuffled_box(n=16, seed=7):
    """A periodic box in a random order with distinct masses (so the
    library's Morton sort has real work and a mix-up shows)."""
    pos, vel, mass, u = periodic_box(n=n, seed=seed)
    rng = np.random.default_rng(seed + 1)
    order = rng.permutation(len(mass))
    mass = mass * (1.0 + 0.01 * rng.uniform(-1.0, 1.0, len(mass)))
    return pos[order], vel[order], mass[order], u[order]


def test_fields_come_back_in_the_callers_order():
    pos, vel, mass, u = shuffled_box()
    sim = simd_sph.Simulation(pos, vel, mass, u, box=1.0, timestep="global", threads=2)
    assert len(sim) == len(mass) and sim.dim == 2
    np.testing.assert_array_equal(sim.mass, mass)
    np.testing.assert_array_equal(sim.pos, pos)
    np.testing.assert_array_equal(sim.vel, vel)
    sim.step()
    dt = sim.time  # one global step from t = 0
    assert dt > 0.0 and sim.steps == 1
    np.testing.assert_array_equal(sim.mass, mass)
    moved = sim.pos - pos
    # Positions moved by about v dt (the jitter's pressure forces and the
    # viscosity add a dt^2 / 2, up to ~5% of the largest v dt here); in a
    # mixed-up order they would be off by the whole v dt.
    scale = np.abs(vel).max() * dt
    np.testing.assert_allclose(moved, vel * dt, rtol=0.0, atol=0.15 * scale)
    assert np.median(np.abs(moved - vel * dt)) < 0.02 * scale
    # Velocities change by the viscosity of the random flow (up to ~20%).
    np.testing.assert_allclose(sim.vel, vel, atol=0.3 * np.abs(vel).max())
    for name in ["rho", "p", "cs", "h", "u", "du_dt", "v_sig", "alpha", "omega"]:
        assert getattr(sim, name).shape == (len(mass),), name
    for name in ["pos", "vel", "acc", "ext_acc"]:
        assert getattr(sim, name).shape == (len(mass), 2), name
    assert set(simd_sph.FIELDS) >= {"pos", "vel", "acc", "mass", "u", "h", "rho", "p", "cs"}


def test_written_fields_read_back_in_the_callers_order():
    pos, vel, mass, u = shuffled_box()
    sim = simd_sph.Simulation(pos, vel, mass, u, box=1.0)
    new_u = np.linspace(1.0, 2.0, len(u))
    sim.u = new_u
    np.testing.assert_array_equal(sim.u, new_u)
    sim.write_field("mass", mass * 2)
    np.testing.assert_array_equal(sim.read_field("mass"), mass * 2)


def test_negative_mass_names_the_particle():
    pos, vel, mass, u = periodic_box(n=4)
    mass[7] = -1.0
    with pytest.raises(simd_sph.Error, match=r"\b7\b") as info:
        simd_sph.Simulation(pos, vel, mass, u, box=1.0)
    assert isinstance(info.value, ValueError)
    assert info.value.kind == "input"
    assert "mass" in str(info.value)


def test_nan_energy_names_the_particle():
    pos, vel, mass, u = periodic_box(n=4)
    u[3] = np.nan
    with pytest.raises(simd_sph.Error, match=r"\b3\b") as info:
        simd_sph.Simulation(pos, vel, mass, u, box=1.0)
    assert info.value.kind == "input"


def test_shapes_are_checked_by_name():
    pos, vel, mass, u = periodic_box(n=4)
    with pytest.raises(simd_sph.Error, match=r"vel must have shape \(16, 2\), got \(15, 2\)"):
        simd_sph.Simulation(pos, vel[:15], mass, u)
    with pytest.raises(simd_sph.Error, match=r"mass must have shape \(16,\), got \(16, 1\)"):
        simd_sph.Simulation(pos, vel, mass[:, None], u)
    with pytest.raises(simd_sph.Error, match=r"pos must have shape"):
        simd_sph.Simulation(pos[None], vel, mass, u)
    with pytest.raises(simd_sph.Error, match=r"box"):
        simd_sph.Simulation(pos, vel, mass, u, box=([0.0], [1.0, 1.0]))
    pos, vel, mass, u = periodic_box(n=8)
    sim = simd_sph.Simulation(pos, vel, mass, u, box=1.0)
    with pytest.raises(simd_sph.Error, match=r"u must have shape \(64,\), got \(3,\)"):
        sim.u = np.ones(3)
    with pytest.raises(simd_sph.Error, match=r"points must have shape \(N, 2\)"):
        sim.interpolate("rho", np.zeros((4, 3)))


def test_dtypes_are_converted_or_refused():
    pos, vel, mass, u = periodic_box(n=4)
    sim = simd_sph.Simulation(pos.astype(np.float32), vel.astype(np.float16), mass, u.astype(int))
    assert sim.u.dtype == np.float64
    np.testing.assert_array_equal(sim.u, u.astype(int))
    with pytest.raises(TypeError, match="mass"):
        simd_sph.Simulation(pos, vel, mass.astype(complex), u)
    with pytest.raises(TypeError, match="u"):
        simd_sph.Simulation(pos, vel, mass, ["a"] * len(mass))
    # Strided views are copied to contiguous arrays.
    wide = np.zeros((len(mass), 4))
    wide[:, ::2] = pos
    simd_sph.Simulation(wide[:, ::2], vel, mass, u)


def test_one_dimension_accepts_flat_arrays():
    n = 64
    x = (np.arange(n) + 0.5) / n
    sim = simd_sph.Simulation(x, np.zeros(n), np.full(n, 1.0 / n), np.ones(n), box=1.0)
    assert sim.dim == 1 and sim.pos.shape == (n, 1)
    sim.step()


def test_library_errors_for_options_and_precision():
    pos, vel, mass, u = periodic_box(n=4)
    with pytest.raises(simd_sph.Error):
        simd_sph.Simulation(pos, vel, mass, u, no_such_option=1)
    with pytest.raises(simd_sph.Error, match="precision"):
        simd_sph.Simulation(pos, vel, mass, u, precision="f16")
    with pytest.raises(simd_sph.Error):
        simd_sph.Simulation(pos, vel, mass, u, kernel="quintic")
    with pytest.raises(TypeError, match="gamma"):
        simd_sph.Simulation(pos, vel, mass, u, gamma=[1.4])


def test_options_are_passed_as_text():
    pos, vel, mass, u = periodic_box(n=8)
    sim = simd_sph.Simulation(
        pos, vel, mass, u, box=1.0, gamma=1.4, cfl=np.float64(0.2), balsara=False,
        kernel="wendland-c2", timestep="global", threads=1,
    )
    assert float(sim.option("gamma")) == 1.4
    assert float(sim.option("cfl")) == 0.2
    assert sim.option("balsara") == "off"
    assert sim.option("kernel") == "wendland-c2"
    sim.set_option("cfl", 0.1)
    assert float(sim.option("cfl")) == 0.1
    assert "gamma" in simd_sph.Simulation.option_names()


def test_the_gil_is_released_while_stepping():
    sim = problems.uniform(n=128, threads=1, timestep="global")
    sim.step()  # the first step also computes the initial density
    counter = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            counter[0] += 1

    thread = threading.Thread(target=count)
    thread.start()
    try:
        time.sleep(0.05)
        before = counter[0]
        start = time.perf_counter()
        steps = 0
        while time.perf_counter() - start < 0.3:
            sim.step()
            steps += 1
        during = counter[0] - before
    finally:
        stop.set()
        thread.join()
    # With the GIL held the counter could move only between steps.
    assert during > 1000 * steps, f"counter advanced {during} in {steps} steps"


def test_run_until_calls_back_and_can_stop():
    sim = problems.sedov(n=16)
    times = []

    def callback(s):
        times.append(s.time)
        return len(times) < 3

    assert sim.run_until(0.05, every=0.01, callback=callback) is False
    np.testing.assert_allclose(times, [0.01, 0.02, 0.03])
    assert sim.time == pytest.approx(0.03)
    assert sim.run_until(0.05) is True
    assert sim.time == 0.05


def test_checkpoint_round_trip_is_bitwise(tmp_path):
    sim = problems.sedov(n=24)
    for _ in range(5):
        sim.step()
    path = tmp_path / "sedov.ckpt"
    sim.save_checkpoint(path)
    again = simd_sph.Simulation.load_checkpoint(path)
    assert again.dim == sim.dim and again.precision == sim.precision
    assert again.time == sim.time and len(again) == len(sim)
    for _ in range(5):
        sim.step()
        again.step()
    assert again.time == sim.time and again.steps == sim.steps
    for name in ["pos", "vel", "u", "h", "rho", "mass", "acc"]:
        np.testing.assert_array_equal(getattr(again, name), getattr(sim, name), err_msg=name)


def test_missing_checkpoint_is_an_io_error(tmp_path):
    with pytest.raises(simd_sph.Error) as info:
        simd_sph.Simulation.load_checkpoint(tmp_path / "nothing.ckpt")
    assert info.value.kind == "io"


def test_write_snapshot_csv(tmp_path):
    sim = problems.sod(n=100)
    sim.step()
    path = tmp_path / "snap.csv"
    sim.write_snapshot(path)
    lines = path.read_text().splitlines()
    assert len(lines) >= len(sim)
    sim.write_snapshot(tmp_path / "snap.vtk")
    assert (tmp_path / "snap.vtk").stat().st_size > 0
    with pytest.raises(simd_sph.Error, match="extension"):
        sim.write_snapshot(tmp_path / "snap.xyz")


def test_precision_f32_and_repr():
    sim = problems.sedov(n=16, precision="f32")
    assert sim.precision == "f32"
    sim.step()
    assert sim.rho.dtype == np.float64
    assert "dim=2" in repr(sim)
    assert "Simulation" in simd_sph.Simulation.__doc__
