//! The time step's force kernel for the energy-consistent multi-body lattice, as three
//! per-particle passes (gather, no bond arrays on the hot path):
//!   1. strain: eps_p = sym(A_p B_p^-1), A_p = sum w (u_o - u_p) dx^T;
//!   2. shear stress: T_p = 1/2 sum_b l sym(q_b n^T), q_b = k_s s_b u_s,b, then M_p = T_p B_p^-1;
//!   3. force: f_p = sum_b [f_n,b e_b + w_b l (M_p + M_o) e_b] (e_b from p to o), then integrate.
//!
//! A plain particle's normal part, sum_b k_n (du . e_b) e_b, is summed in pass 1, which loads
//! the same neighbours' u anyway (`gn`), so pass 3, the step's largest, reads 9 arrays of its
//! neighbours instead of 12 (the same sums in the same order; what it gains is in
//! docs/performance.md).
//! Law bonds (breakable and intact, fracture on) are evaluated once per step between passes 1
//! and 2, in a sparse pass over their list, so each record is updated exactly once.
//!
//! On box lattices a "plain" particle (every bond an intact elastic spring with full fit
//! weight; an undamaged law bond, never past phase I, is exactly such a spring) finds its
//! neighbours by stride and its bond directions are compile-time constants, so the
//! multiplications by the 0 and +-1 components of the 18 lattice directions vanish.
//! Any other particle takes the generic path through the adjacency lists. Both paths compute
//! the same sums (to rounding); every particle's result depends only on its own inputs, so the
//! step is bit-identical for any thread count.
//!
//! Four consecutive plain particles with the same flags (same neighbours, same fit class: the
//! run of a lattice row) are computed together, one per lane (`lane::F4`), by the same
//! generic code as a single particle, so each lane does exactly the scalar operations and the
//! result is the same bit for bit. The lanes load from component-major copies of u, eps and M
//! that the kernel keeps (`u_soa`, `e_soa`, `m`), so four particles' x components are one
//! load; the chunk loops are also compiled for AVX2 and chosen at run time where the CPU has
//! it. The strains of a kernel step live only in the kernel (the model's `eps` is not
//! updated). Where many scattered readers need eps and M (the law pass over every bond, many
//! generic particles), the kernel also keeps particle-major copies (`e_aos`, `m_aos`), one
//! cache line per particle instead of one per component.

use crate::fracture::{law_bond_step, BondRecord, FitEvent, LawStep, RecordIndex};
use crate::lattice::{Lattice, SC18_FORWARD};
use crate::law::CohesiveLaw;
use crate::springs::{kinematics, ShearModel};
use crate::step::shared::SharedMut;
use crate::strain::{self, FitData, Sym3};
use rayon::prelude::*;

mod field;
mod generic;
pub(crate) mod lane;
mod stride;
use field::{Aos, AosOut, Comps, Field, Out, Soa, SoaOut};
pub(crate) use generic::Bonds;
use generic::{generic_force, generic_stress};
use lane::{F4, LANES};
use stride::{m_of, plain_m};

/// Flag bit: the particle takes the generic path.
const GENERIC: u32 = 1 << 31;
/// Bits 0-17 of the flags: which of the 18 neighbours are present.
const FULL: u32 = (1 << 18) - 1;
/// Bits 18-27: the plain particle's class (index into `Kernel::classes`).
const CLASS_SHIFT: u32 = 18;
const MAX_CLASSES: usize = 1 << 10;
/// Particles per parallel chunk (fixed, so per-chunk sums do not depend on the thread count).
pub(crate) const CHUNK: usize = 4096;

