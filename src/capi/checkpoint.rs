//! C API of checkpoint and restart (`crate::model::checkpoint`): save a lattice's complete
//! state to a file or a caller's buffer, and make a new lattice from one. A lattice loaded
//! from a checkpoint continues exactly as the saved one would have, at any thread count.

// The pointer contracts are stated in each function's C documentation (cbindgen copies it).
#![allow(clippy::missing_safety_doc)]

use super::lattice::{dlsm_lattice, model};
use super::{deref, deref_mut, dlsm_status, give, slice, two_call, FfiError};
use crate::error::Error;
use crate::model::Model;
use std::ffi::{c_char, CStr};
use std::path::PathBuf;

/// A caller's NUL-terminated path (bytes as given on Unix; UTF-8 elsewhere).
pub(crate) unsafe fn path_of(p: *const c_char) -> Result<PathBuf, FfiError> {
    let s = CStr::from_ptr(deref(p, "path")?);
    if s.is_empty() {
        return Err(Error::invalid("path is empty").into());
    }
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        Ok(PathBuf::from(std::ffi::OsStr::from_bytes(s.to_bytes())))
    }
    #[cfg(not(unix))]
    {
        s.to_str()
            .map(PathBuf::from)
            .map_err(|_| Error::invalid("path is not UTF-8").into())
    }
}

/// Save the complete state of `lat` to the file `path` (a NUL-terminated path): geometry and
/// cuts, material and springs, the law and every bond's history, breakable and broken flags,
/// the strain fit's weights, boundary conditions, external forces, damping, the rules, time
/// step, time, step count, energy accounts, the broken-bond log and the thread count
/// (docs/c-api.md, "Checkpoint and restart", has the format).
///
/// Atomic: the checkpoint is written to a temporary file in the same directory, flushed to the
/// disk and renamed over `path`, so `path` holds either its previous content or the whole new
/// checkpoint, even if the process dies meanwhile. A file that cannot be written returns
/// DLSM_STATUS_INVALID_ARGUMENT with the system's reason in the message. `lat` is not changed.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_save(
    lat: *const dlsm_lattice,
    path: *const c_char,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let path = path_of(path)?;
        m.save_checkpoint(&path)?;
        Ok(())
    })
}

/// Make a new lattice from the checkpoint file `path` (written by `dlsm_lattice_save` or the
/// bytes of `dlsm_lattice_save_to_buffer`). The lattice continues bit for bit as the saved one
/// would have; its thread count is the saved one (change it with `dlsm_lattice_set_threads`:
/// results do not depend on it). The number of broken-bond records a host has read (the
/// `first` of `dlsm_lattice_broken_bonds`) stays valid.
///
/// A file that is not a valid checkpoint returns DLSM_STATUS_INVALID_ARGUMENT with a message
/// saying what is wrong: a bad magic number, format version N unsupported, the other byte
/// order, truncated at byte K, a checksum mismatch, or a field inconsistent with the lattice.
/// On success `*out` receives a new lattice (free with `dlsm_lattice_free`); on failure `*out`
/// is untouched.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_load(
    path: *const c_char,
    out: *mut *mut dlsm_lattice,
) -> dlsm_status {
    export!({
        let path = path_of(path)?;
        let out = deref_mut(out, "out")?;
        let inner = Model::load_checkpoint(&path)?;
        give(out, dlsm_lattice { inner });
        Ok(())
    })
}

/// Write the checkpoint of `lat` (the bytes `dlsm_lattice_save` writes to a file) into
/// `buf[capacity]` (bytes).
///
/// Two-call pattern: `*needed` (required) receives the checkpoint's size in bytes; with
/// `capacity < *needed` nothing is written to `buf` and DLSM_STATUS_BUFFER_TOO_SMALL is
/// returned with a message giving the size needed. `buf` may be NULL only when `capacity` is 0.
/// `lat` is not changed. Cost: each call, the sizing one included, encodes the whole state in
/// memory (a temporary copy of the checkpoint's size) and checksums it.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_save_to_buffer(
    lat: *const dlsm_lattice,
    buf: *mut u8,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        if needed.is_null() {
            return Err(FfiError::Null("needed"));
        }
        let bytes = m.checkpoint_bytes();
        two_call(buf, capacity, needed, bytes.len(), "buf")?.copy_from_slice(&bytes);
        Ok(())
    })
}

/// Make a new lattice from the checkpoint in `buf[len]` (bytes, as written by
/// `dlsm_lattice_save_to_buffer` or read from a `dlsm_lattice_save` file). Refusals and
/// messages as for `dlsm_lattice_load`; `buf` may be NULL only when `len` is 0 (then refused as
/// truncated). On success `*out` receives a new lattice (free with `dlsm_lattice_free`); on
/// failure `*out` is untouched.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_load_from_buffer(
    buf: *const u8,
    len: usize,
    out: *mut *mut dlsm_lattice,
) -> dlsm_status {
    export!({
        let bytes = slice(buf, len, "buf")?;
        let out = deref_mut(out, "out")?;
        let inner = Model::from_checkpoint_bytes(bytes)?;
        give(out, dlsm_lattice { inner });
        Ok(())
    })
}
