#!/usr/bin/env python3
"""Check a simd-sph HDF5 snapshot with h5py, independently of the Rust code.

Usage: python3 formats/tests/check_hdf5.py FILE [FILE ...]

Verifies the SWIFT layout that formats/src/hdf5.rs promises: groups,
datasets, shapes (SWIFT's one-element arrays), dtypes, header, unit and
kernel attributes, and the values' basic rules. Prints one line per problem and exits 1 if there is any
(2 if h5py/numpy are missing, 3 on wrong usage), 0 otherwise.
"""

import sys

try:
    import h5py
    import numpy as np
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"check_hdf5.py needs h5py and numpy: {e}")
    sys.exit(2)

# SWIFT's kernel_gamma (support radius / h) by kernel name and dimension.
SWIFT_KERNEL_GAMMA = {
    "Cubic spline (M4)": {1: 1.732051, 2: 1.778002, 3: 1.825742},
    "Wendland C2": {1: 1.620185, 2: 1.897367, 3: 1.936492},
    "Wendland C4": {1: 1.936492, 2: 2.171239, 3: 2.207940},
}
UNIT_ATTRS = [
    "Unit mass in cgs (U_M)",
    "Unit length in cgs (U_L)",
    "Unit time in cgs (U_t)",
    "Unit current in cgs (U_I)",
    "Unit temperature in cgs (U_T)",
]
# SWIFT's per-dataset unit attributes (all one-element arrays).
DATASET_ATTRS = [
    "U_M exponent",
    "U_L exponent",
    "U_t exponent",
    "U_I exponent",
    "U_T exponent",
    "a-scale exponent",
    "h-scale exponent",
    "Conversion factor to CGS (not including cosmological corrections)",
    "Conversion factor to physical CGS (including cosmological corrections)",
]
TYPES = 7  # SWIFT's particle types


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
        for group in ["Header", "PartType0", "HydroScheme", "Units",
                      "InternalCodeUnits", "Cosmology", "Code", "Policy"]:
            if group not in f:
                fail(f"missing group {group}")
        if problems:
            return problems
        h, gas, hydro = f["Header"], f["PartType0"], f["HydroScheme"]

        # SWIFT writes every number as a one-element (or per-type) array.
        box = attr(h, "BoxSize", "f", (3,))
        attr(h, "Time", "f", (1,))
        shift = attr(h, "Shift", "f", (3,))
        this_file = attr(h, "NumPart_ThisFile", "iu", (TYPES,))
        total = attr(h, "NumPart_Total", "iu", (TYPES,))
        high = attr(h, "NumPart_Total_HighWord", "iu", (TYPES,))
        mass_table = attr(h, "MassTable", "f", (TYPES,))
        nfiles = attr(h, "NumFilesPerSnapshot", "iu", (1,))
        dim_attr = attr(h, "Dimension", "iu", (1,))
        entropy = attr(h, "Flag_Entropy_ICs", "iu", (TYPES,))
        attr(h, "Scale-factor", "f", (1,))
        attr(h, "Redshift", "f", (1,))
        if problems:
            return problems
        if text(h.attrs.get("Code", "")) != "simd-sph":
            fail(f"Header/Code = {h.attrs.get('Code')!r}")
        if text(h.attrs.get("OutputType", "")) != "FullVolume":
            fail("Header/OutputType is not FullVolume")

        dim = int(dim_attr[0])
        if dim not in (1, 2, 3):
            fail(f"Header/Dimension = {dim}")
            return problems
        n = int(total[0]) + (int(high[0]) << 32)
        if int(this_file[0]) != n:
            fail(f"NumPart_ThisFile[0] = {this_file[0]}, NumPart_Total says {n}")
        if np.any(this_file[1:] != 0) or np.any(total[1:] != 0):
            fail("particle types other than gas present")
        if int(nfiles[0]) != 1:
            fail(f"NumFilesPerSnapshot = {nfiles}")
        if np.any(entropy != 0):
            fail("Flag_Entropy_ICs set: InternalEnergies must be energy")
        if np.any(mass_table != 0.0):
            fail(f"MassTable = {mass_table}: per-particle Masses expected")
        if np.any(box <= 0.0):
            fail(f"BoxSize = {box}: every entry > 0 (SWIFT's tools wrap by it)")
        if np.any(shift[dim:] != 0.0):
            fail(f"Shift = {shift}: 0 beyond Dimension")

        for group in ["Units", "InternalCodeUnits"]:
            for name in UNIT_ATTRS:
                v = attr(f[group], name, "f", (1,))
                if v is not None and not float(v[0]) > 0.0:
                    fail(f"{group}/{name} = {v}")
            extra = set(f[group].attrs) - set(UNIT_ATTRS)
            if extra:
                fail(f"{group}: attributes swiftsimio does not know: {sorted(extra)}")
        cosmo = attr(f["Cosmology"], "Cosmological run", "iu", (1,))
        if cosmo is not None and int(cosmo[0]) != 0:
            fail("Cosmology/Cosmological run is not 0")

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
            for a in DATASET_ATTRS:
                if a not in d.attrs or np.asarray(d.attrs[a]).shape != (1,):
                    fail(f"PartType0/{name}: no one-element attribute {a!r}")
            return v

        coords = dataset("Coordinates", "<f8", (n, 3))
        vel = dataset("Velocities", "<f8", (n, 3))
        masses = dataset("Masses", "<f8", (n,))
        u = dataset("InternalEnergies", "<f8", (n,))
        ids = dataset("ParticleIDs", "<u8", (n,))
        hsml = dataset("SmoothingLengths", "<f8", (n,), required=False)
        rho = dataset("Densities", "<f8", (n,), required=False)
        dataset("Pressures", "<f8", (n,), required=False)

        for name, v in [("Coordinates", coords), ("Velocities", vel)]:
            if v is not None and v.shape == (n, 3) and np.any(v[:, dim:] != 0.0):
                fail(f"PartType0/{name}: nonzero components beyond Dimension {dim}")
        if coords is not None and coords.shape == (n, 3):
            if np.any(coords[:, :dim] < 0.0) or np.any(coords[:, :dim] >= box[:dim]):
                fail("PartType0/Coordinates: not in [0, BoxSize)")
        if masses is not None and np.any(masses <= 0.0):
            fail("PartType0/Masses: values <= 0")
        if u is not None and np.any(u < 0.0):
            fail("PartType0/InternalEnergies: values < 0")
        if hsml is not None and np.any(hsml <= 0.0):
            fail("PartType0/SmoothingLengths: values <= 0")
        if rho is not None and np.any(rho <= 0.0):
            fail("PartType0/Densities: values <= 0")
        if ids is not None and len(np.unique(ids)) != len(ids):
            fail("PartType0/ParticleIDs: not unique")
        if hsml is not None:
            conv = text(gas["SmoothingLengths"].attrs.get("Convention", ""))
            if not conv.startswith("SWIFT h"):
                fail(f"PartType0/SmoothingLengths Convention = {conv!r}")

        kernel = text(hydro.attrs.get("Kernel function", ""))
        if kernel not in SWIFT_KERNEL_GAMMA:
            fail(f"HydroScheme/Kernel function = {kernel!r}")
        kg = attr(hydro, "Kernel gamma", "f", (1,))
        if kg is not None and kernel in SWIFT_KERNEL_GAMMA:
            want = SWIFT_KERNEL_GAMMA[kernel][dim]
            if float(kg[0]) != want:
                fail(f"HydroScheme/Kernel gamma {kg} != {want} for {kernel} in {dim}D")
        support = text(hydro.attrs.get("Kernel support", ""))
        if "support radius" not in support or "Kernel gamma" not in support:
            fail("HydroScheme/Kernel support does not state the convention")
        gamma = attr(hydro, "Adiabatic index", "f", (1,))
        if gamma is not None and not float(gamma[0]) > 0.0:
            fail(f"HydroScheme/Adiabatic index = {gamma}")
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
