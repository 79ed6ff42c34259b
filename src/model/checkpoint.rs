//! Checkpoint and restart: a `Model`'s complete state as bytes (a file or a caller's buffer)
//! and back, so that a run loaded from a checkpoint continues bit for bit as the run that
//! saved it would have.
//!
//! The container (`seal` / `unseal`, also used for other checkpoints, such as the PMMA run's):
//!
//! | bytes | what |
//! |---|---|
//! | 8 | magic `DLSMCKPT` |
//! | 4 | format version (`VERSION`) |
//! | 4 | byte-order marker: the `u32` 0x01020304 as written, `04 03 02 01` (little-endian) |
//! | 4 | content tag (`CONTENT_MODEL`, ...) |
//! | 4 | reserved (0) |
//! | 8 | payload length P |
//! | P | payload (every number little-endian) |
//! | 4 | CRC-32 (IEEE) of every byte before it |
//!
//! The payload is the fields of `model_fields!`, in that order, each in its `Persist` form.
//! What is not saved is rebuilt on load: the lattice's adjacency (from its bonds, as the
//! lattice builds it), the kernel's classification (rebuilt before the first step, as after
//! any change of the bonds), the thread pool and the scratch arrays every step writes before
//! it reads them. A file is written to a temporary name in the same directory, flushed to
//! the disk and renamed over the old one (`write_atomic`): a crash while saving leaves the
//! previous checkpoint whole.

use super::{make_pool, Model};
use crate::boundary::Boundary;
use crate::error::{Error, Result};
use crate::fracture::{BondRecord, BrokenBond, DamagedShear, FitUpdate, FitWeight, LawVariable};
use crate::lattice::Lattice;
use crate::law::{check_state, BondState, CohesiveLaw, LawKind, LawParams, RateParams};
use crate::material::{AlphaConvention, Material, MicroParams};
use crate::springs::ShearModel;
use crate::step::integrate::Damping;
use crate::step::kernel::Kernel;
use crate::step::reference::Scratch;
use std::io::Write;
use std::path::Path;

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"DLSMCKPT";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;
/// Content tag of a `Model` checkpoint.
pub const CONTENT_MODEL: u32 = 1;
/// Content tag of a PMMA run's checkpoint (`crate::pmma`).
pub const CONTENT_PMMA_RUN: u32 = 2;
/// Bytes before the payload.
pub const HEADER_BYTES: usize = 32;
/// Bytes after the payload (the CRC-32).
pub const TRAILER_BYTES: usize = 4;
const ENDIAN_MARK: u32 = 0x0102_0304;

