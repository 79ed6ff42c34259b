//! Checkpoint and restart: a fracturing run saved mid-way, loaded and continued equals the
//! run that was never interrupted, bit for bit, at any thread count; every damaged file is
//! refused with a message, never a crash.

mod common;

use dlsm::*;

const D: f64 = 1e-4;

/// A 30 x 16 x 2 PMMA block, notched on its centre plane, stretched 2.2 % in y and let go,
/// its left face pulled in x and its bottom layer held in z, so that the notch runs. `all`:
/// every bond breakable (else the crack plane only); `payback`: the energy payback on.
fn fracturing(all: bool, payback: bool, threads: usize) -> Model {
    let (nx, ny, nz) = (30usize, 16usize, 2usize);
    let lat = Lattice::new_box(nx, ny, nz, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    m.set_threads(threads).unwrap();
    let ymid = 0.5 * (ny - 1) as f64 * D;
    m.cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [8.5 * D, 0.0, 1.0])
        .unwrap();
    m.set_breakable(if all {
        Breakable::All
    } else {
        Breakable::CrossingPlane {
            axis: 1,
            value: ymid,
        }
    })
    .unwrap();
    common::set_pmma_rdf(&mut m);
    m.set_energy_payback(payback);
    let u: Vec<[f64; 3]> = m
        .positions()
        .iter()
        .map(|x| [0.0, 0.022 * (x[1] - ymid), 0.0])
        .collect();
    m.set_displacements(&u).unwrap();
    for p in 0..nx * ny {
        m.prescribe(p, 2, Prescribed::Value(0.0)).unwrap();
    }
    for p in m.lattice().face(0, false) {
        m.prescribe(p, 0, Prescribed::Velocity(-0.5)).unwrap();
    }
    m.set_fracture(true).unwrap();
    m.set_dt(0.9 * m.critical_dt()).unwrap();
    m
}

/// Everything a continuation must reproduce, exactly: displacements, velocities, bond
/// flags, every law record, the broken-bond log, the energies and the energy accounts
/// (`{:?}` of an f64 is its shortest exact form, so equal text is equal bits, signs of
/// zeros included).
fn state(m: &mut Model) -> String {
    let e = m.energies();
    format!(
        "{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?} {:?} {:?} {:?} {} {}",
        m.displacements(),
        m.velocities(),
        m.broken_mask(),
        m.record_bonds(),
        m.bond_records(),
        m.broken_log(),
        e,
        m.energy_created(),
        m.energy_paid_back(),
        m.energy_unpaid(),
        m.time(),
        m.steps_taken(),
        m.num_cut(),
    )
}

/// Phases the records are in: (in phase I or II, past peak and intact, broken).
fn phases(m: &Model) -> (usize, usize, usize) {
    let mut c = (0, 0, 0);
    let breakable = m.breakable_mask();
    for (r, &b) in m.bond_records().iter().zip(m.record_bonds()) {
        if breakable[b as usize] == 0 || !r.started {
            continue;
        }
        match (r.state.broken, r.state.past_peak) {
            (1, _) => c.2 += 1,
            (0, 1) => c.1 += 1,
            _ => c.0 += 1,
        }
    }
    c
}

const FIRST: u64 = 400;
const REST: u64 = 300;

#[test]
fn a_run_continued_from_its_checkpoint_equals_the_uninterrupted_run() {
    for (all, payback) in [(true, false), (false, true), (true, true)] {
        let mut whole = fracturing(all, payback, 1);
        whole.step(FIRST).unwrap();
        let (intact, softening, broken) = phases(&whole);
        assert!(
            intact > 0 && softening > 0 && broken > 0,
            "records in every phase at the checkpoint: {intact} {softening} {broken}"
        );
        let saved = whole.checkpoint_bytes();
        // Loading gives the state that was saved.
        let mut loaded = Model::from_checkpoint_bytes(&saved).unwrap();
        assert_eq!(state(&mut loaded), state(&mut whole.clone()));
        assert_eq!(loaded.checkpoint_bytes(), saved, "save(load(x)) = x");
        whole.step(REST).unwrap();
        assert!(
            whole.num_broken() > broken,
            "nothing broke after the checkpoint"
        );
        let want = state(&mut whole);
        loaded.step(REST).unwrap();
        assert_eq!(
            state(&mut loaded),
            want,
            "continued at 1 thread ({all}, {payback})"
        );
        // Saved at 1 thread, continued at 2, and saved at 2 and continued at 1.
        let mut two = Model::from_checkpoint_bytes(&saved).unwrap();
        two.set_threads(2).unwrap();
        two.step(REST).unwrap();
        assert_eq!(state(&mut two), want, "continued at 2 threads");
        let mut at2 = fracturing(all, payback, 2);
        at2.step(FIRST).unwrap();
        let saved2 = at2.checkpoint_bytes();
        let mut one = Model::from_checkpoint_bytes(&saved2).unwrap();
        assert_eq!(one.threads(), 2, "the thread count is saved");
        one.set_threads(1).unwrap();
        one.step(REST).unwrap();
        assert_eq!(state(&mut one), want, "saved at 2 threads, continued at 1");
    }
}