/// Per-particle classification and the kernel's per-particle scratch.
#[derive(Clone, Default)]
pub(crate) struct Kernel {
    /// Bits 0-17: neighbour in lattice direction k present (box lattices); bit 31: generic path.
    pub flags: Vec<u32>,
    /// Particle-index stride of each lattice direction (box lattices).
    stride: [isize; 18],
    /// Spacing d (m) of the box lattice.
    d: f64,
    /// M_p = T_p B_p^-1, row-major, component-major (one array per entry).
    m: Comps<9>,
    /// Component-major copies of u and eps (the lane groups load four particles at once).
    u_soa: Comps<3>,
    e_soa: Comps<6>,
    /// Plain particles: the sum over their bonds of (du . c) c / |c|^2 (the normal force over
    /// k_n), component-major, from the strain pass, which loads the same neighbours' u; the
    /// force pass then reads only M of the neighbours.
    gn: Comps<3>,
    /// Particle-major copies of eps and M, kept when many scattered readers (the law pass over
    /// every bond, many generic particles) would otherwise touch one cache line per component.
    e_aos: Vec<Sym3>,
    m_aos: Vec<[f64; 9]>,
    /// Whether this step keeps them (decided by `strains`).
    aos: bool,
    /// Particles on the generic path.
    generic: usize,
    /// Lane groups on (off: every particle alone; the results are the same bit for bit).
    lanes: bool,
    /// The lane groups' chunk functions compiled for AVX2 (detected at run time).
    avx2: bool,
    /// Fit inverses B^-1 shared by plain particles with the same neighbours (a box has at most
    /// 27 kinds), so the stride passes do not stream a per-particle inverse.
    classes: Vec<FitClass>,
    /// Intact breakable bonds that follow the law (fracture on), in increasing order.
    pub law_bonds: Vec<u32>,
    /// The record slot of each of `law_bonds`.
    pub law_slots: Vec<u32>,
    /// Flags and law list must be rebuilt before the next step.
    pub dirty: bool,
    /// Whether the flags were built with the law active (law bonds sent down the generic path).
    pub built_law_on: bool,
}

#[derive(Clone, Copy, Default)]
struct FitClass {
    mask: u32,
    inv: Sym3,
    /// B^-1 = iso I exactly (bulk particles), else 0.
    iso: f64,
}

/// The 18 lattice directions: the forward 9, then their negatives.
const fn dir(k: usize) -> [i64; 3] {
    let f = SC18_FORWARD[k % 9];
    if k < 9 {
        f
    } else {
        [-f[0], -f[1], -f[2]]
    }
}

/// What the classification reads.
pub(crate) struct Classify<'a> {
    pub broken: &'a [u8],
    pub fit_w: &'a [f64],
    pub fit_ok: &'a [bool],
    /// Breakable flags when the law is active, else None.
    pub law_breakable: Option<&'a [u8]>,
    /// The active law and the records: an undamaged law bond is a plain spring.
    pub law: Option<(&'a CohesiveLaw, &'a [BondRecord])>,
    /// Where each bond's record is.
    pub rec: RecordIndex<'a>,
    /// Per-particle fit inverses.
    pub fit_inv: &'a [Sym3],
}

impl Kernel {
    /// An empty kernel, to be built before the first step.
    pub fn new() -> Self {
        Kernel {
            dirty: true,
            lanes: true,
            avx2: avx2(),
            // Each field's components at their own cache lines in 4 KiB (`Comps`).
            u_soa: Comps::new(0),
            e_soa: Comps::new(8),
            gn: Comps::new(24),
            m: Comps::new(32),
            ..Kernel::default()
        }
    }

