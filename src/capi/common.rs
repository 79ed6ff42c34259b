//! Library-wide C entry points: versions, status strings, the per-thread last error.

use super::{dlsm_status, CEnum, LAST_ERROR};
use std::os::raw::c_char;

/// Major version of the library this header belongs to; `dlsm_version()` returns
/// major*10000 + minor*100 + patch of the library actually loaded.
pub const DLSM_VERSION_MAJOR: u32 = 0;
/// Minor version of the library this header belongs to (see `DLSM_VERSION_MAJOR`).
pub const DLSM_VERSION_MINOR: u32 = 1;
/// Patch version of the library this header belongs to (see `DLSM_VERSION_MAJOR`).
pub const DLSM_VERSION_PATCH: u32 = 0;
/// ABI version of this header: raised whenever a change breaks binary compatibility (the
/// conventions of ABI 2 and every change from ABI 1: `CHANGELOG.md`). A host compares it with
/// `dlsm_abi_version()`, the ABI of the library actually loaded.
pub const DLSM_ABI_VERSION: u32 = 2;

/// Runtime library version as major*10000 + minor*100 + patch.
/// Compare with the header macros to detect a header/library mismatch. Thread-safe, no check,
/// no cost.
#[no_mangle]
pub extern "C" fn dlsm_version() -> u32 {
    DLSM_VERSION_MAJOR * 10000 + DLSM_VERSION_MINOR * 100 + DLSM_VERSION_PATCH
}

/// Runtime ABI version of the loaded library (2 for this header); equal to the header's
/// `DLSM_ABI_VERSION` when header and library match. Thread-safe, no check, no cost.
#[no_mangle]
pub extern "C" fn dlsm_abi_version() -> u32 {
    DLSM_ABI_VERSION
}

/// A static, NUL-terminated name for a status code: any `int32_t` value is accepted (an
/// unknown one gives "unknown status"). Never NULL, never to be freed. Thread-safe.
#[no_mangle]
pub extern "C" fn dlsm_status_str(status: i32) -> *const c_char {
    use dlsm_status::*;
    let s: &'static [u8] = match dlsm_status::from_i32(status) {
        Some(DLSM_STATUS_OK) => b"ok\0",
        Some(DLSM_STATUS_NULL_ARGUMENT) => b"null argument\0",
        Some(DLSM_STATUS_INVALID_ARGUMENT) => b"invalid argument\0",
        Some(DLSM_STATUS_BUFFER_TOO_SMALL) => b"buffer too small\0",
        Some(DLSM_STATUS_INVALID_STATE) => b"invalid state\0",
        Some(DLSM_STATUS_NUMERICAL) => b"numerical failure\0",
        Some(DLSM_STATUS_INTERNAL) => b"internal error\0",
        Some(DLSM_STATUS_OUT_OF_MEMORY) => b"out of memory\0",
        Some(DLSM_STATUS_UNSUPPORTED) => b"unsupported by this build\0",
        None => b"unknown status\0",
    };
    s.as_ptr() as *const c_char
}

/// Copy the calling thread's last error message (empty after a successful call) into
/// `buf[capacity]` (bytes).
///
/// Two-call pattern: `*needed` (required) receives the size in bytes including the final NUL.
/// `buf` may be NULL only when `capacity` is 0; with `capacity < *needed` nothing is copied and
/// `DLSM_STATUS_BUFFER_TOO_SMALL` is returned. A NULL `needed`, or a NULL `buf` with a
/// non-zero `capacity`, returns DLSM_STATUS_NULL_ARGUMENT. This function never changes the
/// last error (not even when it refuses its arguments). The message is per thread: it
/// describes the last dlsm call made on this thread.
#[no_mangle]
#[allow(clippy::missing_safety_doc)] // The pointer contract is the C documentation above.
pub unsafe extern "C" fn dlsm_last_error_message(
    buf: *mut c_char,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    let r = std::panic::catch_unwind(|| {
        LAST_ERROR.with(|e| {
            let e = e.borrow();
            let need = e.len() + 1;
            if needed.is_null() || (buf.is_null() && capacity > 0) {
                return dlsm_status::DLSM_STATUS_NULL_ARGUMENT;
            }
            *needed = need;
            if capacity < need {
                return dlsm_status::DLSM_STATUS_BUFFER_TOO_SMALL;
            }
            std::ptr::copy_nonoverlapping(e.as_ptr(), buf as *mut u8, e.len());
            *buf.add(e.len()) = 0;
            dlsm_status::DLSM_STATUS_OK
        })
    });
    r.unwrap_or(dlsm_status::DLSM_STATUS_INTERNAL)
}