/// Wrap `payload` in the container: header, payload, checksum.
pub fn seal(content: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_BYTES + payload.len() + TRAILER_BYTES);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&ENDIAN_MARK.to_le_bytes());
    out.extend_from_slice(&content.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

fn bad(msg: impl Into<String>) -> Error {
    Error::invalid(format!("not a valid checkpoint: {}", msg.into()))
}

/// Check the container of `bytes` and return its payload. Refuses, saying what is wrong: a
/// wrong magic number, another format version, the other byte order, another content, a
/// truncated file (at which byte), trailing bytes, a checksum mismatch.
pub fn unseal(bytes: &[u8], content: u32) -> Result<&[u8]> {
    let n = bytes.len();
    let need = |k: usize, what: &str| -> Result<()> {
        if n < k {
            Err(bad(format!(
                "truncated at byte {n}: {what} needs {k} bytes"
            )))
        } else {
            Ok(())
        }
    };
    need(MAGIC.len(), "the magic number")?;
    if bytes[..8] != MAGIC {
        return Err(bad(format!(
            "bad magic number {:02x?} (a dlsm checkpoint starts with \"DLSMCKPT\")",
            &bytes[..8]
        )));
    }
    let u32_at = |k: usize| u32::from_le_bytes(bytes[k..k + 4].try_into().unwrap());
    need(12, "the format version")?;
    let version = u32_at(8);
    need(16, "the byte-order marker")?;
    let mark = u32_at(12);
    if mark == ENDIAN_MARK.swap_bytes() {
        return Err(bad(
            "written in the other byte order (big-endian); this build reads little-endian files",
        ));
    }
    if mark != ENDIAN_MARK {
        return Err(bad(format!("bad byte-order marker {mark:#010x}")));
    }
    if version != VERSION {
        return Err(bad(format!(
            "format version {version} unsupported (this build reads version {VERSION})"
        )));
    }
    need(HEADER_BYTES, "the header")?;
    let got = u32_at(16);
    if got != content {
        return Err(bad(format!(
            "content {got} where content {content} was expected ({CONTENT_MODEL}: a lattice, \
             {CONTENT_PMMA_RUN}: a PMMA run)"
        )));
    }
    if u32_at(20) != 0 {
        return Err(bad(format!(
            "reserved header word is {}, not 0",
            u32_at(20)
        )));
    }
    let plen = u64::from_le_bytes(bytes[24..32].try_into().unwrap());
    let total = (plen as u128) + (HEADER_BYTES + TRAILER_BYTES) as u128;
    if (n as u128) < total {
        return Err(bad(format!(
            "truncated at byte {n}: the header announces {plen} payload bytes, {total} in all"
        )));
    }
    if (n as u128) > total {
        return Err(bad(format!(
            "{} bytes after the end announced by the header (byte {total})",
            n as u128 - total
        )));
    }
    let end = n - TRAILER_BYTES;
    let stored = u32::from_le_bytes(bytes[end..].try_into().unwrap());
    let crc = crc32fast::hash(&bytes[..end]);
    if crc != stored {
        return Err(bad(format!(
            "checksum mismatch (stored {stored:#010x}, computed {crc:#010x}): the file is corrupted"
        )));
    }
    Ok(&bytes[HEADER_BYTES..end])
}

/// Write `bytes` to `path` atomically: to a temporary file in the same directory, flushed to
/// the disk, then renamed over `path` (and the directory flushed), so that `path` is either
/// its old content or the new one, whole, whatever happens meanwhile.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "path has no file name")
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    // Unique per process and call: two threads saving to one path never share a temporary.
    static SERIAL: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let serial = SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}-{serial}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
        return result;
    }
    // The rename itself reaches the disk with the directory (not every platform can open one).
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// The payload being read, with the field being read for messages.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Name of the field being read (for messages).
    pub field: &'static str,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader {
            buf,
            pos: 0,
            field: "",
        }
    }

    fn take(&mut self, k: usize) -> Result<&'a [u8]> {
        if self.buf.len() - self.pos < k {
            return Err(self.malformed("payload ends inside it"));
        }
        let s = &self.buf[self.pos..self.pos + k];
        self.pos += k;
        Ok(s)
    }

    /// A message on the field being read, at the payload byte reached.
    pub fn malformed(&self, what: impl std::fmt::Display) -> Error {
        bad(format!(
            "field `{}` (payload byte {}, file byte {}): {what}",
            self.field,
            self.pos,
            self.pos + HEADER_BYTES
        ))
    }

    /// Refuse bytes left over after the last field.
    pub fn finish(&self) -> Result<()> {
        if self.pos != self.buf.len() {
            return Err(bad(format!(
                "{} payload bytes after the last field",
                self.buf.len() - self.pos
            )));
        }
        Ok(())
    }

    fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
}

