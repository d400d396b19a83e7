"""simd-sph from Python: smoothed particle hydrodynamics on SIMD lanes.

A thin layer over the library's embedding facade (the crate
``simd-sph-embed``, shared with the C ABI): the physics, the options and
their checks, the particle order and the file formats are the library's;
this package converts numpy arrays, checks their shapes, turns keyword
options into the library's option text and releases the GIL while the
library steps.

    >>> import numpy as np, simd_sph
    >>> sim = simd_sph.problems.sedov(n=64)            # 2D Sedov blast, f64
    >>> sim.run_until(0.05)
    True
    >>> sim.rho.shape
    (4096,)

Fields are numpy arrays in the caller's order (particle ``i`` of the arrays
given to :class:`Simulation`, or the problem's own order), whatever order the
library keeps them in internally (it sorts them by Morton code). Reading a
field copies it into a new float64 array; writing one copies it in.
Errors of the library raise :class:`Error`, a ``ValueError``.

``h`` is the kernel's support radius (W = 0 for r >= h), as in the rest of
simd-sph.
"""

from __future__ import annotations

import math
import numbers
import os
from typing import Any, Callable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import Error

__all__ = ["Error", "Simulation", "problems", "FIELDS", "VECTOR_FIELDS", "WRITABLE_FIELDS"]
__version__ = _native.__version__

#: Every field :class:`Simulation` can read, as named by the library.
FIELDS: Tuple[str, ...] = tuple(_native.Sim.field_names())
#: The fields with one value per axis, (N, dim) also in 1D; the others are (N,).
VECTOR_FIELDS: Tuple[str, ...] = ("pos", "vel", "acc", "ext_acc")
#: The fields that can be written between steps.
WRITABLE_FIELDS: Tuple[str, ...] = ("pos", "vel", "mass", "u", "h", "ext_acc")

# Snapshot formats by file extension, for write_snapshot(path) without format.
_SNAPSHOT_FORMATS = {".csv": "csv", ".vtu": "vtk", ".vtk": "vtk", ".h5": "hdf5", ".hdf5": "hdf5"}


def _argument_error(message: str) -> Error:
    err = Error(message)
    err.kind = "argument"
    return err


def _option_text(name: str, value: Any) -> str:
    """A keyword option's value as the library's option text (as on the
    command line): bools become on/off, None becomes off, numbers their
    shortest round-tripping decimal form, strings stay as they are."""
    if isinstance(value, (bool, np.bool_)):
        return "on" if value else "off"
    if value is None:
        return "off"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, str):
        return value
    raise TypeError(
        f"option {name}={value!r}: expected a number, a bool, a string or None, "
        f"not {type(value).__name__}"
    )


def _options(config: Mapping[str, Any]) -> list:
    return [(name, _option_text(name, value)) for name, value in config.items()]


def _float_array(name: str, value: Any) -> np.ndarray:
    """`value` as a C-contiguous float64 array (a copy only when needed);
    TypeError for data that is not real numbers."""
    array = np.asarray(value)
    if array.dtype.kind not in "fiub":
        raise TypeError(
            f"{name} must hold real numbers, not {array.dtype} "
            f"(array of shape {array.shape})"
        )
    return np.ascontiguousarray(array, dtype=np.float64)


def _vectors(name: str, value: Any, n: Optional[int], dim: int) -> np.ndarray:
    """An (n, dim) array, or (n,) in 1D, flattened row-major."""
    array = _float_array(name, value)
    if dim == 1 and array.ndim == 1:
        array = array.reshape(-1, 1)
    if array.ndim != 2 or array.shape[1] != dim or (n is not None and array.shape[0] != n):
        want = f"({'N' if n is None else n}, {dim})"
        raise _argument_error(
            f"{name} must have shape {want}{' or (N,)' if dim == 1 else ''}, "
            f"got {array.shape}"
        )
    return array.reshape(-1)


def _scalars(name: str, value: Any, n: int) -> np.ndarray:
    array = _float_array(name, value)
    if array.shape != (n,):
        raise _argument_error(f"{name} must have shape ({n},), got {array.shape}")
    return array


