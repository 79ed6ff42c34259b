//! A build without the `mpi` feature (the default): the MPI entry points exist and refuse with
//! DLSM_STATUS_UNSUPPORTED and a message saying how to rebuild; a lattice stays serial.
#![cfg(not(feature = "mpi"))]

use dlsm::capi::common::dlsm_last_error_message;
use dlsm::capi::dlsm_status::*;
use dlsm::capi::lattice::{dlsm_lattice_free, dlsm_lattice_new_box};
use dlsm::capi::mpi::{dlsm_lattice_distribute, dlsm_lattice_get_rank, dlsm_mpi_available};
use std::ptr::null_mut;

fn message() -> String {
    let mut buf = vec![0u8; 4096];
    let mut need = 0usize;
    // SAFETY: `buf` holds `buf.len()` bytes.
    let s = unsafe { dlsm_last_error_message(buf.as_mut_ptr().cast(), buf.len(), &mut need) };
    assert_eq!(s, DLSM_STATUS_OK);
    buf.truncate(need.saturating_sub(1));
    String::from_utf8(buf).unwrap()
}

#[test]
fn mpi_entry_points_say_built_without_mpi() {
    // SAFETY: every pointer is a live local or the lattice made here.
    unsafe {
        let mut yes = 7;
        assert_eq!(dlsm_mpi_available(&mut yes), DLSM_STATUS_OK);
        assert_eq!(yes, 0);
        let mut lat = null_mut();
        assert_eq!(
            dlsm_lattice_new_box(4, 4, 4, 1e-3, &mut lat),
            DLSM_STATUS_OK
        );
        assert_eq!(dlsm_lattice_distribute(lat, 0), DLSM_STATUS_UNSUPPORTED);
        let m = message();
        assert!(
            m.contains("built without MPI") && m.contains("--features mpi"),
            "{m}"
        );
        assert_eq!(
            dlsm_lattice_distribute(null_mut(), 0),
            DLSM_STATUS_NULL_ARGUMENT
        );
        let (mut r, mut n, mut first, mut end) = (9usize, 9usize, 9usize, 0usize);
        assert_eq!(
            dlsm_lattice_get_rank(lat, &mut r, &mut n, &mut first, &mut end),
            DLSM_STATUS_OK
        );
        assert_eq!((r, n, first, end), (0, 1, 0, 64));
        assert_eq!(
            dlsm_lattice_get_rank(lat, null_mut(), &mut n, null_mut(), null_mut()),
            DLSM_STATUS_NULL_ARGUMENT
        );
        dlsm_lattice_free(lat);
    }
    let e = dlsm::pmma::set_distribute_runs(true).unwrap_err();
    assert_eq!(e.kind, dlsm::ErrorKind::Unsupported);
}
