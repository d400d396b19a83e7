//! The C ABI of simd-sph: a thin layer over the facade `simd_sph_embed`.
//!
//! Every function here converts C arguments (pointers, lengths, C strings)
//! into the facade's Rust types, calls one facade method and turns its
//! `Result` into a status code plus a thread-local message. None of the
//! physics, validation of particles or option parsing lives here: the facade
//! does it once for the C ABI and the Python package alike.
//!
//! The header `include/simd_sph.h` is generated from this file by cbindgen
//! (`SIMD_SPH_WRITE_HEADER=1 cargo test -p simd-sph-capi --test header`); the test
//! `tests/header.rs` fails when the committed header is out of date. The
//! header's top comment (`cbindgen.toml`) documents ownership, thread safety,
//! status codes and array layouts.
//!
//! Every entry point is wrapped in [`std::panic::catch_unwind`]: a panic
//! inside the library becomes [`SIMD_SPH_ERROR_INTERNAL`] and never unwinds
//! into C.

#![warn(missing_docs)]
// The exported names are C's (`simd_sph_sim`, `SIMD_SPH_OK`), not Rust's.
#![allow(non_camel_case_types)]

use std::cell::RefCell;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use simd_sph_embed::{Arrays, Boundary, Error, Precision, Sim};

/// The status every call returns: `SIMD_SPH_OK` (0) or one of the
/// `SIMD_SPH_ERROR_*` codes; then `simd_sph_last_error()` says what is wrong.
pub type simd_sph_status = i32;

/// Success.
pub const SIMD_SPH_OK: simd_sph_status = 0;
/// A bad argument of the call: a NULL pointer, a wrong length, an unknown
/// field or option name, a string that is not UTF-8.
pub const SIMD_SPH_ERROR_ARGUMENT: simd_sph_status = 1;
/// The library refused the particles or the configuration; the message names
/// the particle (its index in the caller's arrays), the field and the value.
pub const SIMD_SPH_ERROR_INPUT: simd_sph_status = 2;
/// A step failed (a non-finite value, h not converging, ...); the simulation
/// keeps the state it had before that step.
pub const SIMD_SPH_ERROR_FAILED: simd_sph_status = 3;
/// Reading or writing a file failed.
pub const SIMD_SPH_ERROR_IO: simd_sph_status = 4;
/// A bug in the library (a panic caught at the C boundary). The handle
/// involved should be freed and not used again.
pub const SIMD_SPH_ERROR_INTERNAL: simd_sph_status = 5;

/// The floating-point precision the simulation computes in (the caller's
/// arrays are `double` either way).
pub type simd_sph_precision = i32;

/// Single precision (the fast path: twice the SIMD lanes).
pub const SIMD_SPH_F32: simd_sph_precision = 0;
/// Double precision.
pub const SIMD_SPH_F64: simd_sph_precision = 1;

/// A simulation: particles, boundary, configuration and time. Opaque; made
/// by `simd_sph_create`, `simd_sph_create_problem` or
/// `simd_sph_load_checkpoint`, freed by `simd_sph_free`.
pub struct simd_sph_sim {
    sim: Sim,
}

/// A list of (name, value) options for creating a simulation, with the
/// command line's option names (`gamma`, `alpha`, `neighbours`, `cfl`,
/// `threads`, `timestep`, `eos`, `kernel`, ...). Opaque; made by
/// `simd_sph_options_new`, freed by `simd_sph_options_free`. Names and
/// values are checked when the simulation is created.
pub struct simd_sph_options {
    pairs: Vec<(String, String)>,
}

/// The conserved sums and the clock of a simulation
/// (`simd_sph_get_diagnostics`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct simd_sph_diagnostics {
    /// Simulation time.
    pub time: f64,
    /// The last step's size (the smallest one with individual time steps).
    pub dt: f64,
    /// Steps taken (sub-steps with individual time steps).
    pub steps: u64,
    /// Particle updates done (steps times the particles each moved).
    pub updates: u64,
    /// Total mass, sum m.
    pub mass: f64,
    /// Total momentum, sum m v (components past the dimension are 0).
    pub momentum: [f64; 3],
    /// The scale momentum errors compare with: sum m |v|.
    pub momentum_scale: f64,
    /// Kinetic energy, sum m v^2 / 2.
    pub kinetic: f64,
    /// Thermal energy, sum m u.
    pub thermal: f64,
    /// kinetic + thermal.
    pub total: f64,
}