/// A value's checkpoint form: written by `put`, read back exactly by `get`.
pub trait Persist: Sized {
    fn put(&self, w: &mut Vec<u8>);
    fn get(r: &mut Reader<'_>) -> Result<Self>;
}

macro_rules! persist_le {
    ($($t:ty),*) => {$(
        impl Persist for $t {
            fn put(&self, w: &mut Vec<u8>) {
                w.extend_from_slice(&self.to_le_bytes());
            }
            fn get(r: &mut Reader<'_>) -> Result<Self> {
                let b = r.take(std::mem::size_of::<$t>())?;
                Ok(<$t>::from_le_bytes(b.try_into().unwrap()))
            }
        }
    )*};
}
persist_le!(u8, u32, i32, u64, f32, f64);

impl Persist for usize {
    fn put(&self, w: &mut Vec<u8>) {
        (*self as u64).put(w);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        let v = u64::get(r)?;
        usize::try_from(v).map_err(|_| r.malformed(format!("{v} does not fit in a usize")))
    }
}

impl Persist for bool {
    fn put(&self, w: &mut Vec<u8>) {
        (*self as u8).put(w);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        match u8::get(r)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(r.malformed(format!("flag {v} is neither 0 nor 1"))),
        }
    }
}

impl<T: Persist + Copy + Default, const N: usize> Persist for [T; N] {
    fn put(&self, w: &mut Vec<u8>) {
        for x in self {
            x.put(w);
        }
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        let mut a = [T::default(); N];
        for x in a.iter_mut() {
            *x = T::get(r)?;
        }
        Ok(a)
    }
}

impl<T: Persist> Persist for Vec<T> {
    fn put(&self, w: &mut Vec<u8>) {
        self.len().put(w);
        for x in self {
            x.put(w);
        }
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        let n = usize::get(r)?;
        // Every element takes at least one byte: a length beyond what is left is a lie, and is
        // refused before anything is allocated for it.
        if n > r.remaining() {
            return Err(r.malformed(format!(
                "{n} elements announced, {} bytes left",
                r.remaining()
            )));
        }
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(T::get(r)?);
        }
        Ok(v)
    }
}

impl<T: Persist> Persist for Option<T> {
    fn put(&self, w: &mut Vec<u8>) {
        match self {
            None => 0u8.put(w),
            Some(x) => {
                1u8.put(w);
                x.put(w);
            }
        }
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        match u8::get(r)? {
            0 => Ok(None),
            1 => Ok(Some(T::get(r)?)),
            v => Err(r.malformed(format!("option tag {v} is neither 0 nor 1"))),
        }
    }
}

impl<A: Persist, B: Persist> Persist for (A, B) {
    fn put(&self, w: &mut Vec<u8>) {
        self.0.put(w);
        self.1.put(w);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        Ok((A::get(r)?, B::get(r)?))
    }
}

impl Persist for String {
    fn put(&self, w: &mut Vec<u8>) {
        self.as_bytes().to_vec().put(w);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        let b = Vec::<u8>::get(r)?;
        String::from_utf8(b).map_err(|_| r.malformed("text is not UTF-8"))
    }
}

impl Persist for Model {
    /// A whole model checkpoint (sealed, with its own checksum) inside another's payload.
    fn put(&self, w: &mut Vec<u8>) {
        self.checkpoint_bytes().put(w);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        let b = Vec::<u8>::get(r)?;
        Model::from_checkpoint_bytes(&b).map_err(|e| r.malformed(e.message))
    }
}

/// A field-less enum as one byte, its variants numbered in the order listed (never reorder:
/// append).
macro_rules! persist_enum {
    ($t:ty { $($v:ident),+ $(,)? }) => {
        impl $crate::model::checkpoint::Persist for $t {
            fn put(&self, w: &mut Vec<u8>) {
                let all = [$(<$t>::$v),+];
                let k = all.iter().position(|x| x == self).unwrap() as u8;
                $crate::model::checkpoint::Persist::put(&k, w);
            }
            fn get(
                r: &mut $crate::model::checkpoint::Reader<'_>,
            ) -> $crate::error::Result<Self> {
                let all = [$(<$t>::$v),+];
                let k: u8 = $crate::model::checkpoint::Persist::get(r)?;
                all.get(k as usize).copied().ok_or_else(|| {
                    r.malformed(format!("{k} is not a {}", stringify!($t)))
                })
            }
        }
    };
}
pub(crate) use persist_enum;
persist_enum!(AlphaConvention { Model, Bulk });
persist_enum!(ShearModel {
    MultiBody,
    MultiBodyLiteral,
    TwoBody
});
persist_enum!(FitUpdate {
    Refit,
    Freeze,
    FreezeMidstep
});
persist_enum!(FitWeight {
    Binary,
    Fade,
    Ultimate
});
persist_enum!(LawVariable {
    Normal,
    Norm,
    TensileNorm
});
persist_enum!(DamagedShear {
    SameRatio,
    NegativeSquared,
    NegativeOff
});
persist_enum!(LawKind {
    Elastic,
    Ri,
    RdP,
    RdF
});