#[test]
fn the_file_path_saves_atomically_and_loads_the_same() {
    let dir = std::env::temp_dir().join(format!("dlsm-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.ckpt");
    let mut m = fracturing(false, false, 1);
    m.step(50).unwrap();
    m.save_checkpoint(&path).unwrap();
    // A second save replaces the first whole, and leaves no temporary file.
    m.step(10).unwrap();
    m.save_checkpoint(&path).unwrap();
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("run.ckpt")]);
    let mut l = Model::load_checkpoint(&path).unwrap();
    assert_eq!(state(&mut l), state(&mut m));
    let Err(e) = Model::load_checkpoint(&dir.join("missing.ckpt")) else {
        panic!("a missing file loaded");
    };
    assert!(
        e.message.contains("cannot read checkpoint"),
        "{}",
        e.message
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A small fracturing lattice's checkpoint (a 4 x 4 x 1 block pulled apart).
fn small_checkpoint() -> Vec<u8> {
    let lat = Lattice::new_box(4, 4, 1, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    common::set_pmma_rdf(&mut m);
    m.set_energy_payback(true);
    let u: Vec<[f64; 3]> = m
        .positions()
        .iter()
        .map(|x| [0.0, 0.06 * x[1], 0.0])
        .collect();
    m.set_displacements(&u).unwrap();
    m.set_fracture(true).unwrap();
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Velocity(2.0)).unwrap();
    }
    for p in m.lattice().face(1, false) {
        m.prescribe(p, 1, Prescribed::Value(0.0)).unwrap();
    }
    m.step(100).unwrap();
    assert!(m.num_broken() > 0);
    m.checkpoint_bytes()
}

fn refused(bytes: &[u8]) -> String {
    match Model::from_checkpoint_bytes(bytes) {
        Ok(_) => panic!("a damaged checkpoint was accepted"),
        Err(e) => {
            assert_eq!(e.kind, ErrorKind::InvalidArgument);
            assert!(
                e.message.starts_with("not a valid checkpoint: "),
                "{}",
                e.message
            );
            e.message
        }
    }
}

/// The checkpoint with its CRC recomputed (a file damaged before it was sealed).
fn resealed(mut b: Vec<u8>) -> Vec<u8> {
    let end = b.len() - 4;
    let crc = crc32(&b[..end]);
    b[end..].copy_from_slice(&crc.to_le_bytes());
    b
}

