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
    /// The arrays of the requested size do not fit in the memory available; the message names
    /// the bytes needed. Checked before the allocation, so nothing aborts.
    OutOfMemory,
    /// The build lacks what the call needs (an MPI entry point in a build without the `mpi`
    /// feature).
    Unsupported,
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
    pub fn out_of_memory(msg: impl Into<String>) -> Self {
        Error {
            kind: ErrorKind::OutOfMemory,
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

/// Refuse anything not a finite, strictly positive normal number (subnormals and 0 refused).
pub fn check_normal_positive(name: &str, v: f64) -> Result<()> {
    check_positive(name, v)?;
    if v.is_normal() {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "{name} = {v:e} is subnormal (below {:e}): too small to compute with",
            f64::MIN_POSITIVE
        )))
    }
}

/// A derived quantity (a mass, a stiffness, a time step) that must come out finite, > 0 and
/// normal: Err(InvalidArgument) naming what came out wrong and from what (`from`).
pub fn check_derived(name: &str, v: f64, from: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 && v.is_normal() {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "{name} comes out as {v:e} from {from}; it must be finite, > 0 and not subnormal"
        )))
    }
}

/// Memory the process can still get (bytes): MemAvailable + SwapFree of /proc/meminfo, None
/// where that cannot be read (then only the fallible allocation guards).
fn available_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let field = |name: &str| -> Option<u128> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        let kb: u128 = line[name.len()..]
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()?;
        Some(kb * 1024)
    };
    Some(field("MemAvailable:")? + field("SwapFree:").unwrap_or(0))
}

/// Refuse, before allocating, `bytes` of arrays for `what` that do not fit in the memory
/// available (Err(OutOfMemory) naming the bytes needed and available), so that a size the
/// machine cannot hold fails with a status instead of aborting the process.
pub fn check_memory(what: &str, bytes: u128) -> Result<()> {
    let too_big = |avail: &str| {
        Error::out_of_memory(format!(
            "{what} needs about {bytes} bytes ({:.3} GB) of memory{avail}",
            bytes as f64 / 1e9
        ))
    };
    if bytes > isize::MAX as u128 {
        return Err(too_big(", more than an address space holds"));
    }
    match available_memory() {
        Some(avail) if bytes > avail => Err(too_big(&format!(
            ", more than the {avail} bytes ({:.3} GB) available",
            avail as f64 / 1e9
        ))),
        _ => Ok(()),
    }
}

/// An empty vector with room for exactly `n` elements, or Err(OutOfMemory) naming the bytes
/// (fallible allocation: the process is not aborted when the allocator says no).
pub fn try_vec<T>(n: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        Error::out_of_memory(format!(
            "cannot allocate {} bytes for {what} ({n} elements)",
            n as u128 * std::mem::size_of::<T>() as u128
        ))
    })?;
    Ok(v)
}

/// `n` copies of `x` in a vector allocated fallibly (see [`try_vec`]).
pub fn try_filled<T: Clone>(x: T, n: usize, what: &str) -> Result<Vec<T>> {
    let mut v = try_vec(n, what)?;
    v.resize(n, x);
    Ok(v)
}