/// A plain struct, field by field in the order listed.
macro_rules! persist_struct {
    ($t:ident { $($f:ident),+ $(,)? }) => {
        impl $crate::model::checkpoint::Persist for $t {
            fn put(&self, w: &mut Vec<u8>) {
                $($crate::model::checkpoint::Persist::put(&self.$f, w);)+
            }
            fn get(
                r: &mut $crate::model::checkpoint::Reader<'_>,
            ) -> $crate::error::Result<Self> {
                Ok($t {
                    $($f: {
                        r.field = concat!(stringify!($t), ".", stringify!($f));
                        $crate::model::checkpoint::Persist::get(r)?
                    },)+
                })
            }
        }
    };
}
pub(crate) use persist_struct;
persist_struct!(Material {
    youngs_modulus,
    poisson_ratio,
    density
});
persist_struct!(MicroParams {
    alpha,
    kn,
    ks,
    mass
});
persist_struct!(Damping {
    mass_proportional,
    local
});
persist_struct!(RateParams {
    udot_ref_u,
    udot_ref_k,
    eta,
    xi,
    window
});
persist_struct!(LawParams {
    kind,
    kn,
    u_ult,
    delta1,
    delta2,
    kred,
    rate
});
persist_struct!(BondState {
    u_prev,
    u_max,
    f_max,
    rate,
    broken,
    past_peak
});
persist_struct!(BondRecord {
    state,
    work,
    x_old,
    fn_old,
    fs_old,
    started,
    stored_prev
});
persist_struct!(BrokenBond {
    i,
    j,
    time,
    midpoint
});
persist_struct!(Boundary { kind, u0, vel, t0 });

impl Persist for CohesiveLaw {
    fn put(&self, w: &mut Vec<u8>) {
        self.params().put(w);
    }
    /// The law is rebuilt from its parameters (the derived thresholds come out the same bits).
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        let p = LawParams::get(r)?;
        CohesiveLaw::new(p).map_err(|e| r.malformed(e.message))
    }
}