    /// Rebuild the flags and the law list.
    pub fn rebuild(&mut self, lat: &Lattice, c: &Classify) {
        let n = lat.num_particles();
        self.m.resize(n);
        self.u_soa.resize(n);
        self.e_soa.resize(n);
        self.gn.resize(n);
        self.flags.resize(n, 0);
        let dims = lat.dims;
        if let Some([nx, ny, _]) = dims {
            for k in 0..18 {
                let o = dir(k);
                self.stride[k] = (o[0] + o[1] * nx as i64 + o[2] * (nx * ny) as i64) as isize;
            }
            self.d = lat.spacing;
        }
        let plain_bond = |b: usize| {
            c.broken[b] == 0
                && c.fit_w[b] == 1.0
                && c.law_breakable.is_none_or(|br| {
                    br[b] == 0
                        || c.law.is_some_and(|(l, r)| {
                            c.rec.get(b).is_some_and(|s| l.undamaged(&r[s].state))
                        })
                })
        };
        self.flags
            .par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(p, f)| {
                let Some([nx, ny, nz]) = dims else {
                    *f = GENERIC;
                    return;
                };
                let (ix, iy, iz) = (p % nx, (p / nx) % ny, p / (nx * ny));
                let mut mask = 0u32;
                for k in 0..18 {
                    let o = dir(k);
                    let inside = |i: usize, o: i64, n: usize| {
                        let j = i as i64 + o;
                        j >= 0 && j < n as i64
                    };
                    if inside(ix, o[0], nx) && inside(iy, o[1], ny) && inside(iz, o[2], nz) {
                        mask |= 1 << k;
                    }
                }
                let plain = c.fit_ok[p] && lat.adj(p).all(|k| plain_bond(lat.adj_bond[k] as usize));
                *f = if plain { mask } else { GENERIC };
            });
        // Classes, in particle order; a plain particle whose inverse differs from its class's
        // (it cannot, with every bond at full weight, but nothing relies on it) goes generic.
        self.classes.clear();
        for (p, f) in self.flags.iter_mut().enumerate() {
            if *f & GENERIC != 0 {
                continue;
            }
            let inv = c.fit_inv[p];
            let idx = match self.classes.iter().position(|k| k.mask == *f) {
                Some(i) => i,
                None if self.classes.len() < MAX_CLASSES => {
                    let iso = if inv[3] == 0.0
                        && inv[4] == 0.0
                        && inv[5] == 0.0
                        && inv[0] == inv[1]
                        && inv[1] == inv[2]
                    {
                        inv[0]
                    } else {
                        0.0
                    };
                    self.classes.push(FitClass { mask: *f, inv, iso });
                    self.classes.len() - 1
                }
                None => {
                    *f = GENERIC;
                    continue;
                }
            };
            if self.classes[idx].inv != inv {
                *f = GENERIC;
                continue;
            }
            *f |= (idx as u32) << CLASS_SHIFT;
        }
        self.generic = self.flags.iter().filter(|&&f| f & GENERIC != 0).count();
        self.law_bonds.clear();
        self.law_slots.clear();
        if let Some(br) = c.law_breakable {
            self.law_bonds.extend(
                (0..lat.num_bonds())
                    .filter(|&b| br[b] != 0 && c.broken[b] == 0)
                    .map(|b| b as u32),
            );
            self.law_slots.extend(self.law_bonds.iter().map(|&b| {
                c.rec
                    .get(b as usize)
                    .expect("a breakable bond holds a law record") as u32
            }));
        }
        self.dirty = false;
        self.built_law_on = c.law_breakable.is_some();
    }

    /// Lane groups on or off, and their AVX2 build where the CPU has it: the results are the
    /// same bit for bit either way (the tests check it).
    pub fn set_simd(&mut self, lanes: bool, wide: bool) {
        self.lanes = lanes;
        self.avx2 = wide && avx2();
    }

    /// Whether the AVX2 builds run (set and available).
    pub fn avx2(&self) -> bool {
        self.avx2
    }

    /// The strains of the last strain pass, for scattered reads.
    fn eps_field(&self) -> Field<'_, 6> {
        if self.aos {
            Field::Aos(&self.e_aos)
        } else {
            Field::Soa(Soa::of(&self.e_soa))
        }
    }

    /// Send particle p down the generic path from now on.
    pub fn mark_generic(&mut self, p: usize) {
        if let Some(f) = self.flags.get_mut(p) {
            self.generic += (*f & GENERIC == 0) as usize;
            *f |= GENERIC;
        }
    }

    /// The model's particle strains outside a step (`Model::strains_of` and its readers),
    /// particle-major in the buffer of the kernel's component-major strains `e_soa`, sized
    /// for n particles. The two never live at once: a kernel pass writes `e_soa` whole (the
    /// strain pass) before any reads it, and the model's strains are refitted before every
    /// read, so one buffer serves both (the model held a copy of its own before).
    pub fn eps_scratch_mut(&mut self, n: usize) -> &mut [Sym3] {
        if self.e_soa.len() != n || self.e_soa.bytes() == 0 {
            self.e_soa.resize(n);
        }
        self.e_soa.rows_mut()
    }

    /// The strains `eps_scratch_mut` left (sized by it).
    pub fn eps_scratch(&self) -> &[Sym3] {
        self.e_soa.rows()
    }

    /// Heap bytes of the kernel's buffers, buffer by buffer.
    pub fn breakdown(&self) -> Vec<(&'static str, usize)> {
        fn v<T>(x: &Vec<T>) -> usize {
            x.capacity() * std::mem::size_of::<T>()
        }
        vec![
            ("kernel.flags", v(&self.flags)),
            ("kernel.m", self.m.bytes()),
            ("kernel.u_soa", self.u_soa.bytes()),
            ("kernel.e_soa", self.e_soa.bytes()),
            ("kernel.gn", self.gn.bytes()),
            ("kernel.e_aos", v(&self.e_aos)),
            ("kernel.m_aos", v(&self.m_aos)),
            ("kernel.classes", v(&self.classes)),
            ("kernel.law_bonds", v(&self.law_bonds)),
            ("kernel.law_slots", v(&self.law_slots)),
        ]
    }
}

