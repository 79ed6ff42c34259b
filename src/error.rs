//! One error type for the whole Rust API. The C layer maps `ErrorKind` onto `dlsm_status`.

use std::fmt;

/// What went wrong, coarse enough for a C status code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// An argument is out of range, NaN/Inf, or inconsistent with another.
    InvalidArgument,
    /// A caller buffer is too small; the message states the size needed.
    BufferTooSmall,
    /// The call is valid but not in the object's current state (out of order).
    InvalidState,
    /// The numerics failed: instability, non-finite values, a solver that did not converge.
    Numerical,
}

/// An error with a readable message.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    pub kind: ErrorKind,
    pub message: String,
}

impl Error {
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error {
            kind: ErrorKind::InvalidArgument,
            message: msg.into(),
        }
    }
    pub fn state(msg: impl Into<String>) -> Self {
        Error {
            kind: ErrorKind::InvalidState,
            message: msg.into(),
        }
    }
    pub fn numerical(msg: impl Into<String>) -> Self {
        Error {
            kind: ErrorKind::Numerical,
            message: msg.into(),
        }
    }
    pub fn buffer(msg: impl Into<String>) -> Self {
        Error {
            kind: ErrorKind::BufferTooSmall,
            message: msg.into(),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;

/// Refuse NaN/Inf with a message naming the argument.
pub fn check_finite(name: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(format!("{name} must be finite, got {v}")))
    }
}

/// Refuse anything not finite and strictly positive.
pub fn check_positive(name: &str, v: f64) -> Result<()> {
    check_finite(name, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(format!("{name} must be > 0, got {v}")))
    }
}