thread_local! {
    /// The message of this thread's last failed call ("" after a success).
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    // A message with an interior NUL would end early in C: replace them.
    let text = CString::new(message.replace('\0', "\u{fffd}")).unwrap_or_default();
    // `try_with`: a call from a thread whose locals are being destroyed
    // loses its message instead of panicking outside `catch_unwind`.
    let _ = LAST_ERROR.try_with(|e| *e.borrow_mut() = text);
}

/// Runs one entry point's body: clears the last error, catches a panic, and
/// turns the result into a status code and a message.
fn entry(body: impl FnOnce() -> Result<(), Error>) -> simd_sph_status {
    // Clearing an empty message would allocate a new one on every call.
    let _ = LAST_ERROR.try_with(|e| {
        if !e.borrow().is_empty() {
            *e.borrow_mut() = CString::default();
        }
    });
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => SIMD_SPH_OK,
        Ok(Err(e)) => {
            set_last_error(&e.message);
            e.kind as simd_sph_status
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".to_string());
            set_last_error(&format!(
                "internal error (a panic in simd-sph, please report it): {what}"
            ));
            SIMD_SPH_ERROR_INTERNAL
        }
    }
}

/// The C string `ptr` as UTF-8; `what` names the argument in the error.
///
/// # Safety
/// `ptr` is NULL or points to a NUL-terminated string that outlives `'a`.
unsafe fn text<'a>(ptr: *const c_char, what: &str) -> Result<&'a str, Error> {
    if ptr.is_null() {
        return Err(Error::argument(format!("`{what}` is NULL")));
    }
    // SAFETY: non-NULL and NUL-terminated by the caller's contract.
    let s = unsafe { CStr::from_ptr(ptr) };
    s.to_str()
        .map_err(|e| Error::argument(format!("`{what}` is not UTF-8: {e}")))
}

/// A buffer of `len` doubles at `ptr` is not NULL and not longer than a
/// slice can be (a garbage length must not become undefined behaviour).
fn check_buffer(ptr: *const f64, len: usize, what: &str) -> Result<(), Error> {
    if ptr.is_null() {
        return Err(Error::argument(format!("`{what}` is NULL")));
    }
    if len > isize::MAX as usize / std::mem::size_of::<f64>() {
        return Err(Error::argument(format!(
            "`{what}`: a length of {len} doubles is impossible"
        )));
    }
    Ok(())
}