impl Persist for Lattice {
    /// Positions, bonds and their geometry as built; the adjacency is rebuilt on load.
    fn put(&self, w: &mut Vec<u8>) {
        self.spacing.put(w);
        self.dims.put(w);
        self.pos.put(w);
        self.bond_i.put(w);
        self.bond_j.put(w);
        self.bond_n.put(w);
        self.bond_len.put(w);
        self.bond_dir.put(w);
        self.dir_table.put(w);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        r.field = "lattice.spacing";
        let spacing = f64::get(r)?;
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(r.malformed(format!("spacing {spacing} is not finite and > 0")));
        }
        r.field = "lattice.dims";
        let dims: Option<[usize; 3]> = Persist::get(r)?;
        r.field = "lattice.pos";
        let pos: Vec<[f64; 3]> = Persist::get(r)?;
        let n = pos.len();
        if n == 0 || n >= u32::MAX as usize / 2 {
            return Err(r.malformed(format!("{n} particles")));
        }
        if let Some([a, b, c]) = dims {
            if a.checked_mul(b).and_then(|x| x.checked_mul(c)) != Some(n) {
                return Err(r.malformed(format!("box {a} x {b} x {c} is not {n} particles")));
            }
        }
        r.field = "lattice.bond_i";
        let bond_i: Vec<u32> = Persist::get(r)?;
        r.field = "lattice.bond_j";
        let bond_j: Vec<u32> = Persist::get(r)?;
        let nb = bond_i.len();
        if bond_j.len() != nb {
            return Err(r.malformed(format!("{} second ends for {nb} bonds", bond_j.len())));
        }
        if let Some(b) = (0..nb).find(|&b| !(bond_i[b] < bond_j[b] && (bond_j[b] as usize) < n)) {
            return Err(r.malformed(format!(
                "bond {b} joins {} and {}: ends must satisfy i < j < {n}",
                bond_i[b], bond_j[b]
            )));
        }
        r.field = "lattice.bond_n";
        let bond_n: Vec<[f64; 3]> = Persist::get(r)?;
        r.field = "lattice.bond_len";
        let bond_len: Vec<f64> = Persist::get(r)?;
        if bond_n.len() != nb || bond_len.len() != nb {
            return Err(r.malformed(format!("normals or lengths not one per bond ({nb})")));
        }
        r.field = "lattice.bond_dir";
        let bond_dir: Vec<u8> = Persist::get(r)?;
        r.field = "lattice.dir_table";
        let dir_table: Option<Vec<([f64; 3], f64)>> = Persist::get(r)?;
        let codes_fit = match &dir_table {
            Some(t) => {
                t.len() == crate::lattice::SC18_FORWARD.len()
                    && bond_dir.len() == nb
                    && bond_dir.iter().all(|&k| (k as usize) < t.len())
            }
            None => bond_dir.is_empty(),
        };
        if !codes_fit {
            return Err(r.malformed("direction codes do not match the table"));
        }
        // The adjacency, exactly as `Lattice::from_bonds` builds it.
        let (adj_start, adj_bond, adj_other) = crate::lattice::adjacency(n, &bond_i, &bond_j)?;
        Ok(Lattice {
            spacing,
            pos,
            dims,
            bond_i,
            bond_j,
            bond_n,
            bond_len,
            adj_start,
            adj_bond,
            adj_other,
            bond_dir,
            dir_table,
        })
    }
}

/// Every persisted field of `Model`, in file order, one line each. A field added to `Model`
/// goes here (or, if it can be rebuilt, into `Model`'s literal in `decode_model`); the
/// struct literal there does not compile until it is in one of the two.
macro_rules! model_fields {
    ($then:ident) => {
        $then! {
            lat,
            mat,
            conv,
            micro,
            shear,
            u,
            v,
            v_prev,
            f_ext,
            f_ext_zero,
            fast_integration,
            fit_w,
            fit_flags,
            fit_frozen,
            fit_update,
            fit_inv,
            fit_ok,
            reference_kernel,
            broken,
            law,
            law_var,
            fracture_on,
            breakable,
            recs,
            rec_bond,
            rec_slot,
            log,
            cut,
            dissipated_banked,
            energy_created,
            fit_mode,
            damaged_shear,
            payback,
            debt,
            energy_paid,
            bc,
            dt,
            dt_crit,
            time,
            steps,
            damping,
            work_ext,
            work_damp,
            threads,
        }
    };
}

macro_rules! encode_model {
    ($($f:ident),+ $(,)?) => {
        fn encode_model(m: &Model, w: &mut Vec<u8>) {
            $(m.$f.put(w);)+
            kernel_law_bonds(m).put(w);
        }
    };
}
model_fields!(encode_model);

macro_rules! decode_model {
    ($($f:ident),+ $(,)?) => {
        fn decode_model(r: &mut Reader<'_>) -> Result<(Model, Option<(bool, Vec<u32>)>)> {
            $(
                r.field = stringify!($f);
                let $f = Persist::get(r)?;
            )+
            r.field = "kernel law bonds";
            let law_bonds: Option<(bool, Vec<u32>)> = Persist::get(r)?;
            r.finish()?;
            let mut m = Model {
                $($f,)+
                // Rebuilt: scratch that every step and every reader write before they read.
                rec_f: Vec::new(),
                bond_f: Vec::new(),
                scratch: Scratch::default(),
                // Classified again before the first step, as after any change of the bonds.
                kern: Kernel::new(),
                // A loaded lattice starts with no failed call behind it: the rollback's
                // backup is taken afresh by its first `step` call.
                backup: Default::default(),
                last_failure: None,
                step_blocked: false,
                dist: Default::default(),
                pool: make_pool(1)?,
            };
            if m.threads == 0 || m.threads > 1024 {
                return Err(bad(format!("thread count {}", m.threads)));
            }
            if m.threads != 1 {
                m.pool = make_pool(m.threads)?;
            }
            m.rec_f = vec![[0.0; 3]; m.recs.len()];
            Ok((m, law_bonds))
        }
    };
}
model_fields!(decode_model);

