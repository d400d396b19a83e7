"""Shared set-up of the simd_sph tests: small seeded initial conditions."""

import numpy as np
import pytest


def lattice(n, dim, lo=0.0, hi=1.0):
    """Cell centres of an n^dim square lattice in [lo, hi)^dim, row-major."""
    axis = lo + (np.arange(n) + 0.5) * (hi - lo) / n
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def periodic_box(n=16, dim=2, seed=1, speed=0.05, jitter=0.05):
    """A jittered unit periodic box of density 1 and pressure ~ 1 (gamma
    5/3), random velocities of about `speed`: (pos, vel, mass, u)."""
    rng = np.random.default_rng(seed)
    pos = lattice(n, dim) + rng.uniform(-jitter, jitter, (n**dim, dim)) / n
    pos %= 1.0
    vel = rng.normal(0.0, speed, (n**dim, dim))
    mass = np.full(n**dim, 1.0 / n**dim)
    u = np.full(n**dim, 1.5)
    return pos, vel, mass, u


@pytest.fixture
def box2d():
    return periodic_box()
