//! The one error type of the library: every variant names what is wrong.

use std::fmt;

/// Everything the library can refuse. Particle errors carry the particle's
/// stable `id` (the index changes with every Morton reordering) and its
/// current index, the field and the offending value.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A field value that is NaN, infinite, or outside its allowed range.
    InvalidValue {
        /// Stable particle id.
        id: u64,
        /// Index in the current order.
        index: usize,
        /// Field name, e.g. "mass", "u", "h", "x".
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the value should be, e.g. "finite", "positive".
        expected: &'static str,
    },
    /// A particle outside a periodic box.
    OutsideBox {
        /// Stable particle id.
        id: u64,
        /// Index in the current order.
        index: usize,
        /// Axis (0 = x).
        axis: usize,
        /// The coordinate.
        value: f64,
        /// Box lower edge on that axis.
        lo: f64,
        /// Box upper edge on that axis.
        hi: f64,
    },
    /// No particles at all.
    Empty,
    /// Arrays given together with different lengths.
    LengthMismatch {
        /// Field name.
        field: &'static str,
        /// Expected length (the number of particles).
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// A configuration or set-up parameter that cannot work.
    InvalidConfig {
        /// Parameter name.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// Why it is refused.
        reason: String,
    },
    /// A smoothing length grew larger than half a periodic box, so a particle
    /// would see its own periodic image.
    SupportTooLarge {
        /// Stable particle id.
        id: u64,
        /// Index in the current order.
        index: usize,
        /// Its support radius h.
        h: f64,
        /// The largest allowed h (half the shortest periodic box length).
        limit: f64,
    },
    /// A position, velocity, h, rho or u is NaN or infinite: found at the
    /// end of the step that produced it, or at the start of a step when
    /// it was put in between steps.
    NonFinite {
        /// That step (1 = the first step).
        step: u64,
        /// The simulation time when it was found.
        time: f64,
        /// Stable particle id.
        id: u64,
        /// Index in the current order.
        index: usize,
        /// Field name, e.g. "x", "vy", "h", "rho", "u".
        field: &'static str,
        /// The value (NaN or infinite).
        value: f64,
    },
    /// The smoothing-length iteration did not converge.
    NotConverged {
        /// Stable particle id.
        id: u64,
        /// Index in the current order.
        index: usize,
        /// Last h.
        h: f64,
        /// Iterations done.
        iterations: usize,
    },
    /// Another rank of a distributed run failed (`comm::agree`): its
    /// error's message, so every rank stops with it.
    OnRank {
        /// The rank that failed (the lowest, if several did).
        rank: usize,
        /// Its error, as text.
        message: String,
    },
}

impl Error {
    /// The error with its particle index (if it names one) mapped by `f`:
    /// a rank's local index to the whole run's.
    pub fn map_index(mut self, f: impl FnOnce(usize) -> usize) -> Self {
        match &mut self {
            Error::InvalidValue { index, .. }
            | Error::OutsideBox { index, .. }
            | Error::SupportTooLarge { index, .. }
            | Error::NonFinite { index, .. }
            | Error::NotConverged { index, .. } => *index = f(*index),
            _ => {}
        }
        self
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidValue { id, index, field, value, expected } => write!(
                f,
                "particle id {id} (index {index}): field `{field}` = {value} but must be {expected}"
            ),
            Error::OutsideBox { id, index, axis, value, lo, hi } => write!(
                f,
                "particle id {id} (index {index}): coordinate {} = {value} is outside the periodic box [{lo}, {hi})",
                ["x", "y", "z"][(*axis).min(2)]
            ),
            Error::Empty => write!(f, "the particle set is empty"),
            Error::LengthMismatch { field, expected, found } => write!(
                f,
                "field `{field}` has {found} values but there are {expected} particles"
            ),
            Error::InvalidConfig { name, value, reason } => {
                write!(f, "parameter `{name}` = {value}: {reason}")
            }
            Error::SupportTooLarge { id, index, h, limit } => write!(
                f,
                "particle id {id} (index {index}): support radius h = {h} exceeds half the periodic box ({limit}); use more particles or a larger box"
            ),
            Error::NonFinite { step, time, id, index, field, value } => write!(
                f,
                "step {step} (t = {time}): particle id {id} (index {index}): field `{field}` became {value}"
            ),
            Error::NotConverged { id, index, h, iterations } => write!(
                f,
                "particle id {id} (index {index}): smoothing length did not converge after {iterations} iterations (h = {h})"
            ),
            Error::OnRank { rank, message } => write!(f, "rank {rank}: {message}"),
        }
    }
}

impl std::error::Error for Error {}

/// Result with the library's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
