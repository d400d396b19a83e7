"""The named problems of ``simd-sph run``, set up by the library.

Each function returns a :class:`simd_sph.Simulation` whose particles the
library laid out (their order is the library's; fields read back in that
same order throughout the run). ``n`` is the number of particles per side
(for sod, along x in the left state); None takes the command line's default.
Keyword options are those of :class:`simd_sph.Simulation` plus the
problem-only ones: ``lattice`` ("square", "hex", "glass"), ``energy``
(Sedov), ``seed`` and ``jitter`` (the uniform box). ``sim.end_time`` is the
problem's customary end time.

    >>> from simd_sph import problems
    >>> sim = problems.sedov(n=64, dim=2)
    >>> sim.run_until(sim.end_time)
    True
"""

from __future__ import annotations

from typing import Any, Optional

from . import Simulation, _native, _options

__all__ = ["problem", "sod", "sedov", "kh", "gresho", "noh", "uniform"]


def problem(
    name: str,
    n: Optional[int] = None,
    dim: int = 2,
    precision: str = "f64",
    **config: Any,
) -> Simulation:
    """The named problem ``name`` (sod, sedov, kh, gresho, noh, uniform)."""
    if n is not None:
        config = {"n": n, **config}
    return Simulation._wrap(_native.Sim.problem(name, dim, precision, _options(config)))


def sod(n: Optional[int] = None, dim: int = 1, precision: str = "f64", **config: Any) -> Simulation:
    """Sod's shock tube (by default 1D): rho, v, P = 1, 0, 1 left and
    0.125, 0, 0.1 right, gamma 1.4."""
    return problem("sod", n, dim, precision, **config)


def sedov(n: Optional[int] = None, dim: int = 2, precision: str = "f64", **config: Any) -> Simulation:
    """The Sedov-Taylor blast: ``energy`` (default 1) at the centre of the
    periodic box [-0.5, 0.5)^dim of density 1, gamma 5/3, a cold background.
    Time bins by default, as on the command line."""
    return problem("sedov", n, dim, precision, **config)


def kh(n: Optional[int] = None, dim: int = 2, precision: str = "f64", **config: Any) -> Simulation:
    """The Kelvin-Helmholtz instability in the periodic unit square (2D)."""
    return problem("kh", n, dim, precision, **config)


def gresho(n: Optional[int] = None, dim: int = 2, precision: str = "f64", **config: Any) -> Simulation:
    """The Gresho-Chan vortex (2D), a steady state that tests for noise."""
    return problem("gresho", n, dim, precision, **config)


def noh(n: Optional[int] = None, dim: int = 2, precision: str = "f64", **config: Any) -> Simulation:
    """Noh's implosion: cold gas streaming to the centre at unit speed."""
    return problem("noh", n, dim, precision, **config)


def uniform(n: Optional[int] = None, dim: int = 2, precision: str = "f64", **config: Any) -> Simulation:
    """A uniform periodic box at rest (``jitter`` and ``seed`` perturb the
    positions), the benchmark problem."""
    return problem("uniform", n, dim, precision, **config)
