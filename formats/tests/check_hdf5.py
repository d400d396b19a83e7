#!/usr/bin/env python3
"""Check a simd-sph HDF5 snapshot with h5py, independently of the Rust code.

Usage: python3 formats/tests/check_hdf5.py FILE [FILE ...]

Verifies the SWIFT/GADGET layout that formats/src/hdf5.rs promises: groups,
datasets, shapes, dtypes, header and kernel attributes, and the values'
basic rules. Prints one line per problem and exits 1 if there is any
(2 if h5py/numpy are missing, 3 on wrong usage), 0 otherwise.
"""

import sys

try:
    import h5py
    import numpy as np
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"check_hdf5.py needs h5py and numpy: {e}")
    sys.exit(2)

SWIFT_CUBIC_GAMMA = {1: 1.732051, 2: 1.778002, 3: 1.825742}
UNIT_ATTRS = [
    "Unit mass in cgs (U_M)",
    "Unit length in cgs (U_L)",
    "Unit time in cgs (U_t)",
    "Unit current in cgs (U_I)",
    "Unit temperature in cgs (U_T)",
]


def text(value):
    """An attribute as str, whether h5py gives str, bytes or a 1-array."""
    if isinstance(value, np.ndarray) and value.shape == (1,):
        value = value[0]
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


def check(path):
    problems = []

    def fail(msg):
        problems.append(msg)

    def attr(obj, name, kind, shape):
        """Attribute `name` of numpy kind ('f', 'iu') and shape, or None."""
        where = f"{obj.name.strip('/') or '/'}/{name}"
        if name not in obj.attrs:
            fail(f"missing attribute {where}")
            return None
        v = np.asarray(obj.attrs[name])
        if v.dtype.kind not in kind:
            fail(f"{where}: dtype {v.dtype}, expected kind {kind}")
        if v.shape != shape:
            fail(f"{where}: shape {v.shape}, expected {shape}")
        return v

    try:
        f = h5py.File(path, "r")
    except OSError as e:
        fail(f"cannot open: {e}")
        return problems

    with f:
        for group in ["Header", "PartType0", "HydroScheme", "Units"]:
            if group not in f:
                fail(f"missing group {group}")
        if problems:
            return problems
        h, gas, hydro, units = f["Header"], f["PartType0"], f["HydroScheme"], f["Units"]

        box = attr(h, "BoxSize", "f", (3,))
        attr(h, "Time", "f", ())
        this_file = attr(h, "NumPart_ThisFile", "iu", (6,))
        total = attr(h, "NumPart_Total", "iu", (6,))
        high = attr(h, "NumPart_Total_HighWord", "iu", (6,))
        mass_table = attr(h, "MassTable", "f", (6,))
        nfiles = attr(h, "NumFilesPerSnapshot", "iu", ())
        dim_attr = attr(h, "Dimension", "iu", ())
        entropy = attr(h, "Flag_Entropy_ICs", "iu", (6,))
        if problems:
            return problems

        dim = int(dim_attr)
        if dim not in (1, 2, 3):
            fail(f"Header/Dimension = {dim}")
            return problems
        n = int(total[0]) + (int(high[0]) << 32)
        if int(this_file[0]) not in (n, n & 0xFFFFFFFF):
            fail(f"NumPart_ThisFile[0] = {this_file[0]}, NumPart_Total says {n}")
        if np.any(this_file[1:] != 0) or np.any(total[1:] != 0):
            fail("particle types other than gas present")
        if int(nfiles) != 1:
            fail(f"NumFilesPerSnapshot = {nfiles}")
        if np.any(entropy != 0):
            fail("Flag_Entropy_ICs set: InternalEnergy must be energy")
        if np.any(mass_table != 0.0):
            fail(f"MassTable = {mass_table}: per-particle Masses expected")
        if np.any(box[dim:] != 0.0) or np.any(box[:dim] < 0.0):
            fail(f"BoxSize = {box}: lengths >= 0 up to Dimension, 0 beyond")

        def dataset(name, dtype, shape, required=True):
            if name not in gas:
                if required:
                    fail(f"missing dataset PartType0/{name}")
                return None
            d = gas[name]
            if d.dtype != np.dtype(dtype):
                fail(f"PartType0/{name}: dtype {d.dtype}, expected {dtype}")
            if d.shape != shape:
                fail(f"PartType0/{name}: shape {d.shape}, expected {shape}")
            v = d[()]
            if v.dtype.kind == "f" and not np.all(np.isfinite(v)):
                fail(f"PartType0/{name}: non-finite values")
            if "Description" not in d.attrs:
                fail(f"PartType0/{name}: no Description attribute")
            return v

        coords = dataset("Coordinates", "<f8", (n, 3))
        vel = dataset("Velocities", "<f8", (n, 3))
        masses = dataset("Masses", "<f8", (n,))
        u = dataset("InternalEnergy", "<f8", (n,))
        ids = dataset("ParticleIDs", "<u8", (n,))
        hsml = dataset("SmoothingLength", "<f8", (n,), required=False)
        rho = dataset("Density", "<f8", (n,), required=False)
        dataset("Pressure", "<f8", (n,), required=False)

        for name, v in [("Coordinates", coords), ("Velocities", vel)]:
            if v is not None and v.shape == (n, 3) and np.any(v[:, dim:] != 0.0):
                fail(f"PartType0/{name}: nonzero components beyond Dimension {dim}")
        if masses is not None and np.any(masses <= 0.0):
            fail("PartType0/Masses: values <= 0")
        if u is not None and np.any(u < 0.0):
            fail("PartType0/InternalEnergy: values < 0")
        if hsml is not None and np.any(hsml <= 0.0):
            fail("PartType0/SmoothingLength: values <= 0")
        if rho is not None and np.any(rho <= 0.0):
            fail("PartType0/Density: values <= 0")
        if ids is not None and len(np.unique(ids)) != len(ids):
            fail("PartType0/ParticleIDs: not unique")
        if hsml is not None:
            conv = text(gas["SmoothingLength"].attrs.get("Convention", ""))
            if conv != "support radius":
                fail(f"PartType0/SmoothingLength Convention = {conv!r}")

        kernel = text(hydro.attrs.get("Kernel function", ""))
        if not kernel.startswith("Cubic spline"):
            fail(f"HydroScheme/Kernel function = {kernel!r}")
        support = text(hydro.attrs.get("Kernel support", ""))
        if "support radius" not in support or "r >= H" not in support:
            fail("HydroScheme/Kernel support does not state the support-radius convention")
        kg = attr(hydro, "Kernel gamma (SWIFT H/h)", "f", ())
        if kg is not None and float(kg) != SWIFT_CUBIC_GAMMA[dim]:
            fail(f"HydroScheme kernel gamma {kg} != {SWIFT_CUBIC_GAMMA[dim]} for {dim}D")
        gamma = attr(hydro, "Adiabatic index", "f", ())
        if gamma is not None and not float(gamma) > 0.0:
            fail(f"HydroScheme/Adiabatic index = {gamma}")

        for name in UNIT_ATTRS:
            v = attr(units, name, "f", ())
            if v is not None and float(v) != 1.0:
                fail(f"Units/{name} = {v}, expected 1.0")
        if "Note" not in units.attrs:
            fail("Units/Note missing")
    return problems


def main(argv):
    if len(argv) < 2:
        print(__doc__)
        return 3
    bad = 0
    for path in argv[1:]:
        problems = check(path)
        for p in problems:
            print(f"FAIL {path}: {p}")
        if problems:
            bad += 1
        else:
            print(f"OK {path}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