/// `len` doubles at `ptr`; `what` names the argument in the error.
///
/// # Safety
/// `ptr` is NULL or points to `len` readable doubles that outlive `'a`.
unsafe fn doubles<'a>(ptr: *const f64, len: usize, what: &str) -> Result<&'a [f64], Error> {
    check_buffer(ptr, len, what)?;
    // SAFETY: non-NULL, and `len` readable doubles by the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// `len` writable doubles at `ptr`; `what` names the argument in the error.
///
/// # Safety
/// `ptr` is NULL or points to `len` writable doubles, not aliased, that
/// outlive `'a`.
unsafe fn doubles_mut<'a>(ptr: *mut f64, len: usize, what: &str) -> Result<&'a mut [f64], Error> {
    check_buffer(ptr, len, what)?;
    // SAFETY: non-NULL, `len` writable unaliased doubles by the contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

/// The simulation behind a handle.
///
/// # Safety
/// `sim` is NULL or a live handle from this library, used by no other thread.
unsafe fn sim_ref<'a>(sim: *const simd_sph_sim) -> Result<&'a Sim, Error> {
    // SAFETY: a live handle (the caller's contract) or NULL, checked here.
    unsafe { sim.as_ref() }
        .map(|s| &s.sim)
        .ok_or_else(|| Error::argument("`sim` is NULL"))
}

/// The simulation behind a handle, mutable.
///
/// # Safety
/// As [`sim_ref`].
unsafe fn sim_mut<'a>(sim: *mut simd_sph_sim) -> Result<&'a mut Sim, Error> {
    // SAFETY: a live handle (the caller's contract) or NULL, checked here.
    unsafe { sim.as_mut() }
        .map(|s| &mut s.sim)
        .ok_or_else(|| Error::argument("`sim` is NULL"))
}

/// Writes `value` to `*out`.
///
/// # Safety
/// `out` is NULL or points to a writable `T`.
unsafe fn put<T>(out: *mut T, value: T, what: &str) -> Result<(), Error> {
    if out.is_null() {
        return Err(Error::argument(format!("`{what}` is NULL")));
    }
    // SAFETY: non-NULL and writable by the caller's contract.
    unsafe { out.write(value) };
    Ok(())
}

/// Checks that `out` can take a handle before the simulation is made (so a
/// NULL `out` is reported without building anything), then stores it.
///
/// # Safety
/// `out` is NULL or points to a writable `simd_sph_sim*`.
unsafe fn make(
    out: *mut *mut simd_sph_sim,
    build: impl FnOnce() -> Result<Sim, Error>,
) -> Result<(), Error> {
    if out.is_null() {
        return Err(Error::argument("`out` is NULL"));
    }
    // SAFETY: non-NULL and writable by the caller's contract; NULL until a
    // simulation was made, so the caller never sees a stale handle.
    unsafe { out.write(std::ptr::null_mut()) };
    let sim = build()?;
    let handle = Box::into_raw(Box::new(simd_sph_sim { sim }));
    // SAFETY: as above.
    unsafe { out.write(handle) };
    Ok(())
}

fn precision(p: simd_sph_precision) -> Result<Precision, Error> {
    match p {
        SIMD_SPH_F32 => Ok(Precision::F32),
        SIMD_SPH_F64 => Ok(Precision::F64),
        other => Err(Error::argument(format!(
            "`precision` is {other}: expected SIMD_SPH_F32 ({SIMD_SPH_F32}) or SIMD_SPH_F64 ({SIMD_SPH_F64})"
        ))),
    }
}

/// The (name, value) pairs of an options list; NULL is no options.
///
/// # Safety
/// `opts` is NULL or a live options list from this library.
unsafe fn option_pairs<'a>(opts: *const simd_sph_options) -> Vec<(&'a str, &'a str)> {
    // SAFETY: a live options list (the caller's contract) or NULL.
    match unsafe { opts.as_ref() } {
        None => Vec::new(),
        Some(o) => o
            .pairs
            .iter()
            .map(|(n, v)| (n.as_str(), v.as_str()))
            .collect(),
    }
}

/// The message of the last failed call on this thread, or "" if the last
/// call succeeded. Owned by the library: valid until the next call into the
/// library on this thread; copy it to keep it. Never NULL.
#[no_mangle]
pub extern "C" fn simd_sph_last_error() -> *const c_char {
    // The pointer stays valid until the next call replaces the CString; a
    // thread whose locals are being destroyed gets a static "".
    LAST_ERROR
        .try_with(|e| e.borrow().as_ptr())
        .unwrap_or(c"".as_ptr())
}

/// The library's version, e.g. "0.1.0". A static string; never NULL.
#[no_mangle]
pub extern "C" fn simd_sph_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// Makes an empty options list in `*out`. Free it with
/// `simd_sph_options_free` (creating a simulation does not take it).
///
/// # Safety
/// `out` is NULL or points to a writable `simd_sph_options*`.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_options_new(out: *mut *mut simd_sph_options) -> simd_sph_status {
    entry(|| {
        let opts = Box::new(simd_sph_options { pairs: Vec::new() });
        // SAFETY: `out` is NULL (checked by `put`) or writable.
        unsafe { put(out, Box::into_raw(opts), "out") }
    })
}

/// Sets option `name` to `value` in `opts` (a later value of the same name
/// replaces an earlier one). Both strings are copied. The names are the
/// command line's (`gamma`, `alpha`, `neighbours`, `cfl`, `threads`,
/// `timestep`, `eos`, `kernel`, ...; `-` and `_` are the same); they are
/// checked when the simulation is created.
///
/// # Safety
/// `opts` is NULL or a live options list; `name` and `value` are NULL or
/// NUL-terminated strings.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_options_set(
    opts: *mut simd_sph_options,
    name: *const c_char,
    value: *const c_char,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: a live options list (the caller's contract) or NULL.
        let opts = unsafe { opts.as_mut() }.ok_or_else(|| Error::argument("`opts` is NULL"))?;
        // SAFETY: NULL or NUL-terminated (the caller's contract).
        let (name, value) = unsafe { (text(name, "name")?, text(value, "value")?) };
        opts.pairs.retain(|(n, _)| n != name);
        opts.pairs.push((name.to_string(), value.to_string()));
        Ok(())
    })
}

