//! The native module `simd_sph._native`: a thin PyO3 layer over the
//! `simd-sph-embed` facade. It converts between numpy arrays and the
//! facade's flat `f64` slices, maps the facade's errors to `simd_sph.Error`
//! and releases the GIL while the library computes. Everything else (shape
//! checks with the argument's name, keyword options, callbacks, docstrings)
//! is in the Python package `simd_sph` (python/simd_sph/__init__.py), and the
//! physics, the options and the particle order are the facade's.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use simd_sph_embed::{Arrays, Boundary, ErrorKind, Precision, Sim as Facade};

create_exception!(
    _native,
    Error,
    PyValueError,
    "An error of simd-sph: a bad argument or input, a failed step, a file \
     that could not be read or written. `str(e)` is the library's message, \
     `e.kind` one of 'argument', 'input', 'failed', 'io', 'internal'."
);

/// The facade's error kind as the text of `Error.kind`.
fn kind_name(kind: ErrorKind) -> &'static str {
    match kind {
        ErrorKind::Argument => "argument",
        ErrorKind::Input => "input",
        ErrorKind::Failed => "failed",
        ErrorKind::Io => "io",
        ErrorKind::Internal => "internal",
    }
}

/// A facade error as a `simd_sph.Error` carrying the library's message.
fn to_py(py: Python<'_>, e: simd_sph_embed::Error) -> PyErr {
    let err = Error::new_err(e.message);
    // Setting an attribute on a fresh exception instance cannot fail in
    // practice; if it did, the error still carries the message.
    let _ = err.value(py).setattr("kind", kind_name(e.kind));
    err
}

/// Runs a facade call, turning a panic (a bug in the library) into an
/// error of kind internal, as the C ABI does, rather than PyO3's
/// `PanicException` (a `BaseException` that `except Exception` misses).
/// After one, the simulation's state is not to be trusted.
fn guarded<T>(call: impl FnOnce() -> simd_sph_embed::Result<T>) -> simd_sph_embed::Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(call)).unwrap_or_else(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        Err(simd_sph_embed::Error {
            kind: ErrorKind::Internal,
            message: format!(
                "internal error (a bug in simd-sph; the simulation may be broken): {what}"
            ),
        })
    })
}

/// A plain argument error raised by the binding itself.
fn argument(message: String) -> PyErr {
    Python::attach(|py| {
        to_py(
            py,
            simd_sph_embed::Error {
                kind: ErrorKind::Argument,
                message,
            },
        )
    })
}

fn precision(py: Python<'_>, text: &str) -> PyResult<Precision> {
    text.parse::<Precision>().map_err(|e| to_py(py, e))
}

fn slice<'a>(name: &str, array: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    array
        .as_slice()
        .map_err(|_| argument(format!("{name} must be a contiguous float64 array")))
}

/// One simulation of the facade (`Send` and `Sync`). Stepping takes
/// `&mut self` and runs with the GIL released: another thread touching the
/// same object meanwhile gets PyO3's "already borrowed" error, never a data
/// race.
#[pyclass(module = "simd_sph._native", name = "Sim")]
struct Sim {
    inner: Facade,
}

impl Sim {
    fn new(inner: Facade) -> Self {
        Sim { inner }
    }
}

/// Options as (name, text) pairs, the form the facade takes.
fn options(pairs: &[(String, String)]) -> Vec<(&str, &str)> {
    pairs
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect()
}

