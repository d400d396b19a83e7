#!/usr/bin/env python3
"""Open a simd-sph HDF5 snapshot with swiftsimio, as a SWIFT user would.

Usage: python3 check_swiftsimio.py SNAPSHOT.hdf5 [options]

  --csv FILE        the CSV snapshot of the same state: masses, densities
                    and smoothing lengths must match it particle by
                    particle, matched by id
  --ring R          2D: the exact shock radius of a Sedov blast centred
                    in the box; the radius of the peak of swiftsimio's
                    projected mass map must lie within 5% of it
  --render FILE     the grid CSV of `simd-sph render --grid-out` (field
                    rho; 2D, or 3D with --project) of the same snapshot:
                    compared pixel by pixel with swiftsimio's projection
                    where both have particles
  --res N           pixels per side of swiftsimio's maps (default 128;
                    with --render, that of the grid)

Always: `swiftsimio.load` without warnings; ids, coordinates inside
[0, BoxSize), the units of every gas dataset; `project_gas` holds the total
mass to 2%; in 3D `slice_gas` is finite and its density integrates to the
mass to 10% (one slice through a smooth box). Prints the figures, then
OK or FAIL lines; exits 1 on any failure, 2 when swiftsimio, h5py or numpy
cannot be imported, 3 on wrong usage.
"""

import argparse
import sys
import warnings

try:
    import numpy as np
    import swiftsimio as sw
    import unyt
    from swiftsimio.visualisation.projection import project_gas
    from swiftsimio.visualisation.slice import slice_gas
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"check_swiftsimio.py needs swiftsimio (with h5py, numpy): {e}")
    sys.exit(2)

# Unit exponents (M, L, t) of each dataset in a D-dimensional run, as the
# file must state them: density is mass per D-volume.
def expected_units(dim):
    return {
        "coordinates": (0, 1, 0),
        "velocities": (0, 1, -1),
        "masses": (1, 0, 0),
        "smoothing_lengths": (0, 1, 0),
        "internal_energies": (0, 2, -2),
        "densities": (1, -dim, 0),
        "pressures": (1, 2 - dim, -2),
        "particle_ids": (0, 0, 0),
    }


class Checks:
    def __init__(self):
        self.failures = []

    def check(self, ok, what):
        print(f"{'OK' if ok else 'FAIL'} {what}")
        if not ok:
            self.failures.append(what)


def read_csv(path):
    """Our CSV snapshot as a dict of columns (the `# simd-sph` line skipped)."""
    with open(path) as f:
        lines = [line for line in f if not line.startswith("#")]
    names = lines[0].strip().split(",")
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return {name: data[:, k] for k, name in enumerate(names)}


def load_quietly(path, c):
    """swiftsimio.load and every gas field read, warnings collected."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = sw.load(path)
        gas = data.gas
        fields = {}
        for name in expected_units(3):
            fields[name] = getattr(gas, name)
    relevant = [w for w in caught if "swiftsimio" in (w.filename or "")
                or "unyt" in (w.filename or "")]
    for w in relevant:
        print(f"  warning: {w.category.__name__}: {w.message}")
    c.check(not relevant, f"swiftsimio.load without warnings ({len(relevant)})")
    return data, fields


def unit_exponents(arr):
    """(M, L, t) exponents of a unyt array's dimensions."""
    dims = arr.units.dimensions
    powers = dims.as_powers_dict()
    m = float(powers.get(unyt.dimensions.mass, 0))
    l = float(powers.get(unyt.dimensions.length, 0))
    t = float(powers.get(unyt.dimensions.time, 0))
    return (m, l, t)


def map_pixel_area(data, res):
    box = data.metadata.boxsize.to_value(data.metadata.units.length)
    side = max(box[0], box[1])
    return (side / res) ** 2, box