/// Frees an options list. NULL is allowed and does nothing.
///
/// # Safety
/// `opts` is NULL or a live options list, not used again after this call.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_options_free(opts: *mut simd_sph_options) {
    if !opts.is_null() {
        // SAFETY: made by `Box::into_raw` in `simd_sph_options_new` and not
        // freed before (the caller's contract).
        drop(unsafe { Box::from_raw(opts) });
    }
}

/// Makes a simulation in `*out` from the caller's particles, which are
/// copied (the arrays may be freed after the call). Particle `i` of these
/// arrays is particle `i` of every later field read or write, whatever order
/// the library keeps them in.
///
/// * `dim`: 1, 2 or 3; `precision`: `SIMD_SPH_F32` or `SIMD_SPH_F64`.
/// * `pos`, `vel`: `n * dim` doubles, row-major (x0 y0 x1 y1 ... in 2D).
/// * `mass`, `u` (specific internal energy): `n` doubles each.
/// * `h`: `n` support radii (the kernel is zero beyond h), or NULL to
///   estimate them from the neighbour target and iterate.
/// * `box_lo`, `box_hi`: both NULL for open boundaries, or `dim` doubles
///   each for the periodic box [lo, hi).
/// * `opts`: options, or NULL for the defaults; not taken (free it).
///
/// On failure `*out` is NULL; a refused particle is named by its index in
/// these arrays (`SIMD_SPH_ERROR_INPUT`).
///
/// # Safety
/// Each pointer is NULL or points to as many readable doubles as said above;
/// `opts` is NULL or a live options list; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_create(
    dim: usize,
    precision: simd_sph_precision,
    n: usize,
    pos: *const f64,
    vel: *const f64,
    mass: *const f64,
    u: *const f64,
    h: *const f64,
    box_lo: *const f64,
    box_hi: *const f64,
    opts: *const simd_sph_options,
    out: *mut *mut simd_sph_sim,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: `out` is NULL (checked) or writable.
        unsafe {
            make(out, || {
                let precision = self::precision(precision)?;
                let nd = n.checked_mul(dim).ok_or_else(|| {
                    Error::argument(format!("`n` * `dim` = {n} * {dim} overflows"))
                })?;
                // SAFETY: each pointer is NULL (checked) or holds as many
                // doubles as documented (the caller's contract).
                let arrays = Arrays {
                    pos: doubles(pos, nd, "pos")?,
                    vel: doubles(vel, nd, "vel")?,
                    mass: doubles(mass, n, "mass")?,
                    u: doubles(u, n, "u")?,
                    h: if h.is_null() {
                        None
                    } else {
                        Some(doubles(h, n, "h")?)
                    },
                };
                let boundary = match (box_lo.is_null(), box_hi.is_null()) {
                    (true, true) => Boundary::Open,
                    (false, false) => Boundary::Periodic {
                        // SAFETY: non-NULL, `dim` doubles each (the contract).
                        lo: doubles(box_lo, dim, "box_lo")?,
                        hi: doubles(box_hi, dim, "box_hi")?,
                    },
                    _ => {
                        return Err(Error::argument(
                            "`box_lo` and `box_hi` must both be NULL (open) or both be given (periodic)",
                        ))
                    }
                };
                // SAFETY: NULL or a live options list (the contract).
                let options = option_pairs(opts);
                Sim::from_arrays(dim, precision, &arrays, &boundary, &options)
            })
        }
    })
}

/// Makes one of the library's named problems in `*out`, as the command
/// line's `simd-sph run NAME`: "sod", "sedov", "kh", "gresho", "noh",
/// "uniform". `opts` may also hold the problem's own options (`n`,
/// `lattice`, `energy`, `seed`, `jitter`) and is not taken (free it).
///
/// # Safety
/// `name` is NULL or NUL-terminated; `opts` is NULL or a live options list;
/// `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_create_problem(
    name: *const c_char,
    dim: usize,
    precision: simd_sph_precision,
    opts: *const simd_sph_options,
    out: *mut *mut simd_sph_sim,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: `out` NULL (checked) or writable; `name` NULL (checked) or
        // NUL-terminated; `opts` NULL or live (the caller's contract).
        unsafe {
            make(out, || {
                let name = text(name, "name")?;
                let precision = self::precision(precision)?;
                Sim::problem(name, dim, precision, &option_pairs(opts))
            })
        }
    })
}