// ---- the passes -----------------------------------------------------------------------------

/// Whether lane groups of four particles start at chunk offset i: four plain particles with
/// the same flags (so the same neighbours and fit class), inside the chunk.
#[inline(always)]
fn group_at(flags: &[u32], p: usize, i: usize, len: usize) -> bool {
    if i + LANES > len {
        return false;
    }
    let f = flags[p];
    f & GENERIC == 0 && flags[p + 1] == f && flags[p + 2] == f && flags[p + 3] == f
}

/// The plain pass `stride::$f` for a particle (or lane group) with neighbour mask `$mask`:
/// its instance without neighbour tests when all 18 neighbours are present, else the testing
/// one (the same sums either way).
macro_rules! plain {
    ($f:ident::<$($t:tt),*>($mask:expr, $($arg:expr),*)) => {
        if $mask == FULL {
            stride::$f::<$($t,)* false>($($arg),*)
        } else {
            stride::$f::<$($t,)* true>($($arg),*)
        }
    };
}

/// Walk particles first..end in order: generic ones, lane groups of four plain particles
/// with the same flags, and single plain particles (lanes off, row ends, chunk ends), running
/// the given block for each with the particle index (and, for plain ones, the neighbour mask
/// and fit class) bound. A macro rather than a function taking closures, so that the blocks
/// are compiled inside the caller, the AVX2 build included (closures were not inlined there).
macro_rules! walk {
    ($flags:expr, $classes:expr, $lanes:expr, $first:expr, $end:expr,
     generic($p0:ident) => $generic:block,
     group($p1:ident, $m1:ident, $c1:ident) => $group:block,
     single($p2:ident, $m2:ident, $c2:ident) => $single:block $(,)?) => {{
        let (flags, classes): (&[u32], &[FitClass]) = ($flags, $classes);
        let (first, end): (usize, usize) = ($first, $end);
        let len = end - first;
        let mut i = 0;
        while i < len {
            let p = first + i;
            let f = flags[p];
            if f & GENERIC != 0 {
                let $p0 = p;
                $generic
                i += 1;
                continue;
            }
            let (mask, class) = (f & FULL, &classes[(f >> CLASS_SHIFT) as usize]);
            if $lanes && group_at(flags, p, i, len) {
                let ($p1, $m1, $c1) = (p, mask, class);
                $group
                i += LANES;
            } else {
                let ($p2, $m2, $c2) = (p, mask, class);
                $single
                i += 1;
            }
        }
    }};
}

