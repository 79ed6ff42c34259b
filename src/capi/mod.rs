//! The C ABI: a thin layer over the Rust API. No physics lives here.
//!
//! Every exported function catches panics, checks its pointers and arguments, returns a
//! `dlsm_status` and leaves a per-thread message readable with `dlsm_last_error_message`.

use crate::error::{Error, ErrorKind};
use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Once;

/// The body of an exported function, run behind [`boundary`] under the function's own name.
///
/// `export!({ ...; Ok(()) })` is `boundary(<name>, || { ...; Ok(()) })`, where `<name>` is the
/// name of the function the macro is expanded in (its `#[no_mangle]` C name), found from the
/// type name of a nested item and computed only when a message needs it. The signature and its
/// doc comment stay ordinary items, which is what cbindgen reads.
macro_rules! export {
    ($body:block) => {
        $crate::capi::boundary(
            || {
                fn here() {}
                $crate::capi::export_name(::std::any::type_name_of_val(&here))
            },
            || $body,
        )
    };
}

/// A C enum's conversions: the `int32_t` a C function takes to the C enum (refusing other
/// values with one message), and the C enum to the Rust enum (`=>`) or both ways (`<=>`).
///
/// The C enum itself stays a literal `#[repr(i32)]` item for cbindgen; the macro only lists its
/// variants, and a variant it does not list fails to compile (the generated matches are
/// exhaustive on both enums).
///
/// ```ignore
/// c_enum!(dlsm_axis { DLSM_AXIS_X, DLSM_AXIS_Y, DLSM_AXIS_Z });
/// c_enum!(dlsm_alpha_convention <=> AlphaConvention {
///     DLSM_ALPHA_MODEL <=> Model,
///     DLSM_ALPHA_BULK <=> Bulk,
/// });
/// ```
macro_rules! c_enum {
    ($c:ident { $($v:ident),+ $(,)? }) => {
        impl $crate::capi::CEnum for $c {
            const NAME: &'static str = stringify!($c);
            const VALUES: &'static [(Self, &'static str)] = &[$(($c::$v, stringify!($v))),+];
            fn to_i32(self) -> i32 {
                self as i32
            }
        }
        // Every variant of the C enum is listed above.
        const _: fn($c) = |c| match c {
            $($c::$v => ()),+
        };
    };
    ($c:ident => $r:ident { $($v:ident => $rv:ident),+ $(,)? }) => {
        c_enum!($c { $($v),+ });
        impl From<$c> for $r {
            fn from(c: $c) -> Self {
                match c {
                    $($c::$v => $r::$rv),+
                }
            }
        }
    };
    ($c:ident <=> $r:ident { $($v:ident <=> $rv:ident),+ $(,)? }) => {
        c_enum!($c => $r { $($v => $rv),+ });
        impl From<$r> for $c {
            fn from(r: $r) -> Self {
                match r {
                    $($r::$rv => $c::$v),+
                }
            }
        }
    };
}

pub mod checkpoint;
pub mod common;
pub mod fracture;
pub mod lattice;
pub mod law;
pub mod mpi;
pub mod outputs;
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
    /// The size asked for does not fit in the memory available: refused before allocating,
    /// with the bytes needed in the message.
    DLSM_STATUS_OUT_OF_MEMORY = 7,
    /// This build of dlsm lacks what the call needs: an MPI entry point of a library built
    /// without MPI (the message says so and how to rebuild).
    DLSM_STATUS_UNSUPPORTED = 8,
}

c_enum!(dlsm_status {
    DLSM_STATUS_OK,
    DLSM_STATUS_NULL_ARGUMENT,
    DLSM_STATUS_INVALID_ARGUMENT,
    DLSM_STATUS_BUFFER_TOO_SMALL,
    DLSM_STATUS_INVALID_STATE,
    DLSM_STATUS_NUMERICAL,
    DLSM_STATUS_INTERNAL,
    DLSM_STATUS_OUT_OF_MEMORY,
    DLSM_STATUS_UNSUPPORTED,
});

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
    /// How many C-boundary calls this thread is inside (a callback may nest them).
    static IN_BOUNDARY: Cell<u32> = const { Cell::new(0) };
}

/// Threads inside a C-boundary call, all threads together: a panic on a rayon worker thread
/// while one is running belongs to that call (it is carried back to it and caught there).
static BOUNDARY_CALLS: AtomicUsize = AtomicUsize::new(0);