def main(argv):
    ap = argparse.ArgumentParser(add_help=True)
    ap.add_argument("snapshot")
    ap.add_argument("--csv")
    ap.add_argument("--ring", type=float)
    ap.add_argument("--render")
    ap.add_argument("--res", type=int, default=128)
    try:
        args = ap.parse_args(argv[1:])
    except SystemExit:
        return 3
    c = Checks()
    print(f"swiftsimio {sw.__version__} on {args.snapshot}")
    data, f = load_quietly(args.snapshot, c)
    md = data.metadata
    dim = int(md.dimension)
    n = int(md.n_gas)
    length = md.units.length
    box = md.boxsize.to_value(length)
    print(f"  {dim}D, {n} gas particles, t = {float(md.time.value):g}, "
          f"box {box}, units L = {md.units.length}, M = {md.units.mass}, "
          f"t = {md.units.time}")
    c.check(md.cosmology is None, "a non-cosmological run (no astropy cosmology)")
    c.check(all(len(v) == n for v in f.values()), "every gas dataset has n_gas rows")

    for name, want in expected_units(dim).items():
        got = unit_exponents(f[name])
        c.check(got == tuple(float(x) for x in want),
                f"units of gas.{name}: (M, L, t) exponents {got}, expected {want}")

    x = f["coordinates"].to_value(length)
    inside = all(np.all((x[:, k] >= 0.0) & (x[:, k] < box[k])) for k in range(dim))
    c.check(inside, "coordinates in [0, BoxSize)")
    c.check(np.all(x[:, dim:] == 0.0), "coordinates beyond the dimension are 0")
    ids = f["particle_ids"].value
    c.check(len(np.unique(ids)) == n, "particle ids unique")

    masses = f["masses"].to_value(md.units.mass)
    hsml = f["smoothing_lengths"].to_value(length)
    total_mass = masses.sum()

    if args.csv:
        csv = read_csv(args.csv)
        order = np.argsort(ids)
        corder = np.argsort(csv["id"])
        same_ids = np.array_equal(ids[order], csv["id"][corder].astype(np.uint64))
        c.check(same_ids, f"ids match {args.csv}")
        if same_ids:
            # Our CSV writes h as the support radius, the file SWIFT's h:
            # their ratio is the file's kernel gamma.
            gamma_k = float(np.asarray(md.hydro_scheme["Kernel gamma"])[0])
            for name, ours, factor in [
                ("masses", "m", 1.0),
                ("densities", "rho", 1.0),
                ("smoothing_lengths", "h", 1.0 / gamma_k),
            ]:
                a = f[name].value[order]
                b = csv[ours][corder] * factor
                err = np.max(np.abs(a - b) / np.abs(b))
                c.check(err < 1e-6, f"{name} match the CSV's {ours} by id "
                        f"(max relative difference {err:.1e})")
            shift = np.asarray(md.header.get("Shift", np.zeros(3)))[:dim]
            shifted = max(
                np.max(np.abs(x[order, k] - shift[k] - csv["xyz"[k]][corder]))
                for k in range(dim)
            )
            c.check(shifted < 1e-9 * max(box[:dim].max(), 1.0),
                    f"coordinates - Header/Shift {shift} match the CSV "
                    f"(max difference {shifted:.1e})")

    if dim == 1:
        # swiftsimio maps and slices are 2D/3D; a 1D snapshot must load.
        print(f"  1D: total mass {total_mass:.6g}, mean h {hsml.mean():.4g}")
    else:
        res = args.res
        img = project_gas(data, resolution=res, project="masses", parallel=False)
        img_v = img.to_value(md.units.mass / length ** 2)
        area, _ = map_pixel_area(data, res)
        c.check(bool(np.all(np.isfinite(img_v))), "project_gas map finite")
        held = img_v.sum() * area / total_mass
        c.check(abs(held - 1.0) < 0.02,
                f"project_gas mass map holds the total mass: {100 * held:.2f}%")

        if args.ring is not None and dim == 2:
            # The map's pixel centres; the blast sits at the box centre.
            side = max(box[0], box[1])
            centres = (np.arange(res) + 0.5) * side / res
            gx, gy = np.meshgrid(centres, centres, indexing="ij")
            r = np.hypot(gx - box[0] / 2, gy - box[1] / 2)
            rmax = 0.45 * min(box[0], box[1])
            bins = np.linspace(0.0, rmax, int(res * 0.45) + 1)
            which = np.digitize(r.ravel(), bins) - 1
            ok = (which >= 0) & (which < len(bins) - 1)
            sums = np.bincount(which[ok], img_v.ravel()[ok], len(bins) - 1)
            counts = np.bincount(which[ok], None, len(bins) - 1)
            profile = sums / np.maximum(counts, 1)
            mid = 0.5 * (bins[1:] + bins[:-1])
            peak = mid[np.argmax(profile)]
            err = (peak - args.ring) / args.ring
            c.check(abs(err) < 0.05,
                    f"shock ring of the mass map at r = {peak:.4f}, exact "
                    f"{args.ring:.4f}: {100 * err:+.1f}%")

        if dim == 3:
            z = 0.5 * box[2] * length
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sl = slice_gas(data, z_slice=z, resolution=res, project="masses",
                               parallel=False)
            sl_v = sl.to_value(md.units.mass / length ** 3)
            c.check(bool(np.all(np.isfinite(sl_v))), "slice_gas map finite")
            # One slice of a box that is smooth along z: its mean density
            # times the volume is the mass, within the variation along z.
            slice_mass = sl_v.mean() * box[0] * box[1] * box[2]
            c.check(abs(slice_mass / total_mass - 1.0) < 0.10,
                    f"slice_gas density times the volume: "
                    f"{100 * slice_mass / total_mass:.1f}% of the mass")

        if args.render:
            grid = read_csv(args.render)
            field = [k for k in grid if k not in ("x", "y")][0]
            ours = grid[field]
            gxs, gys = np.unique(grid["x"]), np.unique(grid["y"])
            if len(gxs) != res or len(gys) != res:
                c.check(False, f"render grid {len(gxs)} x {len(gys)} != --res {res}")
            else:
                # Our map in the file's frame: pixel index from the shifted
                # cell centre.
                shift = np.asarray(md.header.get("Shift", np.zeros(3)))
                side = max(box[0], box[1])
                i = np.floor(np.mod(grid["x"] + shift[0], box[0]) / side * res)
                j = np.floor(np.mod(grid["y"] + shift[1], box[1]) / side * res)
                theirs = img_v[i.astype(int), j.astype(int)]
                # Where both have particles: both maps above 1% of the peak.
                both = (ours > 0.01 * ours.max()) & (theirs > 0.01 * theirs.max())
                rel = np.abs(ours[both] - theirs[both]) / ours[both]
                l1 = np.abs(ours[both] - theirs[both]).sum() / ours[both].sum()
                print(f"  render vs swiftsimio on {both.sum()} of {ours.size} pixels: "
                      f"median {100 * np.median(rel):.2f}%, 90th percentile "
                      f"{100 * np.percentile(rel, 90):.2f}%, max {100 * rel.max():.1f}%, "
                      f"L1 {100 * l1:.2f}%")
                c.check(both.sum() > 0.5 * ours.size, "both maps cover the box")
                c.check(np.median(rel) < 0.03 and l1 < 0.05,
                        "render and swiftsimio's projection agree to a few percent "
                        "(median < 3%, L1 < 5%)")

    if c.failures:
        print(f"FAIL {args.snapshot}: {len(c.failures)} check(s) failed")
        return 1
    print(f"OK {args.snapshot}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