/// CRC-32 (IEEE), bit by bit: the test's own, independent of the library's.
fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &x in data {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[test]
fn truncated_and_flipped_checkpoints_are_refused_with_a_message() {
    let good = small_checkpoint();
    let n = good.len();
    assert!(Model::from_checkpoint_bytes(&good).is_ok());
    // Truncated at every length.
    for k in 0..n {
        let msg = refused(&good[..k]);
        assert!(
            msg.contains(&format!("truncated at byte {k}")),
            "{k}: {msg}"
        );
    }
    // The figures of docs/reliability.md (`-- --nocapture`).
    println!("checkpoint of {n} bytes: {n} truncations and {n} flipped bytes refused");
    let mut longer = good.clone();
    longer.push(0);
    assert!(refused(&longer).contains("1 bytes after the end"));
    // Every byte flipped in turn: the checksum (or the header check before it) finds each.
    for k in 0..n {
        let mut b = good.clone();
        b[k] ^= 0xff;
        let msg = refused(&b);
        let why = if k < 8 {
            "bad magic number"
        } else if k < 12 {
            "format version"
        } else if k < 16 {
            "byte-order marker"
        } else if k < 20 {
            "content"
        } else if k < 24 {
            "reserved header word"
        } else if k < 32 {
            // The payload length: too long or too short for the file.
            if msg.contains("truncated at byte") {
                "truncated at byte"
            } else {
                "bytes after the end announced by the header"
            }
        } else {
            "checksum mismatch"
        };
        assert!(msg.contains(why), "byte {k}: {msg}");
    }
}

#[test]
fn wrong_version_and_byte_order_are_named() {
    let good = small_checkpoint();
    let mut v = good.clone();
    v[8..12].copy_from_slice(&2u32.to_le_bytes());
    assert!(
        refused(&resealed(v)).contains("format version 2 unsupported (this build reads version 1)")
    );
    let mut e = good.clone();
    e[12..16].copy_from_slice(&0x0102_0304u32.to_be_bytes());
    assert!(refused(&resealed(e)).contains("other byte order"));
    let mut m = good.clone();
    m[0] = b'X';
    assert!(refused(&m).contains("bad magic number"));
}

/// A file sealed with a valid checksum around a damaged payload (written by something else):
/// every byte of the payload flipped in turn, the checksum recomputed. Each is refused with a
/// message or, where the flip only changed a number, loads and steps without a panic.
#[test]
fn resealed_damaged_payloads_never_panic() {
    let good = small_checkpoint();
    let (mut refused_n, mut loaded_n) = (0, 0);
    for k in 32..good.len() - 4 {
        let mut b = good.clone();
        b[k] ^= 0xff;
        match Model::from_checkpoint_bytes(&resealed(b)) {
            Err(e) => {
                assert!(
                    e.message.starts_with("not a valid checkpoint: "),
                    "{}",
                    e.message
                );
                refused_n += 1;
            }
            Ok(mut m) => {
                loaded_n += 1;
                // A changed number may make the run unstable: a status, not a crash.
                let _ = m.step(3);
                let _ = m.energies();
            }
        }
    }
    println!("resealed payload flips: {refused_n} refused, {loaded_n} loaded and stepped");
    assert!(
        refused_n > 0 && loaded_n > 0,
        "{refused_n} refused, {loaded_n} loaded"
    );
}

/// The cost figures of docs/c-api.md ("Checkpoint and restart"): save and load time and the
/// file size per particle of a 320 x 160 x 2 plate with every bond breakable and fracture on.
/// `cargo test --release --test checkpoint -- --ignored --nocapture checkpoint_cost`
#[test]
#[ignore]
fn checkpoint_cost() {
    let lat = Lattice::new_box(320, 160, 2, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    common::set_pmma_rdf(&mut m);
    m.set_fracture(true).unwrap();
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Velocity(1.0)).unwrap();
    }
    m.step(20).unwrap();
    let dir = std::env::temp_dir().join(format!("dlsm-cost-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("plate.ckpt");
    let best = |f: &mut dyn FnMut()| {
        (0..3)
            .map(|_| {
                let t = std::time::Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let bytes_t = best(&mut || {
        std::hint::black_box(m.checkpoint_bytes());
    });
    let save_t = best(&mut || m.save_checkpoint(&path).unwrap());
    let load_t = best(&mut || {
        std::hint::black_box(Model::load_checkpoint(&path).unwrap());
    });
    let size = std::fs::metadata(&path).unwrap().len();
    let n = m.num_particles();
    println!(
        "particles {n} bonds {} file {size} B ({:.0} B/particle) to_bytes {:.3} s save {:.3} s load {:.3} s",
        m.num_bonds(),
        size as f64 / n as f64,
        bytes_t,
        save_t,
        load_t
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The C functions: NULL arguments, the two-call size pattern, refusals with a message, and a
/// round trip through the buffer and the file.
#[test]
fn the_c_functions_check_their_arguments() {
    use dlsm::capi::checkpoint::*;
    use dlsm::capi::common::dlsm_last_error_message;
    use dlsm::capi::dlsm_status::*;
    use dlsm::capi::lattice::{dlsm_lattice_free, dlsm_lattice_new_box, dlsm_lattice_step};
    use std::ptr::{null, null_mut};
    let message = || {
        let mut buf = [0 as std::ffi::c_char; 512];
        let mut need = 0usize;
        // SAFETY: a 512-byte buffer and a valid out-pointer.
        unsafe { dlsm_last_error_message(buf.as_mut_ptr(), buf.len(), &mut need) };
        // SAFETY: the library NUL-terminates the message.
        unsafe { std::ffi::CStr::from_ptr(buf.as_ptr()) }
            .to_string_lossy()
            .into_owned()
    };
    // SAFETY: every pointer passed is valid or NULL, as each call's contract allows.
    unsafe {
        let mut lat = null_mut();
        assert_eq!(dlsm_lattice_new_box(4, 3, 2, D, &mut lat), DLSM_STATUS_OK);
        assert_eq!(dlsm_lattice_step(lat, 5), DLSM_STATUS_OK);
        let path = c"target/capi_checkpoint_test.ckpt";
        assert_eq!(
            dlsm_lattice_save(null(), path.as_ptr()),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(message(), "dlsm_lattice_save: argument `lat` is NULL");
        assert_eq!(dlsm_lattice_save(lat, null()), DLSM_STATUS_NULL_ARGUMENT);
        assert_eq!(
            dlsm_lattice_save(lat, c"".as_ptr()),
            DLSM_STATUS_INVALID_ARGUMENT
        );
        let mut need = 0usize;
        assert_eq!(
            dlsm_lattice_save_to_buffer(lat, null_mut(), 0, &mut need),
            DLSM_STATUS_BUFFER_TOO_SMALL
        );
        assert!(need > 32, "{need}");
        let mut buf = vec![0u8; need];
        // ABI 2: `needed` is required, and a NULL buffer goes with a zero capacity only.
        assert_eq!(
            dlsm_lattice_save_to_buffer(lat, buf.as_mut_ptr(), need, null_mut()),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(
            dlsm_lattice_save_to_buffer(lat, null_mut(), need, &mut need),
            DLSM_STATUS_NULL_ARGUMENT
        );
        let mut again = 0usize;
        assert_eq!(
            dlsm_lattice_save_to_buffer(lat, buf.as_mut_ptr(), need - 1, &mut again),
            DLSM_STATUS_BUFFER_TOO_SMALL
        );
        assert_eq!(again, need, "`needed` is set on BUFFER_TOO_SMALL");
        assert!(
            message().contains(&format!("{need} are needed")),
            "{}",
            message()
        );
        assert_eq!(
            dlsm_lattice_save_to_buffer(lat, buf.as_mut_ptr(), need, &mut need),
            DLSM_STATUS_OK
        );
        let mut out = null_mut();
        assert_eq!(
            dlsm_lattice_load_from_buffer(null(), 0, &mut out),
            DLSM_STATUS_INVALID_ARGUMENT
        );
        assert!(message().contains("truncated at byte 0"), "{}", message());
        assert_eq!(
            dlsm_lattice_load_from_buffer(null(), 5, &mut out),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(
            dlsm_lattice_load_from_buffer(buf.as_ptr(), need, null_mut()),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert!(out.is_null());
        assert_eq!(
            dlsm_lattice_load_from_buffer(buf.as_ptr(), need, &mut out),
            DLSM_STATUS_OK
        );
        assert!(!out.is_null());
        dlsm_lattice_free(out);
        out = null_mut();
        assert_eq!(dlsm_lattice_save(lat, path.as_ptr()), DLSM_STATUS_OK);
        let mut from_file = null_mut();
        assert_eq!(
            dlsm_lattice_load(path.as_ptr(), &mut from_file),
            DLSM_STATUS_OK
        );
        assert_eq!(
            std::fs::read("target/capi_checkpoint_test.ckpt").unwrap(),
            buf
        );
        dlsm_lattice_free(from_file);
        assert_eq!(
            dlsm_lattice_load(null(), &mut out),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(
            dlsm_lattice_load(c"target/no_such.ckpt".as_ptr(), &mut out),
            DLSM_STATUS_INVALID_ARGUMENT
        );
        assert!(
            message().starts_with("dlsm_lattice_load: cannot read checkpoint"),
            "{}",
            message()
        );
        assert!(out.is_null());
        std::fs::remove_file("target/capi_checkpoint_test.ckpt").unwrap();
        dlsm_lattice_free(lat);
    }
}