/// What the strain pass reads.
struct StrainIn<'a> {
    flags: &'a [u32],
    stride: &'a [isize; 18],
    d: f64,
    classes: &'a [FitClass],
    lanes: bool,
    lat: &'a Lattice,
    fit: FitData<'a>,
    inv: &'a [Sym3],
    ok: &'a [bool],
    u: &'a [[f64; 3]],
    u4: Soa<'a, 3>,
    e_out: Out<6>,
    gn_out: SoaOut<3>,
}

/// The strain pass over particles first..end.
/// SAFETY: these particles are written by no other thread.
#[inline(always)]
unsafe fn strain_chunk<const AOS: bool>(x: &StrainIn, first: usize, end: usize) {
    let (stride, d) = (x.stride, x.d);
    walk!(x.flags, x.classes, x.lanes, first, end,
        generic(p) => {
            let g = strain::gradient_at(x.lat, x.fit, &x.inv[p], x.ok[p], x.u, p);
            let e = strain::sym_part(&g);
            x.e_out.put::<AOS>(p, &e);
        },
        group(p, mask, class) => {
            let (e, g): ([F4; 6], [F4; 3]) =
                plain!(strain::<_, _>(mask, &x.u4, p, mask, stride, d, class));
            x.e_out.put4::<AOS>(p, &e);
            x.gn_out.put4(p, &g);
        },
        single(p, mask, class) => {
            let (e, g): (Sym3, [f64; 3]) =
                plain!(strain::<_, _>(mask, &Aos(x.u), p, mask, stride, d, class));
            x.e_out.put::<AOS>(p, &e);
            x.gn_out.put(p, &g);
        },
    );
}

/// The same, compiled for AVX2 (wider registers, the same operations).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn strain_chunk_avx2<const AOS: bool>(x: &StrainIn, first: usize, end: usize) {
    strain_chunk::<AOS>(x, first, end)
}

/// Whether this CPU has AVX2 for the lane groups.
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Run a chunk function compiled for AVX2 where the CPU has it; with `aos`, its instance that
/// also writes the particle-major copies.
macro_rules! dispatch {
    ($avx:expr, $plain:path, $wide:path, $($arg:expr),*) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if $avx {
                $wide($($arg),*)
            } else {
                $plain($($arg),*)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $avx;
            $plain($($arg),*)
        }
    }};
    ($avx:expr, aos $aos:expr, $plain:ident, $wide:ident, $($arg:expr),*) => {{
        if $aos {
            dispatch!($avx, $plain::<true>, $wide::<true>, $($arg),*)
        } else {
            dispatch!($avx, $plain::<false>, $wide::<false>, $($arg),*)
        }
    }};
}

