//! The particle data that every file format reads and writes.
//!
//! Plain data, independent of the library's own buffers, so that the
//! formats can be tested (and used by other tools) without a simulation.
//! Everything is `f64` so that both f32 and f64 runs are held exactly.

use std::fmt;

use simd_sph::KernelKind;

/// One particle set at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Number of spatial dimensions: 1, 2 or 3.
    pub dim: usize,
    pub time: f64,
    pub step: u64,
    /// Periodic box lengths (entries beyond `dim` unused); open axes: 0.0.
    pub box_size: [f64; 3],
    pub periodic: [bool; 3],
    /// Adiabatic index of the ideal-gas equation of state.
    pub gamma: f64,
    pub id: Vec<u64>,
    /// Only the first `dim` components are used; the others are empty.
    pub pos: [Vec<f64>; 3],
    pub vel: [Vec<f64>; 3],
    pub mass: Vec<f64>,
    /// Specific internal energy.
    pub u: Vec<f64>,
    /// Smoothing length = the SUPPORT RADIUS of `kernel` (W = 0 for
    /// r >= h).
    pub h: Option<Vec<f64>>,
    pub rho: Option<Vec<f64>>,
    pub p: Option<Vec<f64>>,
    /// The kernel whose support radius `h` is (HDF5 files name it and
    /// convert h to SWIFT's convention with its kernel_gamma).
    pub kernel: KernelKind,
    /// The units of the numbers (HDF5 files state them).
    pub units: Units,
}

/// SWIFT's `kernel_gamma` = H / h for the cubic spline in 1, 2 and 3 D
/// (SWIFT `src/kernel_hydro.h`, after Dehnen & Aly 2012): SWIFT's
/// smoothing length is our support radius divided by this.
pub const SWIFT_CUBIC_GAMMA: [f64; 3] = [1.732051, 1.778002, 1.825742];

/// The unit system a snapshot's numbers are in, as SWIFT states one: the
/// cgs value of the unit of length, mass and time (current and
/// temperature do not enter the hydrodynamics and are 1). simd-sph itself
/// has no units: the numbers are the caller's, cgs by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Units {
    /// One length unit in cm.
    pub length_cgs: f64,
    /// One mass unit in g.
    pub mass_cgs: f64,
    /// One time unit in s.
    pub time_cgs: f64,
}

impl Default for Units {
    fn default() -> Self {
        Units::CGS
    }
}

impl Units {
    /// Centimetre, gram, second.
    pub const CGS: Units = Units {
        length_cgs: 1.0,
        mass_cgs: 1.0,
        time_cgs: 1.0,
    };
    /// Metre, kilogram, second.
    pub const SI: Units = Units {
        length_cgs: 100.0,
        mass_cgs: 1000.0,
        time_cgs: 1.0,
    };

    /// Every unit finite and positive, else the first that is not.
    pub fn check(&self) -> Result<(), SnapshotError> {
        for (name, value) in [
            ("unit of length", self.length_cgs),
            ("unit of mass", self.mass_cgs),
            ("unit of time", self.time_cgs),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SnapshotError::Header {
                    name,
                    value,
                    rule: POSITIVE,
                });
            }
        }
        Ok(())
    }
}

impl std::str::FromStr for Units {
    type Err = String;

    /// `cgs`, `si`, or `L,M,t`: the cgs values of the units of length,
    /// mass and time (`3.0857e24,1.989e43,3.0857e19` is SWIFT's Mpc,
    /// 1e10 solar masses, and the time that makes the velocity unit 1
    /// km/s).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "cgs" => return Ok(Units::CGS),
            "si" => return Ok(Units::SI),
            _ => {}
        }
        let v: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("units '{s}': {e}; expected cgs, si or L,M,t in cgs"))?;
        let [length_cgs, mass_cgs, time_cgs] = v[..] else {
            return Err(format!(
                "units '{s}': {} numbers, expected 3 (L,M,t in cgs), or cgs, si",
                v.len()
            ));
        };
        let u = Units {
            length_cgs,
            mass_cgs,
            time_cgs,
        };
        u.check().map_err(|e| format!("units '{s}': {e}"))?;
        Ok(u)
    }
}

/// SWIFT's name of a kernel (its `kernel_name` in `src/kernel_hydro.h`,
/// the `HydroScheme/Kernel function` attribute of its snapshots).
pub fn swift_kernel_name(kernel: KernelKind) -> &'static str {
    match kernel {
        KernelKind::CubicSpline => "Cubic spline (M4)",
        KernelKind::WendlandC2 => "Wendland C2",
        KernelKind::WendlandC4 => "Wendland C4",
    }
}

