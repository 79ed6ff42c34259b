//! The C ABI: a thin layer over the Rust API. No physics lives here.
//!
//! Every exported function catches panics, checks its pointers and arguments, returns a
//! `dlsm_status` and leaves a per-thread message readable with `dlsm_last_error_message`.

use crate::error::{Error, ErrorKind};
use std::cell::RefCell;

pub mod common;
pub mod fracture;
pub mod lattice;
pub mod law;
pub mod plate;
pub mod scene;

/// Status returned by every dlsm function except `_free` and the version queries.
/// Values are explicit and never reused.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_status {
    /// Success.
    DLSM_STATUS_OK = 0,
    /// A required pointer argument was NULL.
    DLSM_STATUS_NULL_ARGUMENT = 1,
    /// An argument was out of range, NaN/Inf or inconsistent.
    DLSM_STATUS_INVALID_ARGUMENT = 2,
    /// A caller buffer was too small; the message and the `*_needed` out-parameter give the size.
    DLSM_STATUS_BUFFER_TOO_SMALL = 3,
    /// The call is not valid in the object's current state.
    DLSM_STATUS_INVALID_STATE = 4,
    /// Numerical failure: instability detected, non-finite values, solver did not converge.
    DLSM_STATUS_NUMERICAL = 5,
    /// A bug inside dlsm (a caught panic). The message carries the panic text.
    DLSM_STATUS_INTERNAL = 6,
}

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

pub(crate) fn set_last_error(msg: &str) {
    LAST_ERROR.with(|e| {
        let mut e = e.borrow_mut();
        e.clear();
        e.push_str(msg);
    });
}

pub(crate) fn status_of(err: &Error) -> dlsm_status {
    match err.kind {
        ErrorKind::InvalidArgument => dlsm_status::DLSM_STATUS_INVALID_ARGUMENT,
        ErrorKind::BufferTooSmall => dlsm_status::DLSM_STATUS_BUFFER_TOO_SMALL,
        ErrorKind::InvalidState => dlsm_status::DLSM_STATUS_INVALID_STATE,
        ErrorKind::Numerical => dlsm_status::DLSM_STATUS_NUMERICAL,
    }
}

/// Internal error type of the C layer: a Rust error, or a NULL pointer named by argument.
pub(crate) enum FfiError {
    Null(&'static str),
    Rust(Error),
}

impl From<Error> for FfiError {
    fn from(e: Error) -> Self {
        FfiError::Rust(e)
    }
}

/// Run `body` behind the panic boundary and turn its outcome into a status + last-error message.
pub(crate) fn boundary<F>(fname: &str, body: F) -> dlsm_status
where
    F: FnOnce() -> Result<(), FfiError>,
{
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)) {
        Ok(Ok(())) => {
            set_last_error("");
            dlsm_status::DLSM_STATUS_OK
        }
        Ok(Err(FfiError::Null(arg))) => {
            set_last_error(&format!("{fname}: argument `{arg}` is NULL"));
            dlsm_status::DLSM_STATUS_NULL_ARGUMENT
        }
        Ok(Err(FfiError::Rust(e))) => {
            set_last_error(&format!("{fname}: {}", e.message));
            status_of(&e)
        }
        Err(payload) => {
            let text = if let Some(s) = payload.downcast_ref::<&str>() {
                (*s).to_string()
            } else if let Some(s) = payload.downcast_ref::<String>() {
                s.clone()
            } else {
                "unknown panic".to_string()
            };
            set_last_error(&format!("{fname}: internal error (panic): {text}"));
            dlsm_status::DLSM_STATUS_INTERNAL
        }
    }
}

/// Turn a possibly-NULL const pointer into a reference, naming the argument on failure.
pub(crate) unsafe fn deref<'a, T>(p: *const T, name: &'static str) -> Result<&'a T, FfiError> {
    if p.is_null() {
        Err(FfiError::Null(name))
    } else {
        Ok(&*p)
    }
}

/// Turn a possibly-NULL mut pointer into a mutable reference, naming the argument on failure.
pub(crate) unsafe fn deref_mut<'a, T>(
    p: *mut T,
    name: &'static str,
) -> Result<&'a mut T, FfiError> {
    if p.is_null() {
        Err(FfiError::Null(name))
    } else {
        Ok(&mut *p)
    }
}

/// A caller array of `len` elements as a slice. NULL is allowed only when `len == 0`.
pub(crate) unsafe fn slice<'a, T>(
    p: *const T,
    len: usize,
    name: &'static str,
) -> Result<&'a [T], FfiError> {
    if len == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(FfiError::Null(name));
    }
    Ok(std::slice::from_raw_parts(p, len))
}

/// A caller output array of `len` elements. NULL is allowed only when `len == 0`.
pub(crate) unsafe fn slice_mut<'a, T>(
    p: *mut T,
    len: usize,
    name: &'static str,
) -> Result<&'a mut [T], FfiError> {
    if len == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(FfiError::Null(name));
    }
    Ok(std::slice::from_raw_parts_mut(p, len))
}

/// Write `v` through `p` unless `p` is NULL (an output the caller does not want).
pub(crate) unsafe fn put<T>(p: *mut T, v: T) {
    if !p.is_null() {
        *p = v;
    }
}

/// A caller's on/off or yes/no flag (any integer type): 0 or 1, nothing else.
pub(crate) fn flag_of(name: &str, v: impl Into<i64>) -> Result<bool, FfiError> {
    match v.into() {
        0 => Ok(false),
        1 => Ok(true),
        v => Err(Error::invalid(format!("{name} = {v} must be 0 or 1")).into()),
    }
}

/// Check a caller capacity against what is needed; write the need to `needed` when given.
pub(crate) fn check_capacity(name: &str, capacity: usize, need: usize) -> Result<(), FfiError> {
    if capacity < need {
        Err(FfiError::Rust(Error::buffer(format!(
            "buffer `{name}` holds {capacity} elements but {need} are needed"
        ))))
    } else {
        Ok(())
    }
}