/// Makes a simulation in `*out` from a checkpoint file written by
/// `simd_sph_save_checkpoint` (its dimension and precision come from the
/// file).
///
/// # Safety
/// `path` is NULL or NUL-terminated; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_load_checkpoint(
    path: *const c_char,
    out: *mut *mut simd_sph_sim,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: `out` NULL (checked) or writable; `path` NULL (checked) or
        // NUL-terminated.
        unsafe { make(out, || Sim::load_checkpoint(Path::new(text(path, "path")?))) }
    })
}

/// Frees a simulation. NULL is allowed and does nothing.
///
/// # Safety
/// `sim` is NULL or a live handle, not used again after this call.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_free(sim: *mut simd_sph_sim) {
    if sim.is_null() {
        return;
    }
    // A panic while dropping (a bug) must not unwind into C either.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: made by `Box::into_raw` in `make` and not freed before
        // (the caller's contract).
        drop(unsafe { Box::from_raw(sim) });
    }));
}

/// Writes a checkpoint of the whole state to `path`; loading it and stepping
/// on gives the same results as stepping on from here.
///
/// # Safety
/// `sim` is NULL or a live handle; `path` is NULL or NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_save_checkpoint(
    sim: *const simd_sph_sim,
    path: *const c_char,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated (the contract).
        let (sim, path) = unsafe { (sim_ref(sim)?, text(path, "path")?) };
        sim.save_checkpoint(Path::new(path))
    })
}

/// Writes a snapshot of the particles now to `path` in `format`: "csv",
/// "vtk" (or "hdf5" where the library was built with HDF5), or "" for the
/// one the extension names (.csv, .vtu, .hdf5/.h5).
///
/// # Safety
/// `sim` is NULL or a live handle; `path` and `format` are NULL or
/// NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_write_snapshot(
    sim: *const simd_sph_sim,
    path: *const c_char,
    format: *const c_char,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated (the contract).
        let (sim, path, format) =
            unsafe { (sim_ref(sim)?, text(path, "path")?, text(format, "format")?) };
        sim.write_snapshot(Path::new(path), format)
    })
}

/// Sets option `name` of a live simulation to `value` (the names of
/// `simd_sph_options_set`, less the problem-only ones); it takes effect from
/// the next step.
///
/// # Safety
/// `sim` is NULL or a live handle; `name` and `value` are NULL or
/// NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_set_option(
    sim: *mut simd_sph_sim,
    name: *const c_char,
    value: *const c_char,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated (the contract).
        let (sim, name, value) =
            unsafe { (sim_mut(sim)?, text(name, "name")?, text(value, "value")?) };
        sim.set_option(name, value)
    })
}

/// The current value of option `name` as text, NUL-terminated, in the
/// caller's `buf` of `capacity` bytes. `*needed` (if not NULL) receives the
/// length the text needs including its NUL; a `capacity` below that gives
/// `SIMD_SPH_ERROR_ARGUMENT` (call with `buf` NULL and `capacity` 0 to ask
/// for the length).
///
/// # Safety
/// `sim` is NULL or a live handle; `name` is NULL or NUL-terminated; `buf`
/// is NULL or has `capacity` writable bytes; `needed` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_get_option(
    sim: *const simd_sph_sim,
    name: *const c_char,
    buf: *mut c_char,
    capacity: usize,
    needed: *mut usize,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated (the contract).
        let (sim, name) = unsafe { (sim_ref(sim)?, text(name, "name")?) };
        let value = sim.option(name)?;
        let len = value.len() + 1;
        if !needed.is_null() {
            // SAFETY: non-NULL and writable (the contract).
            unsafe { needed.write(len) };
        }
        if capacity < len || buf.is_null() {
            return Err(Error::argument(format!(
                "the value of option {name:?} needs {len} bytes, `buf` has {capacity}{}",
                if buf.is_null() {
                    " (`buf` is NULL)"
                } else {
                    ""
                }
            )));
        }
        // SAFETY: `buf` has `capacity` >= `len` writable bytes (the contract).
        let out = unsafe { std::slice::from_raw_parts_mut(buf.cast::<u8>(), len) };
        out[..len - 1].copy_from_slice(value.as_bytes());
        out[len - 1] = 0;
        Ok(())
    })
}

/// The problem's customary end time in `*t_end` (a named problem or a
/// checkpoint of one), or NaN for a simulation made from arrays.
///
/// # Safety
/// `sim` is NULL or a live handle; `t_end` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_problem_end_time(
    sim: *const simd_sph_sim,
    t_end: *mut f64,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / writable (the contract).
        unsafe {
            let sim = sim_ref(sim)?;
            put(t_end, sim.problem_end_time().unwrap_or(f64::NAN), "t_end")
        }
    })
}