/// The kernel's list of law bonds when it is built (not dirty), with the law activity it was
/// built for. The list is classified once and then only shrinks in effect (a bond that breaks
/// stays in it, skipped, until the next rebuild), and the law pass sums the energy the bonds
/// create over fixed chunks of it: a continuation must keep the same list to give the same sums.
fn kernel_law_bonds(m: &Model) -> Option<(bool, Vec<u32>)> {
    (!m.kern.dirty).then(|| (m.kern.built_law_on, m.kern.law_bonds.clone()))
}

/// Rebuild the kernel's classification as the saved one was built, and restore its law bonds.
fn restore_kernel(m: &mut Model, saved: Option<(bool, Vec<u32>)>) -> Result<()> {
    let Some((law_on, bonds)) = saved else {
        return Ok(());
    };
    let nb = m.num_bonds();
    if bonds.iter().any(|&b| b as usize >= nb) || bonds.windows(2).any(|w| w[0] >= w[1]) {
        return Err(bad("kernel law bonds not increasing bond indices"));
    }
    if law_on && (m.law.is_none() || !m.fracture_on) {
        return Err(bad("kernel built for a law that is not on"));
    }
    if m.uses_kernel() {
        m.ensure_kernel(law_on);
        let index = m.rec_index();
        let slots = bonds
            .iter()
            .map(|&b| index.get(b as usize).map(|s| s as u32))
            .collect::<Option<Vec<u32>>>()
            .ok_or_else(|| bad("a kernel law bond without a law record"))?;
        m.kern.law_slots = slots;
        m.kern.law_bonds = bonds;
    }
    Ok(())
}