#[pymethods]
impl Sim {
    /// Sim.from_arrays(dim, precision, pos, vel, mass, u, h, lo, hi, options)
    /// pos, vel: flat row-major float64 (n*dim); mass, u, h: n values;
    /// lo, hi: None (open) or dim values each (periodic box).
    #[staticmethod]
    #[pyo3(signature = (dim, precision, pos, vel, mass, u, h, lo, hi, options))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        py: Python<'_>,
        dim: usize,
        precision: &str,
        pos: PyReadonlyArray1<'_, f64>,
        vel: PyReadonlyArray1<'_, f64>,
        mass: PyReadonlyArray1<'_, f64>,
        u: PyReadonlyArray1<'_, f64>,
        h: Option<PyReadonlyArray1<'_, f64>>,
        lo: Option<Vec<f64>>,
        hi: Option<Vec<f64>>,
        options: Vec<(String, String)>,
    ) -> PyResult<Self> {
        let precision = self::precision(py, precision)?;
        let arrays = Arrays {
            pos: slice("pos", &pos)?,
            vel: slice("vel", &vel)?,
            mass: slice("mass", &mass)?,
            u: slice("u", &u)?,
            h: h.as_ref().map(|h| slice("h", h)).transpose()?,
        };
        let boundary = match (&lo, &hi) {
            (Some(lo), Some(hi)) => Boundary::Periodic { lo, hi },
            (None, None) => Boundary::Open,
            _ => return Err(argument("lo and hi go together".into())),
        };
        // The GIL stays held: the slices borrow numpy memory that another
        // Python thread could write to meanwhile. The facade copies them.
        guarded(|| {
            Facade::from_arrays(dim, precision, &arrays, &boundary, &self::options(&options))
        })
        .map(Sim::new)
        .map_err(|e| to_py(py, e))
    }

    /// Sim.problem(name, dim, precision, options): a named problem of
    /// `simd-sph run` (sod, sedov, kh, gresho, noh, uniform).
    #[staticmethod]
    fn problem(
        py: Python<'_>,
        name: &str,
        dim: usize,
        precision: &str,
        options: Vec<(String, String)>,
    ) -> PyResult<Self> {
        let precision = self::precision(py, precision)?;
        let options = self::options(&options);
        py.detach(|| guarded(|| Facade::problem(name, dim, precision, &options)))
            .map(Sim::new)
            .map_err(|e| to_py(py, e))
    }

    /// Sim.load_checkpoint(path): dimension and precision from the file.
    #[staticmethod]
    fn load_checkpoint(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| guarded(|| Facade::load_checkpoint(&path)))
            .map(Sim::new)
            .map_err(|e| to_py(py, e))
    }

    fn save_checkpoint(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let sim = &self.inner;
        py.detach(|| guarded(|| sim.save_checkpoint(&path)))
            .map_err(|e| to_py(py, e))
    }

    fn write_snapshot(&self, py: Python<'_>, path: PathBuf, format: &str) -> PyResult<()> {
        let sim = &self.inner;
        py.detach(|| guarded(|| sim.write_snapshot(&path, format)))
            .map_err(|e| to_py(py, e))
    }

    fn problem_end_time(&self) -> Option<f64> {
        self.inner.problem_end_time()
    }

    fn set_option(&mut self, py: Python<'_>, name: &str, value: &str) -> PyResult<()> {
        guarded(|| self.inner.set_option(name, value)).map_err(|e| to_py(py, e))
    }

    fn option(&self, py: Python<'_>, name: &str) -> PyResult<String> {
        self.inner.option(name).map_err(|e| to_py(py, e))
    }

    #[staticmethod]
    fn option_names() -> Vec<&'static str> {
        Facade::option_names().to_vec()
    }

    #[staticmethod]
    fn field_names() -> Vec<&'static str> {
        Facade::field_names().to_vec()
    }

    fn field_width(&self, py: Python<'_>, name: &str) -> PyResult<usize> {
        self.inner.field_width(name).map_err(|e| to_py(py, e))
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn precision(&self) -> String {
        self.inner.precision().to_string()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    #[getter]
    fn steps(&self) -> u64 {
        self.inner.steps()
    }

    #[getter]
    fn updates(&self) -> u64 {
        self.inner.updates()
    }

    /// One step (with time bins: one sub-step), the GIL released.
    fn step(&mut self, py: Python<'_>) -> PyResult<()> {
        let sim = &mut self.inner;
        py.detach(|| guarded(|| sim.step()))
            .map_err(|e| to_py(py, e))
    }

    /// Steps to `t_end`, every particle synchronised there; the GIL released.
    fn run_until(&mut self, py: Python<'_>, t_end: f64) -> PyResult<()> {
        let sim = &mut self.inner;
        py.detach(|| guarded(|| sim.run_until(t_end)))
            .map_err(|e| to_py(py, e))
    }

    /// A field in the caller's order as a new flat float64 array of
    /// n*width values (row-major), filled by the facade in place.
    fn read<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let sim = &self.inner;
        let width = sim.field_width(name).map_err(|e| to_py(py, e))?;
        let array = PyArray1::<f64>::zeros(py, sim.len() * width, false);
        {
            let mut out = array.readwrite();
            let out = out
                .as_slice_mut()
                .map_err(|_| argument("a fresh array is contiguous".into()))?;
            guarded(|| sim.read_field(name, out)).map_err(|e| to_py(py, e))?;
        }
        Ok(array)
    }

    /// Writes a field from flat row-major float64 data (n*width values).
    fn write(
        &mut self,
        py: Python<'_>,
        name: &str,
        data: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let data = slice(name, &data)?;
        guarded(|| self.inner.write_field(name, data)).map_err(|e| to_py(py, e))
    }

    /// The facade's diagnostics as a dict.
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (d, dim) = {
            let sim = &self.inner;
            (sim.diagnostics(), sim.dim())
        };
        let dict = PyDict::new(py);
        dict.set_item("time", d.time)?;
        dict.set_item("dt", d.dt)?;
        dict.set_item("steps", d.steps)?;
        dict.set_item("updates", d.updates)?;
        dict.set_item("mass", d.mass)?;
        dict.set_item("momentum", d.momentum[..dim].to_vec())?;
        dict.set_item("momentum_scale", d.momentum_scale)?;
        dict.set_item("kinetic", d.kinetic)?;
        dict.set_item("thermal", d.thermal)?;
        dict.set_item("total", d.total)?;
        Ok(dict)
    }

    /// SPH interpolation of a scalar field at m points (flat, m*dim values).
    fn interpolate<'py>(
        &self,
        py: Python<'py>,
        field: &str,
        points: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let points = slice("points", &points)?;
        let values = guarded(|| self.inner.interpolate(field, points)).map_err(|e| to_py(py, e))?;
        Ok(PyArray1::from_vec(py, values))
    }
}

/// simd_sph._native: the compiled part of simd_sph (use simd_sph instead).
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sim>()?;
    m.add("Error", m.py().get_type::<Error>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