/// Pass 1: particle strains into the kernel (component-major, and particle-major where this
/// step keeps that copy), after a component-major copy of `u` for the lane groups of this pass
/// and of `force_chunk`.
pub(crate) fn strains(
    k: &mut Kernel,
    lat: &Lattice,
    fit: FitData,
    inv: &[Sym3],
    ok: &[bool],
    u: &[[f64; 3]],
) {
    let Kernel {
        flags,
        stride,
        d,
        classes,
        u_soa,
        e_soa,
        gn,
        e_aos,
        m_aos,
        aos,
        generic,
        law_bonds,
        lanes,
        avx2,
        ..
    } = k;
    let n = flags.len();
    assert!(u.len() == n && inv.len() == n && ok.len() == n);
    // Particle-major copies for this step's scattered readers when there are many: the law
    // pass over (nearly) every bond, or one particle in 16 on the generic path.
    *aos = law_bonds.len() >= n || 16 * *generic >= n;
    if *aos {
        e_aos.resize(n, [0.0; 6]);
        m_aos.resize(n, [0.0; 9]);
    }
    let u_out = SoaOut::of(u_soa);
    assert!(u_out.1 == u.len());
    u.par_chunks(CHUNK).enumerate().for_each(|(c, uc)| {
        for (i, x) in uc.iter().enumerate() {
            // SAFETY: in bounds (asserted), and chunk c alone writes its particles.
            unsafe { u_out.put(c * CHUNK + i, x) };
        }
    });
    let e_out = SoaOut::of(e_soa);
    let gn_out = SoaOut::of(gn);
    assert!(e_out.1 == n && gn_out.1 == n);
    let x = StrainIn {
        flags,
        stride,
        d: *d,
        classes,
        lanes: *lanes,
        lat,
        fit,
        inv,
        ok,
        u,
        u4: Soa::of(u_soa),
        e_out: Out {
            soa: e_out,
            aos: AosOut::of(e_aos),
        },
        gn_out,
    };
    let (avx, aos) = (*avx2, *aos);
    (0..n.div_ceil(CHUNK)).into_par_iter().for_each(|c| {
        let (first, end) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        // SAFETY: chunk c alone writes its particles; the stride reads are in bounds (`pair`).
        unsafe { dispatch!(avx, aos aos, strain_chunk, strain_chunk_avx2, &x, first, end) }
    });
}

/// What the law pass reports, in bond order.
pub(crate) struct LawPassOut {
    /// Breaks and fit-weight drops.
    pub events: Vec<FitEvent>,
    /// Bonds that left the undamaged state in this step: their particles must take the generic
    /// path from this step's stress pass on.
    pub damaged_now: Vec<u32>,
    /// Energy the law bonds created in this step (J, see `fracture::law_response`), summed
    /// chunk by chunk in bond order (the same bits for any thread count).
    pub created: f64,
    /// The bonds whose net creation changed in this step and by how much (J; see
    /// `fracture::law_response`), in bond order.
    pub owed_by: Vec<(u32, f64)>,
}

/// Law pass: every intact law bond's normal force and shear scale into `out[s]`, its record
/// `recs[s]` advanced once (`fracture::law_bond_step`), s its record slot.
#[allow(clippy::too_many_arguments)]
pub(crate) fn law_pass(
    k: &Kernel,
    lat: &Lattice,
    lp: &LawStep,
    kn: f64,
    ks: f64,
    u: &[[f64; 3]],
    broken: &[u8],
    fit_w: &[f64],
    recs: &mut [BondRecord],
    out: &mut [[f64; 3]],
) -> LawPassOut {
    let (rp, op) = (SharedMut::of(recs), SharedMut::of(out));
    let (nrec, nout) = (recs.len(), out.len());
    let eps = k.eps_field();
    // Per chunk: events, newly damaged bonds, energy created, (bond, owed).
    type ChunkOut = (Vec<FitEvent>, Vec<u32>, f64, Vec<(u32, f64)>);
    assert!(k.law_slots.len() == k.law_bonds.len());
    let lists: Vec<ChunkOut> = k
        .law_bonds
        .par_chunks(CHUNK)
        .zip(k.law_slots.par_chunks(CHUNK))
        .map(|(chunk, slots)| {
            let (rp, op) = (rp, op);
            let mut evs = Vec::new();
            let mut damaged = Vec::new();
            let mut created = 0.0;
            let mut owed_by = Vec::new();
            for (&b, &s) in chunk.iter().zip(slots) {
                let (b, s) = (b as usize, s as usize);
                if broken[b] != 0 {
                    continue;
                }
                assert!(s < nrec && s < nout);
                // SAFETY: law_bonds holds each bond once and each bond has its own slot, so no
                // two iterations touch the same record or output slot; s is in bounds (checked
                // above).
                let (rec, o) = unsafe { (rp.at(s), op.at(s)) };
                let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                let (n, l) = lat.geom(b);
                let (ei, ej) = (eps.at(i), eps.at(j));
                let kin = kinematics(ShearModel::MultiBody, n, l, &u[i], &u[j], &ei, &ej);
                let x = law_bond_step(lp, kn, ks, &kin, rec, lat, u, b, fit_w[b]);
                created += x.created;
                if x.owed != 0.0 {
                    owed_by.push((b as u32, x.owed));
                }
                *o = [x.response.fnorm, x.response.shear_scale, 0.0];
                if x.damaged_now {
                    damaged.push(b as u32);
                }
                evs.extend(x.event);
            }
            (evs, damaged, created, owed_by)
        })
        .collect();
    let mut res = LawPassOut {
        events: Vec::new(),
        damaged_now: Vec::new(),
        created: 0.0,
        owed_by: Vec::new(),
    };
    for (e, d, c, cb) in lists {
        res.events.extend(e);
        res.damaged_now.extend(d);
        res.created += c;
        res.owed_by.extend(cb);
    }
    res
}