/// Refuse a decoded model whose arrays do not fit its lattice or whose values no run can
/// have produced (a file whose checksum matches but was written by something else).
fn validate(m: &Model) -> Result<()> {
    let (n, nb) = (m.num_particles(), m.num_bonds());
    let len = |what: &str, got: usize, want: &[usize]| -> Result<()> {
        if want.contains(&got) {
            Ok(())
        } else {
            Err(bad(format!(
                "`{what}` has {got} entries, expected {want:?}"
            )))
        }
    };
    len("u", m.u.len(), &[n])?;
    len("v", m.v.len(), &[n])?;
    len("v_prev", m.v_prev.len(), &[n])?;
    len("f_ext", m.f_ext.len(), &[n])?;
    len("fit_w", m.fit_w.len(), &[nb])?;
    len("fit_flags", m.fit_flags.len(), &[nb])?;
    len("fit_frozen", m.fit_frozen.len(), &[0, m.recs.len()])?;
    len("fit_inv", m.fit_inv.len(), &[n])?;
    len("fit_ok", m.fit_ok.len(), &[n])?;
    len("broken", m.broken.len(), &[nb])?;
    len("breakable", m.breakable.len(), &[nb])?;
    len("recs", m.recs.len(), &[m.rec_bond.len()])?;
    if m.rec_bond.iter().any(|&b| b as usize >= nb) || m.rec_bond.windows(2).any(|w| w[0] >= w[1]) {
        return Err(bad("record bonds not increasing bond indices"));
    }
    if m.law.is_some()
        && (0..nb).any(|b| m.breakable[b] != 0 && m.rec_bond.binary_search(&(b as u32)).is_err())
    {
        return Err(bad("a breakable bond without a law record"));
    }
    len("rec_slot", m.rec_slot.len(), &[0, nb])?;
    if !m.rec_slot.is_empty() {
        let index_ok = m.rec_slot.iter().enumerate().all(|(b, &s)| match s {
            crate::fracture::NO_SLOT => m.rec_bond.binary_search(&(b as u32)).is_err(),
            s => m.rec_bond.get(s as usize) == Some(&(b as u32)),
        });
        if !index_ok {
            return Err(bad("record slots do not match the record bonds"));
        }
    }
    len("debt", m.debt.len(), &[0, n])?;
    len("bc.kind", m.bc.kind.len(), &[3 * n])?;
    len("bc.u0", m.bc.u0.len(), &[3 * n])?;
    len("bc.vel", m.bc.vel.len(), &[3 * n])?;
    len("bc.t0", m.bc.t0.len(), &[3 * n])?;
    if m.payback && m.debt.len() != n {
        return Err(bad("payback on without a debt per particle"));
    }
    if m.fracture_on && m.law.is_none() {
        return Err(bad("fracture on without a law"));
    }
    if let Some(k) =
        m.bc.kind
            .iter()
            .position(|&k| k > crate::boundary::HELD_AT_ZERO)
    {
        return Err(bad(format!("boundary kind {} at DOF {k}", m.bc.kind[k])));
    }
    if m.broken.iter().chain(&m.breakable).any(|&b| b > 1) {
        return Err(bad("broken or breakable flag neither 0 nor 1"));
    }
    if let Some(b) = m
        .log
        .iter()
        .position(|b| !(b.i < b.j && (b.j as usize) < n))
    {
        return Err(bad(format!(
            "broken-bond log entry {b} names particles outside the lattice"
        )));
    }
    if m.cut > nb || m.log.len() > nb {
        return Err(bad("more bonds broken or cut than there are bonds"));
    }
    for (r, b) in m.recs.iter().zip(&m.rec_bond) {
        check_state(&r.state, &format!("bond {b}'s law record")).map_err(|e| bad(e.message))?;
    }
    if !(m.dt.is_finite() && m.dt > 0.0 && m.dt_crit.is_finite() && m.time.is_finite()) {
        return Err(bad(format!(
            "time step {}, critical step {} or time {} not finite (and > 0)",
            m.dt, m.dt_crit, m.time
        )));
    }
    m.damping.validate().map_err(|e| bad(e.message))?;
    Ok(())
}

impl Model {
    /// The model's complete state as a checkpoint (see the module doc of `checkpoint`).
    pub fn checkpoint_bytes(&self) -> Vec<u8> {
        let mut w = Vec::new();
        encode_model(self, &mut w);
        seal(CONTENT_MODEL, &w)
    }

    /// The model a checkpoint holds; refused with a message saying what is wrong with it.
    pub fn from_checkpoint_bytes(bytes: &[u8]) -> Result<Model> {
        let payload = unseal(bytes, CONTENT_MODEL)?;
        let mut r = Reader::new(payload);
        let (mut m, law_bonds) = decode_model(&mut r)?;
        validate(&m)?;
        restore_kernel(&mut m, law_bonds)?;
        Ok(m)
    }

    /// Save the checkpoint to `path` atomically (`write_atomic`).
    pub fn save_checkpoint(&self, path: &Path) -> Result<()> {
        write_atomic(path, &self.checkpoint_bytes())
            .map_err(|e| Error::invalid(format!("cannot write checkpoint {}: {e}", path.display())))
    }

    /// Load a model from the checkpoint at `path`.
    pub fn load_checkpoint(path: &Path) -> Result<Model> {
        let bytes = std::fs::read(path).map_err(|e| {
            Error::invalid(format!("cannot read checkpoint {}: {e}", path.display()))
        })?;
        Model::from_checkpoint_bytes(&bytes)
            .map_err(|e| Error::invalid(format!("{}: {}", path.display(), e.message)))
    }
}