/// The kernel SWIFT calls `name` (case and spacing aside), if simd-sph
/// has it.
pub fn kernel_from_swift_name(name: &str) -> Option<KernelKind> {
    let n = name.trim().to_ascii_lowercase();
    KernelKind::ALL.into_iter().find(|&k| {
        let swift = swift_kernel_name(k).to_ascii_lowercase();
        n == swift || (k == KernelKind::CubicSpline && n.starts_with("cubic spline"))
    })
}

/// SWIFT's `kernel_gamma` = H / h of a kernel in `dim` dimensions: the
/// support radius H over SWIFT's smoothing length h. Dehnen & Aly (2012)
/// define h by the kernel's second moment, h^2 = 4 <r^2> / dim, so gamma
/// = H / (2 sqrt(<r^2> / dim)); the values are SWIFT's
/// (`src/kernel_hydro.h`), except Wendland C4 in 1D, which SWIFT does not
/// define: 1.936492 (= sqrt(15) / 2) from the same definition.
pub fn swift_kernel_gamma(kernel: KernelKind, dim: usize) -> f64 {
    let table = match kernel {
        KernelKind::CubicSpline => SWIFT_CUBIC_GAMMA,
        KernelKind::WendlandC2 => [1.620185, 1.897367, 1.936492],
        KernelKind::WendlandC4 => [1.936492, 2.171239, 2.207940],
    };
    table[dim.clamp(1, 3) - 1]
}

/// Default adiabatic index when a file does not say (monatomic gas).
pub const DEFAULT_GAMMA: f64 = 5.0 / 3.0;

/// A per-particle quantity, so that errors can name it in each format's
/// own vocabulary (CSV column, HDF5 dataset, ...).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    Id,
    /// Position component 0, 1 or 2.
    Pos(usize),
    /// Velocity component 0, 1 or 2.
    Vel(usize),
    Mass,
    U,
    H,
    Rho,
    P,
}

impl Field {
    /// Column name in the project's CSV files.
    pub fn csv_name(self) -> &'static str {
        match self {
            Field::Id => "id",
            Field::Pos(k) => ["x", "y", "z"].get(k).copied().unwrap_or("x?"),
            Field::Vel(k) => ["vx", "vy", "vz"].get(k).copied().unwrap_or("vx?"),
            Field::Mass => "m",
            Field::U => "u",
            Field::H => "h",
            Field::Rho => "rho",
            Field::P => "p",
        }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.csv_name())
    }
}

/// Why a snapshot is not usable; names the field, particle and value.
#[derive(Clone, Debug, PartialEq)]
pub enum SnapshotError {
    /// `dim` is not 1, 2 or 3.
    Dim(usize),
    /// A per-particle array has the wrong length (also for components
    /// beyond `dim`, which must be empty).
    Length {
        field: Field,
        expected: usize,
        found: usize,
    },
    /// A per-particle value breaks its rule.
    Value {
        field: Field,
        /// The particle's id (its index when the ids are unreadable).
        id: u64,
        index: usize,
        value: f64,
        rule: &'static str,
    },
    /// A snapshot-wide value (time, gamma, box) breaks its rule.
    Header {
        name: &'static str,
        value: f64,
        rule: &'static str,
    },
}

impl fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SnapshotError::Dim(d) => write!(f, "dimension {d} is not 1, 2 or 3"),
            SnapshotError::Length {
                field,
                expected,
                found,
            } => write!(f, "field {field}: length {found}, expected {expected}"),
            SnapshotError::Value {
                field,
                id,
                index,
                value,
                rule,
            } => write!(
                f,
                "particle id {id} (index {index}): {field} = {value} {rule}"
            ),
            SnapshotError::Header { name, value, rule } => {
                write!(f, "{name} = {value} {rule}")
            }
        }
    }
}

impl std::error::Error for SnapshotError {}

const FINITE: &str = "is not finite";
const POSITIVE: &str = "must be > 0";
const NON_NEGATIVE: &str = "must be >= 0";