/// Takes one step (one sub-step with individual time steps). On
/// `SIMD_SPH_ERROR_FAILED` the state is the one before the step.
///
/// # Safety
/// `sim` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_step(sim: *mut simd_sph_sim) -> simd_sph_status {
    // SAFETY: NULL (checked) or live (the contract).
    entry(|| unsafe { sim_mut(sim) }?.step())
}

/// Steps until time `t_end`, ending with every particle synchronised at
/// `t_end` (the last step is shortened to land on it).
///
/// # Safety
/// `sim` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_run_until(sim: *mut simd_sph_sim, t_end: f64) -> simd_sph_status {
    // SAFETY: NULL (checked) or live (the contract).
    entry(|| unsafe { sim_mut(sim) }?.run_until(t_end))
}

/// The number of doubles per particle of field `name` in `*width`: `dim`
/// for "pos", "vel", "acc", "ext_acc"; 1 for "mass", "u", "h", "rho", "p",
/// "cs", "du_dt", "v_sig", "alpha", "omega".
///
/// # Safety
/// `sim` is NULL or a live handle; `name` is NULL or NUL-terminated;
/// `width` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_field_width(
    sim: *const simd_sph_sim,
    name: *const c_char,
    width: *mut usize,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated / writable.
        unsafe {
            let w = sim_ref(sim)?.field_width(text(name, "name")?)?;
            put(width, w, "width")
        }
    })
}

/// Copies field `name` into the caller's `out`, which holds exactly
/// `len = simd_sph_len() * width` doubles (`simd_sph_field_width`), in the
/// caller's original particle order (particle i of the creating arrays at
/// `out[i * width ...]`), row-major. A `len` that differs is
/// `SIMD_SPH_ERROR_ARGUMENT`.
///
/// # Safety
/// `sim` is NULL or a live handle; `name` is NULL or NUL-terminated; `out`
/// is NULL or has `len` writable doubles.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_read_field(
    sim: *const simd_sph_sim,
    name: *const c_char,
    out: *mut f64,
    len: usize,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated / `len` doubles.
        let (sim, name, out) = unsafe {
            (
                sim_ref(sim)?,
                text(name, "name")?,
                doubles_mut(out, len, "out")?,
            )
        };
        sim.read_field(name, out)
    })
}

/// Replaces field `name` ("pos", "vel", "mass", "u", "h", "ext_acc") with
/// the caller's `len` doubles, in the layout of `simd_sph_read_field`.
/// Allowed between steps, when every particle is synchronised (after
/// `simd_sph_run_until`, or any step with the global time step). "ext_acc"
/// is an external acceleration added to every particle's SPH acceleration
/// until changed.
///
/// # Safety
/// `sim` is NULL or a live handle; `name` is NULL or NUL-terminated; `data`
/// is NULL or has `len` readable doubles.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_write_field(
    sim: *mut simd_sph_sim,
    name: *const c_char,
    data: *const f64,
    len: usize,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated / `len` doubles.
        let (sim, name, data) = unsafe {
            (
                sim_mut(sim)?,
                text(name, "name")?,
                doubles(data, len, "data")?,
            )
        };
        sim.write_field(name, data)
    })
}

/// The conserved sums and the clock in `*out`.
///
/// # Safety
/// `sim` is NULL or a live handle; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_get_diagnostics(
    sim: *const simd_sph_sim,
    out: *mut simd_sph_diagnostics,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / writable (the contract).
        unsafe {
            let d = sim_ref(sim)?.diagnostics();
            let value = simd_sph_diagnostics {
                time: d.time,
                dt: d.dt,
                steps: d.steps,
                updates: d.updates,
                mass: d.mass,
                momentum: d.momentum,
                momentum_scale: d.momentum_scale,
                kinetic: d.kinetic,
                thermal: d.thermal,
                total: d.total,
            };
            put(out, value, "out")
        }
    })
}