/// What the stress pass reads.
struct StressIn<'a> {
    flags: &'a [u32],
    stride: &'a [isize; 18],
    classes: &'a [FitClass],
    lanes: bool,
    scale: f64,
    ks: f64,
    lat: &'a Lattice,
    bonds: &'a Bonds<'a>,
    inv: &'a [Sym3],
    eps: Soa<'a, 6>,
    e_field: Field<'a, 6>,
    m_out: Out<9>,
}

/// The stress pass over particles first..end.
/// SAFETY: these particles are written by no other thread.
#[inline(always)]
unsafe fn stress_chunk<const AOS: bool>(x: &StressIn, first: usize, end: usize) {
    let (stride, scale) = (x.stride, x.scale);
    walk!(x.flags, x.classes, x.lanes, first, end,
        generic(p) => {
            let t = generic_stress(x.lat, x.bonds, x.ks, &x.e_field, p);
            let m = m_of(&t, &x.inv[p]);
            x.m_out.put::<AOS>(p, &m);
        },
        group(p, mask, class) => {
            let t: [F4; 6] = plain!(stress::<_, _>(mask, &x.eps, p, mask, stride));
            let m = plain_m(&t, scale, class);
            x.m_out.put4::<AOS>(p, &m);
        },
        single(p, mask, class) => {
            let t: Sym3 = plain!(stress::<_, _>(mask, &x.eps, p, mask, stride));
            let m = plain_m(&t, scale, class);
            x.m_out.put::<AOS>(p, &m);
        },
    );
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn stress_chunk_avx2<const AOS: bool>(x: &StressIn, first: usize, end: usize) {
    stress_chunk::<AOS>(x, first, end)
}

/// Pass 2: M_p = T_p B_p^-1 into `k.m`, from the strains of the last `strains` pass.
pub(crate) fn stress(k: &mut Kernel, lat: &Lattice, bonds: &Bonds, ks: f64, inv: &[Sym3]) {
    let Kernel {
        flags,
        stride,
        d,
        m,
        classes,
        e_soa,
        e_aos,
        m_aos,
        aos,
        lanes,
        avx2,
        ..
    } = k;
    let n = flags.len();
    let m_out = SoaOut::of(m);
    let aos = *aos;
    assert!(!aos || (e_aos.len() == n && m_aos.len() == n));
    assert!(m_out.1 == n && inv.len() == n && e_soa.len() == n);
    let x = StressIn {
        flags,
        stride,
        classes,
        lanes: *lanes,
        scale: 0.25 * ks * *d * *d,
        ks,
        lat,
        bonds,
        inv,
        eps: Soa::of(e_soa),
        e_field: if aos {
            Field::Aos(e_aos)
        } else {
            Field::Soa(Soa::of(e_soa))
        },
        m_out: Out {
            soa: m_out,
            aos: AosOut::of(m_aos),
        },
    };
    let avx = *avx2;
    (0..n.div_ceil(CHUNK)).into_par_iter().for_each(|c| {
        let (first, end) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        // SAFETY: chunk c alone writes its particles; the stride reads are in bounds (`pair`).
        unsafe { dispatch!(avx, aos aos, stress_chunk, stress_chunk_avx2, &x, first, end) }
    });
}

/// What the force pass reads.
struct ForceIn<'a> {
    k: &'a Kernel,
    lat: &'a Lattice,
    bonds: &'a Bonds<'a>,
    kn: f64,
    u: &'a [[f64; 3]],
}