def _box(box: Any, dim: int) -> Tuple[Optional[list], Optional[list]]:
    """None: open; L: the periodic [0, L)^dim; (lo, hi): dim values each."""
    if box is None:
        return None, None
    if isinstance(box, numbers.Real):
        return [0.0] * dim, [float(box)] * dim
    try:
        lo, hi = box
        lo = [float(x) for x in np.atleast_1d(np.asarray(lo, dtype=np.float64))]
        hi = [float(x) for x in np.atleast_1d(np.asarray(hi, dtype=np.float64))]
    except (TypeError, ValueError):
        raise _argument_error(
            f"box must be None, a length L or a pair (lo, hi) of {dim} values each, "
            f"got {box!r}"
        ) from None
    if len(lo) != dim or len(hi) != dim:
        raise _argument_error(
            f"box (lo, hi) must have {dim} values each (dim {dim}), "
            f"got {len(lo)} and {len(hi)}"
        )
    return lo, hi


def _field(name: str, doc: str, writable: bool = False) -> property:
    def get(self: "Simulation") -> np.ndarray:
        return self.read_field(name)

    if not writable:
        return property(get, doc=doc)

    def put(self: "Simulation", value: Any) -> None:
        self.write_field(name, value)

    return property(get, put, doc=doc)


def _state(name: str, doc: str) -> property:
    """A read-only property passed through from the native simulation."""
    return property(lambda self: getattr(self._sim, name), doc=doc)