/// Install, once for the process, a panic hook that stays silent for the panics the C boundary
/// catches (the host's stderr stays clean; the text still reaches `dlsm_last_error_message`)
/// and hands every other panic to the hook that was there before.
fn install_quiet_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let here = IN_BOUNDARY.try_with(|d| d.get() > 0).unwrap_or(false);
            let worker_of_a_call = rayon::current_thread_index().is_some()
                && BOUNDARY_CALLS.load(Ordering::SeqCst) > 0;
            if !(here || worker_of_a_call) {
                previous(info);
            }
        }));
    });
}

/// Run `f` catching its panic, with the panic hook silent for it (see [`install_quiet_hook`]).
pub(crate) fn catch_quietly<R>(f: impl FnOnce() -> R) -> std::thread::Result<R> {
    install_quiet_hook();
    IN_BOUNDARY.with(|d| d.set(d.get() + 1));
    BOUNDARY_CALLS.fetch_add(1, Ordering::SeqCst);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    BOUNDARY_CALLS.fetch_sub(1, Ordering::SeqCst);
    IN_BOUNDARY.with(|d| d.set(d.get() - 1));
    r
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
        ErrorKind::OutOfMemory => dlsm_status::DLSM_STATUS_OUT_OF_MEMORY,
        ErrorKind::Unsupported => dlsm_status::DLSM_STATUS_UNSUPPORTED,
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

/// The C name of an exported function from the type name of an item nested in it
/// (`dlsm::capi::lattice::dlsm_lattice_set_dt::{{closure}}::here`): the last path segment
/// that is neither the nested item nor a closure. Used by [`export!`].
pub(crate) fn export_name(type_name: &'static str) -> &'static str {
    type_name
        .rsplit("::")
        .find(|s| *s != "here" && *s != "{{closure}}")
        .unwrap_or(type_name)
}

/// A C enum that C functions take as an `int32_t` (implemented by [`c_enum!`]).
pub(crate) trait CEnum: Copy + PartialEq + 'static {
    /// The C type's name.
    const NAME: &'static str;
    /// Every variant with its C name, in declaration order.
    const VALUES: &'static [(Self, &'static str)];
    /// The variant's C value.
    fn to_i32(self) -> i32;

    /// The variant whose C value is `v`, if any.
    fn from_i32(v: i32) -> Option<Self> {
        Self::VALUES
            .iter()
            .map(|&(c, _)| c)
            .find(|c| c.to_i32() == v)
    }

    /// The argument `arg` = `v` as a variant; DLSM_STATUS_INVALID_ARGUMENT naming the values
    /// otherwise.
    fn from_c(arg: &str, v: i32) -> Result<Self, FfiError> {
        Self::from_i32(v).ok_or_else(|| {
            Error::invalid(format!(
                "{arg} = {v} is not a {} ({})",
                Self::NAME,
                Self::values_except(&[])
            ))
            .into()
        })
    }

    /// "0 X, 1 Y, 2 Z": the values and their names without the prefix the variants share,
    /// leaving out `except`.
    fn values_except(except: &[Self]) -> String {
        let names = Self::VALUES.iter().map(|&(_, n)| n);
        let first = Self::VALUES[0].1;
        // The longest prefix ending in `_` that every name shares.
        let mut prefix = first.len();
        for n in names {
            prefix = prefix.min(
                first
                    .bytes()
                    .zip(n.bytes())
                    .take_while(|(a, b)| a == b)
                    .count(),
            );
        }
        let prefix = first[..prefix].rfind('_').map_or(0, |i| i + 1);
        Self::VALUES
            .iter()
            .filter(|(c, _)| !except.contains(c))
            .map(|&(c, n)| format!("{} {}", c.to_i32(), &n[prefix..]))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Run `body` behind the panic boundary and turn its outcome into a status + last-error
/// message that starts with the function's name, `fname()` (asked for only on failure).
pub(crate) fn boundary<N, F>(fname: N, body: F) -> dlsm_status
where
    N: FnOnce() -> &'static str,
    F: FnOnce() -> Result<(), FfiError>,
{
    match catch_quietly(body) {
        Ok(Ok(())) => {
            set_last_error("");
            dlsm_status::DLSM_STATUS_OK
        }
        Ok(Err(FfiError::Null(arg))) => {
            set_last_error(&format!("{}: argument `{arg}` is NULL", fname()));
            dlsm_status::DLSM_STATUS_NULL_ARGUMENT
        }
        Ok(Err(FfiError::Rust(e))) => {
            set_last_error(&format!("{}: {}", fname(), e.message));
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
            set_last_error(&format!("{}: internal error (panic): {text}", fname()));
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

/// Hand a new object to the caller through `*out`; the matching `_free` releases it.
pub(crate) fn give<T>(out: &mut *mut T, v: T) {
    *out = Box::into_raw(Box::new(v));
}

/// The body of every `_free`: release an object made by [`give`]. NULL is ignored, and a panic
/// while dropping is swallowed, so the thread's last error message is never changed.
pub(crate) unsafe fn release<T>(p: *mut T) {
    if p.is_null() {
        return;
    }
    let _ = catch_quietly(|| drop(Box::from_raw(p)));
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

/// Check a caller capacity against what is needed (a fixed-size input array).
pub(crate) fn check_capacity(name: &str, capacity: usize, need: usize) -> Result<(), FfiError> {
    if capacity < need {
        Err(FfiError::Rust(Error::buffer(format!(
            "buffer `{name}` holds {capacity} elements but {need} are needed"
        ))))
    } else {
        Ok(())
    }
}

/// The two-call pattern of every variable-length output, `(T *buf, size_t capacity,
/// size_t *needed)`: `needed` is required; `buf` may be NULL only with `capacity` 0. `*needed`
/// receives `need` (elements of T), then a `capacity` below it is refused with
/// DLSM_STATUS_BUFFER_TOO_SMALL (nothing written to `buf`, a message giving the size). On
/// success the caller's first `need` elements, to be filled.
pub(crate) unsafe fn two_call<'a, T>(
    buf: *mut T,
    capacity: usize,
    needed: *mut usize,
    need: usize,
    name: &'static str,
) -> Result<&'a mut [T], FfiError> {
    let needed = deref_mut(needed, "needed")?;
    if buf.is_null() && capacity > 0 {
        return Err(FfiError::Null(name));
    }
    *needed = need;
    check_capacity(name, capacity, need)?;
    slice_mut(buf, need, name)
}

#[cfg(test)]
mod tests {
    use super::fracture::{
        dlsm_damaged_shear, dlsm_fit_update, dlsm_fit_weight, dlsm_law_variable,
    };
    use super::lattice::{dlsm_alpha_convention, dlsm_axis, dlsm_bc_kind, dlsm_shear_model};
    use super::law::dlsm_law_kind;
    use super::scene::{
        dlsm_pmma_breakable, dlsm_pmma_precrack, dlsm_pmma_rate_window, dlsm_pmma_springs,
    };
    use super::*;

    /// `C` refuses the argument and value that `want` starts with, with the message `want`.
    fn refuses<C: CEnum>(want: &str) {
        let (arg, rest) = want.split_once(" = ").unwrap();
        let v: i32 = rest.split(' ').next().unwrap().parse().unwrap();
        match C::from_c(arg, v) {
            Err(FfiError::Rust(e)) => assert_eq!(e.message, want),
            _ => panic!("{} accepted {v}", C::NAME),
        }
    }

    #[test]
    fn enum_refusals_read_as_before() {
        refuses::<dlsm_law_kind>("kind = 4 is not a dlsm_law_kind (0 ELASTIC, 1 RI, 2 RDP, 3 RDF)");
        refuses::<dlsm_axis>("axis = -1 is not a dlsm_axis (0 X, 1 Y, 2 Z)");
        refuses::<dlsm_alpha_convention>(
            "alpha_convention = 7 is not a dlsm_alpha_convention (0 MODEL, 1 BULK)",
        );
        refuses::<dlsm_shear_model>("shear_model = 3 is not a dlsm_shear_model (0 MULTIBODY, 1 MULTIBODY_LITERAL, 2 TWOBODY)");
        refuses::<dlsm_bc_kind>("kind = 3 is not a dlsm_bc_kind (0 FREE, 1 VALUE, 2 VELOCITY)");
        refuses::<dlsm_damaged_shear>(
            "mode = 3 is not a dlsm_damaged_shear (0 SAME, 1 SQUARED, 2 OFF)",
        );
        refuses::<dlsm_law_variable>(
            "variable = 3 is not a dlsm_law_variable (0 NORMAL, 1 NORM, 2 TENSILE_NORM)",
        );
        refuses::<dlsm_fit_weight>(
            "weight = 3 is not a dlsm_fit_weight (0 BINARY, 1 FADE, 2 ULTIMATE)",
        );
        refuses::<dlsm_fit_update>(
            "update = 3 is not a dlsm_fit_update (0 REFIT, 1 FREEZE, 2 FREEZE_MIDSTEP)",
        );
        refuses::<dlsm_pmma_springs>("springs = 2 is not a dlsm_pmma_springs (0 EQ2, 1 PLATE)");
        refuses::<dlsm_pmma_rate_window>("kind = 3 is not a dlsm_pmma_rate_window (0 SHEAR_CROSSING, 1 INSTANTANEOUS, 2 SECONDS)");
        refuses::<dlsm_pmma_breakable>(
            "breakable = 3 is not a dlsm_pmma_breakable (0 PAPER, 1 PLANE, 2 ALL)",
        );
        refuses::<dlsm_pmma_precrack>(
            "precrack = 2 is not a dlsm_pmma_precrack (0 STATIC, 1 DYNAMIC)",
        );
    }

    #[test]
    fn enum_values_round_trip() {
        for &(c, _) in dlsm_law_kind::VALUES {
            let r: crate::law::LawKind = c.into();
            assert_eq!(dlsm_law_kind::from(r), c);
            assert_eq!(dlsm_law_kind::from_i32(c as i32), Some(c));
        }
        assert_eq!(
            dlsm_axis::from_i32(2),
            Some(dlsm_axis::DLSM_AXIS_Z),
            "values are the C values, not positions"
        );
    }

    /// The status and the last error message of a call.
    fn outcome(status: dlsm_status) -> (dlsm_status, String) {
        (status, LAST_ERROR.with(|e| e.borrow().clone()))
    }

    #[test]
    fn export_names_the_function() {
        use dlsm_status::{
            DLSM_STATUS_INVALID_ARGUMENT as INVALID, DLSM_STATUS_NULL_ARGUMENT as NULL,
        };
        let mut out = std::ptr::null_mut();
        // SAFETY: NULL objects are refused before anything is read, and the refused law kinds
        // before `out` (a valid pointer) is written.
        let cases =
            unsafe {
                [
                (
                    outcome(lattice::dlsm_lattice_set_dt(std::ptr::null_mut(), 1e-8)),
                    NULL,
                    "dlsm_lattice_set_dt: argument `lat` is NULL",
                ),
                (
                    outcome(scene::dlsm_pmma_config_set_window(std::ptr::null_mut(), 0.0, 1.0)),
                    NULL,
                    "dlsm_pmma_config_set_window: argument `cfg` is NULL",
                ),
                (
                    outcome(scene::dlsm_pmma_config_new(0, 1e-4, &mut out)),
                    INVALID,
                    "dlsm_pmma_config_new: law_kind = 0 (DLSM_LAW_ELASTIC) never breaks: the \
                     PMMA scene needs 1 RI, 2 RDP or 3 RDF",
                ),
                (
                    outcome(scene::dlsm_pmma_config_new(9, 1e-4, &mut out)),
                    INVALID,
                    "dlsm_pmma_config_new: law_kind = 9 is not a dlsm_law_kind of a breaking law \
                     (1 RI, 2 RDP, 3 RDF)",
                ),
            ]
            };
        for ((status, message), want_status, want) in cases {
            assert_eq!((status, message.as_str()), (want_status, want));
        }
        assert_eq!(export_name("dlsm::capi::x::dlsm_f::here"), "dlsm_f");
    }

    /// The panic a child process (this test binary run again, `DLSM_HOOK_CHILD` set) makes:
    /// one caught inside the boundary, then, with `outside`, one caught outside it.
    #[test]
    fn hook_child() {
        let Some(mode) = std::env::var_os("DLSM_HOOK_CHILD") else {
            return;
        };
        let s = boundary(|| "dlsm_probe", || panic!("boom inside"));
        let (status, message) = outcome(s);
        assert_eq!(status, dlsm_status::DLSM_STATUS_INTERNAL);
        assert_eq!(message, "dlsm_probe: internal error (panic): boom inside");
        // A panic on a worker thread of a pool, inside the boundary, carried back to it.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let s = boundary(
            || "dlsm_probe",
            || {
                pool.install(|| rayon::join(|| panic!("boom on a worker"), || ()))
                    .0
            },
        );
        assert_eq!(outcome(s).0, dlsm_status::DLSM_STATUS_INTERNAL);
        if mode == "outside" {
            let r = std::panic::catch_unwind(|| panic!("boom outside"));
            assert!(r.is_err());
        }
    }

    /// The stderr of `hook_child` run in a child process with `DLSM_HOOK_CHILD` = `mode`.
    fn child_stderr(mode: &str) -> String {
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "capi::tests::hook_child",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("DLSM_HOOK_CHILD", mode)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{stdout}");
        assert!(stdout.contains("1 passed"), "{stdout}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    }

    #[test]
    fn caught_panics_stay_off_stderr_and_others_reach_the_previous_hook() {
        let quiet = child_stderr("inside");
        assert!(!quiet.contains("boom"), "stderr: {quiet}");
        let loud = child_stderr("outside");
        assert!(loud.contains("boom outside"), "stderr: {loud}");
        assert!(
            !loud.contains("boom inside") && !loud.contains("worker"),
            "{loud}"
        );
    }
}
