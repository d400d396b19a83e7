//! The C ABI called from Rust as C would call it: status codes, messages,
//! buffer checks, the caller's particle order, handles and thread-local
//! errors.

use std::ffi::{c_char, CStr, CString};
use std::ptr::{null, null_mut};

use simd_sph_c::*;

/// The last error of this thread as a Rust string.
fn last_error() -> String {
    // SAFETY: `simd_sph_last_error` never returns NULL and the string is
    // valid until this thread's next call into the library.
    unsafe { CStr::from_ptr(simd_sph_last_error()) }
        .to_str()
        .unwrap()
        .to_string()
}

fn c(s: &str) -> CString {
    CString::new(s).unwrap()
}

/// A side x side square lattice in the periodic unit square [0, 1)^2 in a
/// scrambled order (so the library's Morton sort must reorder it), with a
/// different u per particle so that order mistakes show.
struct Lattice {
    n: usize,
    pos: Vec<f64>,
    vel: Vec<f64>,
    mass: Vec<f64>,
    u: Vec<f64>,
}

fn lattice(side: usize) -> Lattice {
    let n = side * side;
    // A fixed permutation: multiplication by a number coprime with n.
    let stride = (0..)
        .map(|k| n / 3 + 1 + k)
        .find(|s| gcd(*s, n) == 1)
        .unwrap();
    let mut pos = vec![0.0; 2 * n];
    for i in 0..n {
        let l = (i * stride) % n;
        pos[2 * i] = ((l % side) as f64 + 0.5) / side as f64;
        pos[2 * i + 1] = ((l / side) as f64 + 0.5) / side as f64;
    }
    Lattice {
        n,
        pos,
        vel: vec![0.0; 2 * n],
        mass: vec![1.0 / n as f64; n],
        u: (0..n).map(|i| 1.0 + 1e-3 * i as f64).collect(),
    }
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// The unit square [0, 1)^2.
static LO: [f64; 2] = [0.0, 0.0];
static HI: [f64; 2] = [1.0, 1.0];

/// The arguments of one `simd_sph_create` call: by default the particles of
/// a lattice, f64, open boundaries, no options; a test changes the ones it
/// is about.
struct Create {
    precision: simd_sph_precision,
    n: usize,
    pos: *const f64,
    vel: *const f64,
    mass: *const f64,
    u: *const f64,
    box_lo: *const f64,
    box_hi: *const f64,
    opts: *const simd_sph_options,
}

impl Create {
    fn of(l: &Lattice) -> Create {
        Create {
            precision: SIMD_SPH_F64,
            n: l.n,
            pos: l.pos.as_ptr(),
            vel: l.vel.as_ptr(),
            mass: l.mass.as_ptr(),
            u: l.u.as_ptr(),
            box_lo: null(),
            box_hi: null(),
            opts: null(),
        }
    }

    /// The status and the handle (NULL unless created).
    fn call(&self) -> (simd_sph_status, *mut simd_sph_sim) {
        let mut sim = std::ptr::dangling_mut::<simd_sph_sim>();
        // SAFETY: the pointers are NULL or valid for `n` particles (the
        // lattice outlives the call); `sim` is only written.
        let status = unsafe {
            simd_sph_create(
                2,
                self.precision,
                self.n,
                self.pos,
                self.vel,
                self.mass,
                self.u,
                null(),
                self.box_lo,
                self.box_hi,
                self.opts,
                &mut sim,
            )
        };
        (status, sim)
    }
}

/// An options list of `pairs`, to be freed by the caller.
fn options(pairs: &[(&str, &str)]) -> *mut simd_sph_options {
    let mut opts = null_mut();
    // SAFETY: `opts` is writable; the strings are NUL-terminated.
    unsafe {
        assert_eq!(simd_sph_options_new(&mut opts), SIMD_SPH_OK);
        for (name, value) in pairs {
            let (name, value) = (c(name), c(value));
            assert_eq!(
                simd_sph_options_set(opts, name.as_ptr(), value.as_ptr()),
                SIMD_SPH_OK
            );
        }
    }
    opts
}

/// Creates a periodic f64 simulation of `l` in the unit square; panics with
/// the message on failure.
fn create(l: &Lattice, pairs: &[(&str, &str)]) -> *mut simd_sph_sim {
    let opts = options(pairs);
    let (status, sim) = Create {
        box_lo: LO.as_ptr(),
        box_hi: HI.as_ptr(),
        opts,
        ..Create::of(l)
    }
    .call();
    // SAFETY: made by `options`, freed once.
    unsafe { simd_sph_options_free(opts) };
    assert_eq!(status, SIMD_SPH_OK, "{}", last_error());
    assert!(!sim.is_null());
    sim
}

/// Field `name` of `sim` in the caller's order.
fn read(sim: *const simd_sph_sim, name: &str) -> Vec<f64> {
    let name = c(name);
    let (mut n, mut width) = (0usize, 0usize);
    // SAFETY: a live handle and buffers of the lengths passed.
    unsafe {
        assert_eq!(simd_sph_len(sim, &mut n), SIMD_SPH_OK);
        assert_eq!(
            simd_sph_field_width(sim, name.as_ptr(), &mut width),
            SIMD_SPH_OK,
            "{}",
            last_error()
        );
        let mut out = vec![f64::NAN; n * width];
        let status = simd_sph_read_field(sim, name.as_ptr(), out.as_mut_ptr(), out.len());
        assert_eq!(status, SIMD_SPH_OK, "{}", last_error());
        out
    }
}

#[test]
fn constants_are_the_facades_error_kinds() {
    use simd_sph_embed::ErrorKind;
    assert_eq!(SIMD_SPH_ERROR_ARGUMENT, ErrorKind::Argument as i32);
    assert_eq!(SIMD_SPH_ERROR_INPUT, ErrorKind::Input as i32);
    assert_eq!(SIMD_SPH_ERROR_FAILED, ErrorKind::Failed as i32);
    assert_eq!(SIMD_SPH_ERROR_IO, ErrorKind::Io as i32);
    assert_eq!(SIMD_SPH_ERROR_INTERNAL, ErrorKind::Internal as i32);
}

#[test]
fn null_handle_and_null_arguments_name_the_argument() {
    let mut n = 0usize;
    // SAFETY: NULL handles are allowed and reported; other pointers valid.
    unsafe {
        assert_eq!(simd_sph_step(null_mut()), SIMD_SPH_ERROR_ARGUMENT);
        assert!(last_error().contains("`sim`"), "{}", last_error());
        assert_eq!(simd_sph_len(null(), &mut n), SIMD_SPH_ERROR_ARGUMENT);
        assert_eq!(simd_sph_run_until(null_mut(), 1.0), SIMD_SPH_ERROR_ARGUMENT);
        simd_sph_free(null_mut());
        simd_sph_options_free(null_mut());
        assert_eq!(simd_sph_options_new(null_mut()), SIMD_SPH_ERROR_ARGUMENT);
        assert!(last_error().contains("`out`"), "{}", last_error());
    }
    let l = lattice(8);
    let sim = create(&l, &[]);
    // SAFETY: a live handle; NULL where the test says so.
    unsafe {
        assert_eq!(simd_sph_len(sim, null_mut()), SIMD_SPH_ERROR_ARGUMENT);
        assert!(last_error().contains("`n`"), "{}", last_error());
        let mut out = vec![0.0; l.n];
        assert_eq!(
            simd_sph_read_field(sim, null(), out.as_mut_ptr(), out.len()),
            SIMD_SPH_ERROR_ARGUMENT
        );
        assert!(last_error().contains("`name`"), "{}", last_error());
        // A success clears the message.
        assert_eq!(simd_sph_len(sim, &mut n), SIMD_SPH_OK);
        assert_eq!(last_error(), "");
        assert_eq!(n, l.n);
        simd_sph_free(sim);
    }
}

#[test]
fn create_checks_its_pointers_and_leaves_out_null() {
    let l = lattice(8);
    let (status, sim) = Create {
        vel: null(),
        ..Create::of(&l)
    }
    .call();
    assert_eq!(status, SIMD_SPH_ERROR_ARGUMENT);
    assert!(last_error().contains("`vel`"), "{}", last_error());
    assert!(sim.is_null());
    let (status, _) = Create {
        box_lo: LO.as_ptr(),
        ..Create::of(&l)
    }
    .call();
    assert_eq!(status, SIMD_SPH_ERROR_ARGUMENT);
    assert!(last_error().contains("box_hi"), "{}", last_error());
    let (status, _) = Create {
        precision: 7,
        ..Create::of(&l)
    }
    .call();
    assert_eq!(status, SIMD_SPH_ERROR_ARGUMENT);
    assert!(last_error().contains("precision"), "{}", last_error());
}

#[test]
fn bad_particle_is_an_input_error_naming_it() {
    let mut l = lattice(8);
    l.mass[7] = -1.0;
    let (status, sim) = Create::of(&l).call();
    assert_eq!(status, SIMD_SPH_ERROR_INPUT, "{}", last_error());
    assert!(last_error().contains("particle id 7"), "{}", last_error());
    assert!(sim.is_null());
}

#[test]
fn short_buffer_unknown_field_and_non_utf8_name_are_argument_errors() {
    let l = lattice(8);
    let sim = create(&l, &[]);
    let mut out = vec![0.0; 2 * l.n];
    let pos = c("pos");
    let nope = c("no_such_field");
    let bad: [c_char; 3] = [0xff_u8 as c_char, b'x' as c_char, 0];
    // SAFETY: a live handle; `out` holds `out.len()` doubles, at least the
    // lengths passed.
    unsafe {
        assert_eq!(
            simd_sph_read_field(sim, pos.as_ptr(), out.as_mut_ptr(), 2 * l.n - 1),
            SIMD_SPH_ERROR_ARGUMENT
        );
        assert!(!last_error().is_empty());
        // A garbage length is refused before any slice is made of it.
        assert_eq!(
            simd_sph_read_field(sim, pos.as_ptr(), out.as_mut_ptr(), usize::MAX),
            SIMD_SPH_ERROR_ARGUMENT
        );
        assert!(last_error().contains("`out`"), "{}", last_error());
        assert_eq!(
            simd_sph_read_field(sim, nope.as_ptr(), out.as_mut_ptr(), l.n),
            SIMD_SPH_ERROR_ARGUMENT
        );
        assert!(last_error().contains("no_such_field"), "{}", last_error());
        assert_eq!(
            simd_sph_read_field(sim, bad.as_ptr(), out.as_mut_ptr(), l.n),
            SIMD_SPH_ERROR_ARGUMENT
        );
        assert!(last_error().contains("UTF-8"), "{}", last_error());
        assert_eq!(
            simd_sph_write_field(sim, pos.as_ptr(), out.as_ptr(), 3),
            SIMD_SPH_ERROR_ARGUMENT
        );
        let mut width = 0;
        assert_eq!(
            simd_sph_field_width(sim, nope.as_ptr(), &mut width),
            SIMD_SPH_ERROR_ARGUMENT
        );
        simd_sph_free(sim);
    }
}

#[test]
fn fields_come_back_in_the_callers_order_after_reordering() {
    let l = lattice(16);
    let sim = create(&l, &[("timestep", "global")]);
    // Before any step: exactly what was given.
    assert_eq!(read(sim, "pos"), l.pos);
    assert_eq!(read(sim, "u"), l.u);
    assert_eq!(read(sim, "mass"), l.mass);
    // A written field reads back in the same order.
    let ext: Vec<f64> = (0..2 * l.n).map(|k| 1e-3 * k as f64).collect();
    let name = c("ext_acc");
    // SAFETY: a live handle and `ext` of the length passed.
    unsafe {
        assert_eq!(
            simd_sph_write_field(sim, name.as_ptr(), ext.as_ptr(), ext.len()),
            SIMD_SPH_OK,
            "{}",
            last_error()
        );
    }
    assert_eq!(read(sim, "ext_acc"), ext);
    // After steps (the library has sorted the particles by Morton code)
    // particle i is still the caller's particle i: masses are exact, and
    // each particle has moved by far less than a spacing from its start.
    // SAFETY: a live handle.
    unsafe {
        for _ in 0..3 {
            assert_eq!(simd_sph_step(sim), SIMD_SPH_OK, "{}", last_error());
        }
    }
    assert_eq!(read(sim, "mass"), l.mass);
    let pos = read(sim, "pos");
    for i in 0..l.n {
        for a in 0..2 {
            let d = (pos[2 * i + a] - l.pos[2 * i + a]).abs();
            let d = d.min(1.0 - d);
            assert!(d < 0.1 / 16.0, "particle {i} axis {a}: moved by {d}");
        }
    }
    // SAFETY: a live handle, freed once.
    unsafe { simd_sph_free(sim) };
}

#[test]
fn options_are_set_read_and_checked() {
    let l = lattice(8);
    let sim = create(&l, &[("gamma", "1.4"), ("cfl", "0.2")]);
    let get = |name: &str| {
        let name = c(name);
        let mut needed = 0usize;
        // SAFETY: a live handle; `buf` NULL with capacity 0 asks the size.
        unsafe {
            let status = simd_sph_get_option(sim, name.as_ptr(), null_mut(), 0, &mut needed);
            assert_eq!(status, SIMD_SPH_ERROR_ARGUMENT);
            let mut buf = vec![0 as c_char; needed];
            let status =
                simd_sph_get_option(sim, name.as_ptr(), buf.as_mut_ptr(), needed, &mut needed);
            assert_eq!(status, SIMD_SPH_OK, "{}", last_error());
            CStr::from_ptr(buf.as_ptr()).to_str().unwrap().to_string()
        }
    };
    assert_eq!(get("cfl").parse::<f64>().unwrap(), 0.2);
    let (cfl, value, unknown) = (c("cfl"), c("0.25"), c("no_such_option"));
    // SAFETY: a live handle and C strings.
    unsafe {
        assert_eq!(
            simd_sph_set_option(sim, cfl.as_ptr(), value.as_ptr()),
            SIMD_SPH_OK,
            "{}",
            last_error()
        );
        assert_ne!(
            simd_sph_set_option(sim, unknown.as_ptr(), value.as_ptr()),
            SIMD_SPH_OK
        );
        assert!(last_error().contains("no_such_option"), "{}", last_error());
    }
    assert_eq!(get("cfl").parse::<f64>().unwrap(), 0.25);
    // SAFETY: a live handle, freed once.
    unsafe { simd_sph_free(sim) };

    // An unknown option at creation fails the creation, naming it.
    let opts = options(&[("no_such_option", "0.25")]);
    let (status, sim) = Create {
        opts,
        ..Create::of(&l)
    }
    .call();
    // SAFETY: made by `options`, freed once.
    unsafe { simd_sph_options_free(opts) };
    assert_ne!(status, SIMD_SPH_OK);
    assert!(last_error().contains("no_such_option"), "{}", last_error());
    assert!(sim.is_null());
}

#[test]
fn last_error_is_per_thread() {
    // SAFETY: a NULL handle is reported, not used.
    unsafe { assert_eq!(simd_sph_step(null_mut()), SIMD_SPH_ERROR_ARGUMENT) };
    let here = last_error();
    assert!(here.contains("`sim`"));
    let there = std::thread::spawn(|| {
        let before = last_error();
        let nope = c("nope");
        // SAFETY: a NULL options list is reported, not used.
        let status = unsafe { simd_sph_options_set(null_mut(), nope.as_ptr(), nope.as_ptr()) };
        (before, status, last_error())
    })
    .join()
    .unwrap();
    assert_eq!(
        there.0, "",
        "another thread's error leaked into a new thread"
    );
    assert_eq!(there.1, SIMD_SPH_ERROR_ARGUMENT);
    assert!(there.2.contains("`opts`"), "{}", there.2);
    assert_eq!(last_error(), here, "this thread's message changed");
}

#[test]
fn named_problem_checkpoint_and_diagnostics() {
    let name = c("sedov");
    let opts = options(&[("n", "16")]);
    let mut sim = null_mut();
    // SAFETY: valid pointers; the handles are freed once.
    unsafe {
        let status = simd_sph_create_problem(name.as_ptr(), 2, SIMD_SPH_F64, opts, &mut sim);
        simd_sph_options_free(opts);
        assert_eq!(status, SIMD_SPH_OK, "{}", last_error());
        let (mut n, mut dim, mut t_end, mut precision) = (0usize, 0usize, 0.0, -1);
        assert_eq!(simd_sph_len(sim, &mut n), SIMD_SPH_OK);
        assert_eq!(simd_sph_dim(sim, &mut dim), SIMD_SPH_OK);
        assert_eq!(simd_sph_problem_end_time(sim, &mut t_end), SIMD_SPH_OK);
        assert_eq!(simd_sph_get_precision(sim, &mut precision), SIMD_SPH_OK);
        assert_eq!((n, dim, t_end, precision), (256, 2, 0.1, SIMD_SPH_F64));
        for _ in 0..3 {
            assert_eq!(simd_sph_step(sim), SIMD_SPH_OK, "{}", last_error());
        }
        let mut d = simd_sph_diagnostics::default();
        assert_eq!(simd_sph_get_diagnostics(sim, &mut d), SIMD_SPH_OK);
        let (mut time, mut steps) = (0.0, 0u64);
        assert_eq!(simd_sph_time(sim, &mut time), SIMD_SPH_OK);
        assert_eq!(simd_sph_steps(sim, &mut steps), SIMD_SPH_OK);
        assert_eq!((d.time, d.steps), (time, steps));
        assert!(time > 0.0 && steps >= 3, "{d:?}");
        assert!((d.mass - 1.0).abs() < 1e-12, "{d:?}");

        // A checkpoint restarts exactly.
        let dir = std::env::temp_dir().join(format!("simd-sph-capi-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = c(dir.join("sedov.ckpt").to_str().unwrap());
        assert_eq!(
            simd_sph_save_checkpoint(sim, path.as_ptr()),
            SIMD_SPH_OK,
            "{}",
            last_error()
        );
        let mut again = null_mut();
        assert_eq!(
            simd_sph_load_checkpoint(path.as_ptr(), &mut again),
            SIMD_SPH_OK,
            "{}",
            last_error()
        );
        for s in [sim, again] {
            for _ in 0..2 {
                assert_eq!(simd_sph_step(s), SIMD_SPH_OK, "{}", last_error());
            }
        }
        assert_eq!(read(sim, "pos"), read(again, "pos"));
        assert_eq!(read(sim, "u"), read(again, "u"));
        let missing = c(dir.join("missing/none.ckpt").to_str().unwrap());
        let mut none = null_mut();
        assert_eq!(
            simd_sph_load_checkpoint(missing.as_ptr(), &mut none),
            SIMD_SPH_ERROR_IO
        );
        assert!(none.is_null());

        // A snapshot file appears.
        let csv = dir.join("sedov.csv");
        let (csv_path, format) = (c(csv.to_str().unwrap()), c("csv"));
        assert_eq!(
            simd_sph_write_snapshot(sim, csv_path.as_ptr(), format.as_ptr()),
            SIMD_SPH_OK,
            "{}",
            last_error()
        );
        assert!(std::fs::metadata(&csv).unwrap().len() > 0);
        std::fs::remove_dir_all(&dir).unwrap();

        // Interpolated density far from the blast is the ambient one.
        let points = [0.4, 0.4, -0.4, 0.35];
        let mut out = [0.0; 2];
        let rho = c("rho");
        assert_eq!(
            simd_sph_interpolate(sim, rho.as_ptr(), points.as_ptr(), 2, out.as_mut_ptr()),
            SIMD_SPH_OK,
            "{}",
            last_error()
        );
        for v in out {
            assert!((v - 1.0).abs() < 0.05, "{out:?}");
        }
        simd_sph_free(sim);
        simd_sph_free(again);
    }
}