class Simulation:
    """An SPH simulation of the library, in 1, 2 or 3 dimensions, in f32 or f64.

    Simulation(pos, vel, mass, u, h=None, box=None, precision="f64", **config)

    Parameters
    ----------
    pos, vel : array_like, shape (N, dim)
        Positions and velocities; ``dim`` is ``pos.shape[1]`` (in 1D also
        shape (N,)). Any real dtype; converted to float64.
    mass, u : array_like, shape (N,)
        Masses and specific internal energies.
    h : array_like, shape (N,), optional
        Kernel support radii; None estimates them from the neighbour target
        and iterates them with the density (summation density).
    box : None, float or (lo, hi)
        None: open boundaries. A float L: the periodic box [0, L)^dim. A pair
        (lo, hi) of dim values each: the periodic box [lo, hi).
    precision : "f64" or "f32"
        The arithmetic of the computation. The default here is f64 (the
        command line's is f32, which gives the same shock radii at twice the
        SIMD lanes): from Python, arrays are float64 and f64 keeps them
        exact, and momentum is conserved to 1e-16 rather than 1e-8.
    **config
        The library's options, named as on the command line with
        underscores for hyphens: ``gamma``, ``alpha``, ``neighbours``,
        ``beta``, ``cfl``, ``threads``, ``timestep`` ("global" or "bins"),
        ``max_step_ratio`` (a number or None for off), ``eos`` ("ideal" or
        "isothermal:C"), ``kernel`` ("cubic", "wendland-c2",
        "wendland-c4"), ``scheme`` ("recommended" or "seed"), ``viscosity``
        ("m92", "m97"), ``balsara`` (bool), ``alpha_min`` (a number or None),
        ``alpha_source`` ("mm97", "cd10"), ``grad_h`` (bool),
        ``conduction``, ``dt`` (a fixed step), ``simd`` (bool),
        ``h_tolerance``. Values may be numbers, bools, strings or None
        (``Simulation.option_names()`` lists them all).

    Raises
    ------
    Error
        The shapes do not fit, or the library refused the particles (its
        message names the particle and the field) or an option.

    Fields (numpy arrays in the caller's order, copied on each access):
    ``pos``, ``vel``, ``acc``, ``ext_acc`` (N, dim); ``mass``, ``u``, ``h``,
    ``rho``, ``p``, ``cs``, ``du_dt``, ``v_sig``, ``alpha``, ``omega`` (N,).
    ``pos``, ``vel``, ``mass``, ``u``, ``h`` and ``ext_acc`` can be assigned
    between steps (the whole array, same shape).

    Stepping (``step``, ``run_until``) releases the GIL: other Python threads
    run meanwhile. One Simulation must not be used from two threads at once
    (the second gets a RuntimeError, "already borrowed").
    """

    _sim: "_native.Sim"

    def __init__(
        self,
        pos: Any,
        vel: Any,
        mass: Any,
        u: Any,
        h: Any = None,
        box: Any = None,
        precision: str = "f64",
        **config: Any,
    ) -> None:
        pos_array = _float_array("pos", pos)
        if pos_array.ndim == 1:
            dim = 1
        elif pos_array.ndim == 2:
            dim = pos_array.shape[1]
        else:
            raise _argument_error(f"pos must have shape (N, dim), got {pos_array.shape}")
        n = pos_array.shape[0]
        flat_pos = _vectors("pos", pos_array, n, dim)
        flat_vel = _vectors("vel", vel, n, dim)
        mass_array = _scalars("mass", mass, n)
        u_array = _scalars("u", u, n)
        h_array = None if h is None else _scalars("h", h, n)
        lo, hi = _box(box, dim)
        self._sim = _native.Sim.from_arrays(
            dim,
            precision,
            flat_pos,
            flat_vel,
            mass_array,
            u_array,
            h_array,
            lo,
            hi,
            _options(config),
        )

    @classmethod
    def _wrap(cls, native: "_native.Sim") -> "Simulation":
        sim = cls.__new__(cls)
        sim._sim = native
        return sim

    # -- checkpoints and snapshots ---------------------------------------

    @classmethod
    def load_checkpoint(cls, path: Union[str, os.PathLike]) -> "Simulation":
        """A simulation restored from a checkpoint written by
        :meth:`save_checkpoint` (or ``simd-sph run``); dimension, precision
        and options come from the file. Stepping it gives bit for bit what
        the saved simulation would have given."""
        return cls._wrap(_native.Sim.load_checkpoint(os.fspath(path)))

    def save_checkpoint(self, path: Union[str, os.PathLike]) -> None:
        """Writes the exact state (every particle, the time, the options) to
        ``path``, for :meth:`load_checkpoint`."""
        self._sim.save_checkpoint(os.fspath(path))

    def write_snapshot(self, path: Union[str, os.PathLike], format: Optional[str] = None) -> None:
        """Writes a snapshot of the particles, as ``simd-sph run --out``
        does. ``format``: "csv", "vtk" or "hdf5" (only in a build with the
        library's HDF5 support); None takes it from the extension (.csv,
        .vtk, .h5/.hdf5)."""
        path = os.fspath(path)
        if format is None:
            ext = os.path.splitext(path)[1].lower()
            if ext not in _SNAPSHOT_FORMATS:
                raise _argument_error(
                    f"write_snapshot({path!r}): cannot tell the format from the extension "
                    f"{ext!r}; pass format='csv', 'vtk' or 'hdf5'"
                )
            format = _SNAPSHOT_FORMATS[ext]
        self._sim.write_snapshot(path, format)

    # -- stepping ---------------------------------------------------------

    def step(self) -> None:
        """Advances by one step (with ``timestep="bins"``: one sub-step, in
        which only the active particles are updated). The GIL is released
        meanwhile. On an Error the state is the one before the step."""
        self._sim.step()

    def run_until(
        self,
        t: float,
        every: Optional[float] = None,
        callback: Optional[Callable[["Simulation"], Optional[bool]]] = None,
    ) -> bool:
        """Steps until time ``t``, where every particle is synchronised.

        With ``every``, the run stops at ``time + every``, ``time + 2 every``,
        ... (particles synchronised there too) and calls ``callback(self)``
        at each stop and at ``t``; without it, ``callback`` is called once at
        ``t``. A callback returning False ends the run early (anything else,
        None included, goes on). Returns True when ``t`` was reached, False
        when a callback stopped the run. The GIL is released while stepping.
        """
        t = float(t)
        if every is not None:
            every = float(every)
            if not (every > 0.0 and math.isfinite(every)):
                raise _argument_error(f"every must be a positive finite time, got {every!r}")
        start = self._sim.time
        k = 1
        while True:
            stop = t if every is None else min(t, start + k * every)
            self._sim.run_until(stop)
            if callback is not None and callback(self) is False:
                return stop >= t
            if stop >= t:
                return True
            k += 1

    # -- fields -----------------------------------------------------------

    def read_field(self, name: str) -> np.ndarray:
        """A field by the library's name (see ``FIELDS``) as a new float64
        array in the caller's order: shape (N, dim) for the vector fields
        (``VECTOR_FIELDS``, also in 1D), else (N,)."""
        flat = self._sim.read(name)
        width = self._sim.field_width(name)
        if width > 1 or name in VECTOR_FIELDS:
            return flat.reshape(len(self), width)
        return flat

    def write_field(self, name: str, value: Any) -> None:
        """Writes a whole field (``WRITABLE_FIELDS``) between steps; value of
        shape (N,) or (N, dim) as the field reads. Takes effect from the next
        step; ``ext_acc`` stays until written again."""
        n = len(self)
        width = self._sim.field_width(name)
        if width == 1 and name not in VECTOR_FIELDS:
            data = _scalars(name, value, n)
        else:
            data = _vectors(name, value, n, self.dim)
        self._sim.write(name, data)

    pos = _field("pos", "Positions, (N, dim); writable.", writable=True)
    vel = _field("vel", "Velocities, (N, dim); writable.", writable=True)
    acc = _field("acc", "Accelerations of the last force computation, (N, dim).")
    ext_acc = _field(
        "ext_acc",
        "External acceleration added to the SPH one at every force computation, "
        "(N, dim); writable, stays until written again (zero at the start).",
        writable=True,
    )
    mass = _field("mass", "Masses, (N,); writable.", writable=True)
    u = _field("u", "Specific internal energies, (N,); writable.", writable=True)
    h = _field("h", "Kernel support radii, (N,); writable.", writable=True)
    rho = _field("rho", "Densities, (N,).")
    p = _field("p", "Pressures, (N,).")
    cs = _field("cs", "Sound speeds, (N,).")
    du_dt = _field("du_dt", "Rates of change of u, (N,).")
    v_sig = _field("v_sig", "Maximum signal velocities over the neighbours, (N,).")
    alpha = _field("alpha", "Viscosity parameters, (N,) (constant unless alpha_min is set).")
    omega = _field("omega", "Grad-h correction factors Omega, (N,).")

    # -- state ------------------------------------------------------------

    dim = _state("dim", "The dimension, 1, 2 or 3.")
    precision = _state("precision", 'The arithmetic, "f32" or "f64".')
    time = _state("time", "The simulated time.")
    steps = _state("steps", "Steps (with time bins: sub-steps) taken so far.")
    updates = _state("updates", "Particle updates so far (steps times active particles).")

    @property
    def end_time(self) -> Optional[float]:
        """A named problem's customary end time (None for arrays)."""
        return self._sim.problem_end_time()

    def __len__(self) -> int:
        return len(self._sim)

    def __repr__(self) -> str:
        return (
            f"<simd_sph.Simulation dim={self.dim} n={len(self)} precision={self.precision!r} "
            f"time={self.time:g} steps={self.steps}>"
        )

    def diagnostics(self) -> dict:
        """Conserved quantities and counters: ``time``, ``dt`` (the last
        step), ``steps``, ``updates``, ``mass``, ``momentum`` (dim values),
        ``momentum_scale`` (sum m|v|, the yardstick of the momentum error),
        ``kinetic``, ``thermal`` and ``total`` energy."""
        return self._sim.diagnostics()

    def interpolate(self, field: str, points: Any) -> np.ndarray:
        """The SPH interpolation sum_b m_b/rho_b A_b W(|x - r_b|, h_b) of a
        scalar field (e.g. "rho", "u", "p") at ``points`` of shape (M, dim)
        (or (M,) in 1D); returns M values."""
        data = _vectors("points", points, None, self.dim)
        return self._sim.interpolate(field, data)

    # -- options ----------------------------------------------------------

    def set_option(self, name: str, value: Any) -> None:
        """Changes an option between steps (e.g. ``cfl``, ``threads``,
        ``alpha``); takes effect from the next step."""
        self._sim.set_option(name, _option_text(name, value))

    def option(self, name: str) -> str:
        """An option's current value, as the library's text."""
        return self._sim.option(name)

    @staticmethod
    def option_names() -> Sequence[str]:
        """The names of the options (keywords of Simulation and the problems)."""
        return tuple(_native.Sim.option_names())


from . import problems  # noqa: E402  (problems uses Simulation)