/// The SPH interpolation sum_b m_b / rho_b A_b W(|x - r_b|, h_b) of the
/// scalar field `field` (width 1, e.g. "rho", "u", "p") at `n_points`
/// points (`points`: `n_points * dim` doubles, row-major) into `out`
/// (`n_points` doubles).
///
/// # Safety
/// `sim` is NULL or a live handle; `field` is NULL or NUL-terminated;
/// `points` and `out` are NULL or hold as many doubles as said above.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_interpolate(
    sim: *const simd_sph_sim,
    field: *const c_char,
    points: *const f64,
    n_points: usize,
    out: *mut f64,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / NUL-terminated (the contract).
        let (sim, field) = unsafe { (sim_ref(sim)?, text(field, "field")?) };
        let len = n_points
            .checked_mul(sim.dim())
            .ok_or_else(|| Error::argument(format!("`n_points` = {n_points} overflows")))?;
        // SAFETY: NULL (checked) or `len` / `n_points` doubles (the contract).
        let (points, out) = unsafe {
            (
                doubles(points, len, "points")?,
                doubles_mut(out, n_points, "out")?,
            )
        };
        let values = sim.interpolate(field, points)?;
        out.copy_from_slice(&values);
        Ok(())
    })
}

/// The number of particles in `*n`.
///
/// # Safety
/// `sim` is NULL or a live handle; `n` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_len(sim: *const simd_sph_sim, n: *mut usize) -> simd_sph_status {
    // SAFETY: NULL (checked) or live / writable (the contract).
    entry(|| unsafe { put(n, sim_ref(sim)?.len(), "n") })
}

/// The dimension (1, 2 or 3) in `*dim`.
///
/// # Safety
/// `sim` is NULL or a live handle; `dim` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_dim(
    sim: *const simd_sph_sim,
    dim: *mut usize,
) -> simd_sph_status {
    // SAFETY: NULL (checked) or live / writable (the contract).
    entry(|| unsafe { put(dim, sim_ref(sim)?.dim(), "dim") })
}

/// The precision (`SIMD_SPH_F32` or `SIMD_SPH_F64`) in `*precision`.
///
/// # Safety
/// `sim` is NULL or a live handle; `precision` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_get_precision(
    sim: *const simd_sph_sim,
    precision: *mut simd_sph_precision,
) -> simd_sph_status {
    entry(|| {
        // SAFETY: NULL (checked) or live / writable (the contract).
        unsafe {
            let p = match sim_ref(sim)?.precision() {
                Precision::F32 => SIMD_SPH_F32,
                Precision::F64 => SIMD_SPH_F64,
            };
            put(precision, p, "precision")
        }
    })
}

/// The simulation time in `*time`.
///
/// # Safety
/// `sim` is NULL or a live handle; `time` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_time(
    sim: *const simd_sph_sim,
    time: *mut f64,
) -> simd_sph_status {
    // SAFETY: NULL (checked) or live / writable (the contract).
    entry(|| unsafe { put(time, sim_ref(sim)?.time(), "time") })
}

/// The number of steps taken in `*steps`.
///
/// # Safety
/// `sim` is NULL or a live handle; `steps` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn simd_sph_steps(
    sim: *const simd_sph_sim,
    steps: *mut u64,
) -> simd_sph_status {
    // SAFETY: NULL (checked) or live / writable (the contract).
    entry(|| unsafe { put(steps, sim_ref(sim)?.steps(), "steps") })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message() -> String {
        // SAFETY: never NULL, valid until this thread's next call.
        unsafe { CStr::from_ptr(simd_sph_last_error()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn a_panic_becomes_internal_with_its_message() {
        let status = entry(|| panic!("a deliberate test panic"));
        assert_eq!(status, SIMD_SPH_ERROR_INTERNAL);
        assert!(
            message().contains("a deliberate test panic"),
            "{}",
            message()
        );
        let status = entry(|| std::panic::panic_any(42));
        assert_eq!(status, SIMD_SPH_ERROR_INTERNAL);
        assert!(message().contains("internal error"), "{}", message());
        assert_eq!(entry(|| Ok(())), SIMD_SPH_OK);
        assert_eq!(message(), "");
    }

    #[test]
    fn messages_with_nul_are_kept_whole() {
        let status = entry(|| Err(Error::argument("before\0after")));
        assert_eq!(status, SIMD_SPH_ERROR_ARGUMENT);
        assert!(message().starts_with("before") && message().ends_with("after"));
    }

    #[test]
    fn version_is_the_crates() {
        // SAFETY: a static NUL-terminated string.
        let v = unsafe { CStr::from_ptr(simd_sph_version()) };
        assert_eq!(v.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    }
}