/// Pass 3 over particles first..first + len: their internal forces (N), component-major
/// into `out` (lane-contiguous stores keep the compiler vectorising across lanes).
/// SAFETY: u is what the last `strains` pass saw (its normal sums `gn` are read).
#[inline(always)]
unsafe fn force_chunk_in(x: &ForceIn, first: usize, out: &mut ForceBuf, len: usize) {
    let k = x.k;
    let (stride, d, kn) = (&k.stride, k.d, x.kn);
    let (g, m) = (Soa::of(&k.gn), Soa::of(&k.m));
    let m_field = if k.aos {
        Field::Aos(&k.m_aos[..])
    } else {
        Field::Soa(m)
    };
    walk!(&k.flags, &k.classes, k.lanes, first, first + len,
        generic(p) => {
            out[p - first] = generic_force(x.lat, x.bonds, kn, x.u, &m_field, p);
        },
        group(p, mask, _class) => {
            let g: [F4; 3] = plain!(force::<_, _, _>(mask, &g, &m, p, mask, stride, kn, d));
            // Through memory, so that the compiler does not vectorise the computation along
            // these particle-major stores instead of along the lanes.
            let g = std::hint::black_box(g);
            for l in 0..LANES {
                out[p - first + l] = [g[0].0[l], g[1].0[l], g[2].0[l]];
            }
        },
        single(p, mask, _class) => {
            out[p - first] =
                plain!(force::<_, _, _>(mask, &g, &m, p, mask, stride, kn, d));
        },
    );
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn force_chunk_avx2(x: &ForceIn, first: usize, out: &mut ForceBuf, len: usize) {
    force_chunk_in(x, first, out, len)
}

/// One chunk's forces, component-major: out[a][i] is component a of particle first + i.
pub(crate) type ForceBuf = [[f64; 3]; CHUNK];

/// Pass 3: the internal forces (N) of particles first..first + len (len <= CHUNK) into
/// `out`, for the `u` the last `strains` pass saw and the M of the last `stress` pass.
#[allow(clippy::too_many_arguments)]
pub(crate) fn force_chunk(
    k: &Kernel,
    lat: &Lattice,
    bonds: &Bonds,
    kn: f64,
    u: &[[f64; 3]],
    first: usize,
    len: usize,
    out: &mut ForceBuf,
) {
    let n = k.flags.len();
    assert!(first + len <= n && len <= CHUNK && u.len() == n);
    assert!(k.u_soa.len() == n && k.m.len() == n && k.gn.len() == n);
    assert!(!k.aos || k.m_aos.len() == n);
    if let Some(p) = (first < n).then_some(first) {
        // The normal sums read here are the strain pass's, of this u.
        assert!((0..3).all(|a| k.u_soa.comp(a)[p].to_bits() == u[p][a].to_bits()));
    }
    let x = ForceIn {
        k,
        lat,
        bonds,
        kn,
        u,
    };
    // SAFETY: sizes asserted; the stride reads are in bounds (`pair`).
    unsafe {
        dispatch!(
            k.avx2,
            force_chunk_in,
            force_chunk_avx2,
            &x,
            first,
            out,
            len
        )
    }
}