impl Snapshot {
    /// A snapshot of `n` particles at rest at the origin with unit mass
    /// and zero energy; a starting point for readers and tests.
    pub fn zeroed(dim: usize, n: usize) -> Snapshot {
        let axis = |k: usize| if k < dim { vec![0.0; n] } else { Vec::new() };
        Snapshot {
            dim,
            time: 0.0,
            step: 0,
            box_size: [0.0; 3],
            periodic: [false; 3],
            gamma: DEFAULT_GAMMA,
            id: (0..n as u64).collect(),
            pos: [axis(0), axis(1), axis(2)],
            vel: [axis(0), axis(1), axis(2)],
            mass: vec![1.0; n],
            u: vec![0.0; n],
            h: None,
            rho: None,
            p: None,
            kernel: KernelKind::CubicSpline,
            units: Units::CGS,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Every per-particle f64 array with its field tag (optional ones only
    /// where present), in the order the CSV columns use.
    pub fn float_fields(&self) -> Vec<(Field, &[f64])> {
        let d = self.dim.min(3);
        let mut out: Vec<(Field, &[f64])> = Vec::new();
        for k in 0..d {
            out.push((Field::Pos(k), &self.pos[k]));
        }
        for k in 0..d {
            out.push((Field::Vel(k), &self.vel[k]));
        }
        out.push((Field::Mass, &self.mass));
        if let Some(h) = &self.h {
            out.push((Field::H, h));
        }
        if let Some(rho) = &self.rho {
            out.push((Field::Rho, rho));
        }
        out.push((Field::U, &self.u));
        if let Some(p) = &self.p {
            out.push((Field::P, p));
        }
        out
    }

    /// Checks only that `dim` and all array lengths agree, so that writers
    /// can dump even a blown-up (NaN) state for a post-mortem.
    pub fn check_shape(&self) -> Result<(), SnapshotError> {
        if !(1..=3).contains(&self.dim) {
            return Err(SnapshotError::Dim(self.dim));
        }
        let n = self.len();
        for k in 0..3 {
            let expected = if k < self.dim { n } else { 0 };
            for (field, v) in [(Field::Pos(k), &self.pos[k]), (Field::Vel(k), &self.vel[k])] {
                if v.len() != expected {
                    return Err(SnapshotError::Length {
                        field,
                        expected,
                        found: v.len(),
                    });
                }
            }
        }
        for (field, v) in self.float_fields() {
            if v.len() != n {
                return Err(SnapshotError::Length {
                    field,
                    expected: n,
                    found: v.len(),
                });
            }
        }
        Ok(())
    }

    /// Full check: shapes, then finite values, mass > 0, u >= 0, h > 0 and
    /// rho > 0 (where present), finite time and box, gamma > 0, and a
    /// positive box length on every periodic axis.
    pub fn validate(&self) -> Result<(), SnapshotError> {
        self.check_shape()?;
        let header = |name, value: f64, ok: bool, rule| {
            if ok {
                Ok(())
            } else {
                Err(SnapshotError::Header { name, value, rule })
            }
        };
        header("time", self.time, self.time.is_finite(), FINITE)?;
        self.units.check()?;
        header(
            "gamma",
            self.gamma,
            self.gamma.is_finite() && self.gamma > 0.0,
            "must be finite and > 0",
        )?;
        const BOX: [&str; 3] = ["box_size[0]", "box_size[1]", "box_size[2]"];
        for (k, name) in BOX.into_iter().enumerate().take(self.dim) {
            let b = self.box_size[k];
            header(
                name,
                b,
                b.is_finite() && b >= 0.0,
                "must be finite and >= 0",
            )?;
            if self.periodic[k] {
                header(name, b, b > 0.0, "must be > 0 on a periodic axis")?;
            }
        }
        for (field, values) in self.float_fields() {
            for (index, &value) in values.iter().enumerate() {
                let rule = if !value.is_finite() {
                    Some(FINITE)
                } else {
                    match field {
                        Field::Mass | Field::H | Field::Rho if value <= 0.0 => Some(POSITIVE),
                        Field::U if value < 0.0 => Some(NON_NEGATIVE),
                        _ => None,
                    }
                };
                if let Some(rule) = rule {
                    return Err(SnapshotError::Value {
                        field,
                        id: self.id.get(index).copied().unwrap_or(index as u64),
                        index,
                        value,
                        rule,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Shortest decimal text that parses back to the same `f64` bit pattern,
/// in plain notation for everyday magnitudes and in exponent notation
/// otherwise (plain `{}` would spell 1e300 with 300 digits).
pub fn format_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// [`format_f64`] appending to a buffer, for writers of many numbers.
pub fn push_f64(buf: &mut String, x: f64) {
    use std::fmt::Write;
    let a = x.abs();
    // Writing to a String cannot fail.
    let _ = if a == 0.0 || (1e-5..1e16).contains(&a) || !x.is_finite() {
        write!(buf, "{x}")
    } else {
        write!(buf, "{x:e}")
    };
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small 2D or 3D snapshot with awkward values (tiny, huge,
    /// negative zero, non-representable decimals) to catch precision loss.
    pub(crate) fn sample(dim: usize, n: usize) -> Snapshot {
        let mut s = Snapshot::zeroed(dim, n);
        s.time = 0.1 + 0.2;
        s.step = 12345678901;
        s.gamma = 1.4;
        for k in 0..dim {
            s.box_size[k] = 1.0 + k as f64 / 3.0;
            s.periodic[k] = k != 1;
        }
        let odd = [
            1e-300,
            -0.0,
            1e300,
            1.0 / 3.0,
            -2.5e-7,
            123_456_789.123_456_79,
        ];
        for i in 0..n {
            let f = i as f64;
            s.id[i] = 1_000_000_000_000 + 7 * i as u64;
            for k in 0..dim {
                s.pos[k][i] = (f + 0.5) / n as f64 * s.box_size[k] + k as f64 * 1e-17;
                s.vel[k][i] = odd[(i + k) % odd.len()];
            }
            s.mass[i] = 1.0 / (n as f64) + f * f32::EPSILON as f64;
            s.u[i] = if i == 0 { 0.0 } else { 2.5 / (f + 1.0) };
        }
        s.h = Some((0..n).map(|i| 0.1 + i as f64 * 1e-3 / 7.0).collect());
        s.rho = Some((0..n).map(|i| 1.0 + (i as f64).sqrt()).collect());
        s.p = Some((0..n).map(|i| -0.25 + (i as f64).ln_1p()).collect());
        s
    }

    /// Bitwise equality, because `PartialEq` treats -0.0 == 0.0.
    pub(crate) fn assert_bitwise_eq(a: &Snapshot, b: &Snapshot) {
        assert_eq!(a, b);
        let bits = |s: &Snapshot| -> Vec<u64> {
            let mut v: Vec<u64> = s
                .float_fields()
                .iter()
                .flat_map(|(_, x)| x.iter().map(|y| y.to_bits()))
                .collect();
            v.push(s.time.to_bits());
            v.push(s.gamma.to_bits());
            v
        };
        assert_eq!(bits(a), bits(b));
    }

    #[test]
    fn sample_is_valid() {
        for dim in 1..=3 {
            sample(dim, 10).validate().unwrap();
        }
    }

    #[test]
    fn validate_names_particle_field_and_value() {
        let mut s = sample(2, 5);
        s.mass[3] = -1.0;
        assert_eq!(
            s.validate(),
            Err(SnapshotError::Value {
                field: Field::Mass,
                id: s.id[3],
                index: 3,
                value: -1.0,
                rule: POSITIVE
            })
        );
        let msg = s.validate().unwrap_err().to_string();
        assert!(
            msg.contains(&format!("particle id {} (index 3)", s.id[3])) && msg.contains("m = -1"),
            "{msg}"
        );

        let mut s = sample(3, 5);
        s.vel[2][4] = f64::NAN;
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Value {
                field: Field::Vel(2),
                index: 4,
                ..
            })
        ));

        let mut s = sample(2, 5);
        s.u[1] = -1e-3;
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Value {
                field: Field::U,
                index: 1,
                ..
            })
        ));

        let mut s = sample(2, 5);
        s.h.as_mut().unwrap()[0] = 0.0;
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Value {
                field: Field::H,
                index: 0,
                ..
            })
        ));

        let mut s = sample(2, 5);
        s.rho.as_mut().unwrap()[2] = 0.0;
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Value {
                field: Field::Rho,
                index: 2,
                ..
            })
        ));
    }

    #[test]
    fn validate_checks_shapes_and_header() {
        let mut s = sample(2, 5);
        s.pos[1].pop();
        assert_eq!(
            s.validate(),
            Err(SnapshotError::Length {
                field: Field::Pos(1),
                expected: 5,
                found: 4
            })
        );
        let mut s = sample(2, 5);
        s.vel[2] = vec![0.0; 5];
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Length {
                field: Field::Vel(2),
                expected: 0,
                ..
            })
        ));
        let mut s = sample(2, 5);
        s.p = Some(vec![0.0; 6]);
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Length {
                field: Field::P,
                ..
            })
        ));
        let mut s = sample(2, 5);
        s.dim = 4;
        assert_eq!(s.validate(), Err(SnapshotError::Dim(4)));
        let mut s = sample(2, 5);
        s.box_size[0] = 0.0;
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Header {
                name: "box_size[0]",
                ..
            })
        ));
        let mut s = sample(2, 5);
        s.time = f64::INFINITY;
        assert!(matches!(
            s.validate(),
            Err(SnapshotError::Header { name: "time", .. })
        ));
    }

    #[test]
    fn format_round_trips_bitwise() {
        let values = [
            0.0,
            -0.0,
            0.1,
            1.0 / 3.0,
            1e-300,
            f64::MIN_POSITIVE,
            5e-324,
            1e300,
            f64::MAX,
            -123456.789,
            1e16 - 2.0,
            1e16,
        ];
        for x in values {
            let s = format_f64(x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
            assert!(s.len() < 30, "{s}");
        }
        assert_eq!(format_f64(0.5), "0.5");
        assert_eq!(format_f64(1e300), "1e300");
    }
}
