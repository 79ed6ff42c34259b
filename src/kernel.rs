//! The time step's force kernel for the energy-consistent multi-body lattice, as three
//! per-particle passes (gather, no bond arrays on the hot path):
//!   1. strain: eps_p = sym(A_p B_p^-1), A_p = sum w (u_o - u_p) dx^T;
//!   2. shear stress: T_p = 1/2 sum_b l sym(q_b n^T), q_b = k_s s_b u_s,b, then M_p = T_p B_p^-1;
//!   3. force: f_p = sum_b [f_n,b e_b + w_b l (M_p + M_o) e_b] (e_b from p to o), then integrate.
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

use crate::fracture::{law_response, BondRecord, DamagedShear, LawVariable};
use crate::lattice::{Lattice, SC18_FORWARD};
use crate::law::CohesiveLaw;
use crate::model::{FitEvent, FitWeight};
use crate::springs::{kinematics, ShearModel};
use crate::strain::{self, FitData, Sym3};
use rayon::prelude::*;

mod lane;
use lane::{Lane, F4, LANES};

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
    m: [Vec<f64>; 9],
    /// Component-major copies of u and eps (the lane groups load four particles at once).
    u_soa: [Vec<f64>; 3],
    e_soa: [Vec<f64>; 6],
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
    /// The active law and the bonds' records: an undamaged law bond is a plain spring.
    pub law: Option<(&'a CohesiveLaw, &'a [BondRecord])>,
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
            ..Kernel::default()
        }
    }

    /// Rebuild the flags and the law list.
    pub fn rebuild(&mut self, lat: &Lattice, c: &Classify) {
        let n = lat.num_particles();
        for a in self
            .m
            .iter_mut()
            .chain(self.u_soa.iter_mut())
            .chain(self.e_soa.iter_mut())
        {
            a.resize(n, 0.0);
        }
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
                    br[b] == 0 || c.law.is_some_and(|(l, r)| l.undamaged(&r[b].state))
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
        if let Some(br) = c.law_breakable {
            self.law_bonds.extend(
                (0..lat.num_bonds())
                    .filter(|&b| br[b] != 0 && c.broken[b] == 0)
                    .map(|b| b as u32),
            );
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

    pub fn bytes(&self) -> usize {
        let soa: usize = self
            .m
            .iter()
            .chain(self.u_soa.iter())
            .chain(self.e_soa.iter())
            .map(|a| a.capacity() * 8)
            .sum::<usize>()
            + self.e_aos.capacity() * 48
            + self.m_aos.capacity() * 72;
        self.flags.capacity() * 4 + soa + self.law_bonds.capacity() * 4
    }
}

// ---- compile-time direction algebra --------------------------------------------------------
// Accumulators start at -0.0 (x + -0.0 == x exactly, so the compiler drops the add) and every
// term of a zero direction component is skipped at compile time.

/// 1 / |c|^2 of an integer lattice direction.
#[inline(always)]
const fn inv_len2(x: i32, y: i32, z: i32) -> f64 {
    if x * x + y * y + z * z == 1 {
        1.0
    } else {
        0.5
    }
}

#[inline(always)]
fn c<T: Lane>(x: i32) -> T {
    T::splat(x as f64)
}

#[inline(always)]
fn dot_c<T: Lane, const X: i32, const Y: i32, const Z: i32>(v: &[T; 3]) -> T {
    let mut s = T::splat(-0.0);
    if X != 0 {
        s += c::<T>(X) * v[0];
    }
    if Y != 0 {
        s += c::<T>(Y) * v[1];
    }
    if Z != 0 {
        s += c::<T>(Z) * v[2];
    }
    s
}

/// Row-major 3x3 times c.
#[inline(always)]
fn mat_c<T: Lane, const X: i32, const Y: i32, const Z: i32>(m: &[T; 9]) -> [T; 3] {
    let mut v = [T::splat(-0.0); 3];
    for r in 0..3 {
        if X != 0 {
            v[r] += c::<T>(X) * m[3 * r];
        }
        if Y != 0 {
            v[r] += c::<T>(Y) * m[3 * r + 1];
        }
        if Z != 0 {
            v[r] += c::<T>(Z) * m[3 * r + 2];
        }
    }
    v
}

/// Strain pass term: a += (u_o - u_p) c^T (the factor d is applied once per particle).
#[inline(always)]
fn strain_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(a: &mut [[T; 3]; 3], du: &[T; 3]) {
    for r in 0..3 {
        if X != 0 {
            a[r][0] += c::<T>(X) * du[r];
        }
        if Y != 0 {
            a[r][1] += c::<T>(Y) * du[r];
        }
        if Z != 0 {
            a[r][2] += c::<T>(Z) * du[r];
        }
    }
}

/// Shear-stress pass term: t += S_c(es) = sym(h' c^T), h' = P_c (es c) the part of es c normal
/// to c, es = eps_p + eps_o (the factor k_s d^2 / 4 is applied once per particle). In closed
/// form, so the exact cancellations of P_c cost nothing: for an axis c = +-e_a,
/// S = eps_ab / 2 on the off-diagonals ab (b != a); for a face diagonal c = s_a e_a + s_b e_b
/// (third axis g, r = s_a s_b), S_aa = -S_bb = (eps_aa - eps_bb) / 2,
/// S_ag = (eps_ga + r eps_gb) / 2, S_bg = r S_ag, and 0 elsewhere. S_c = S_-c.
#[inline(always)]
fn stress_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(t: &mut [T; 6], es: &[T; 6]) {
    // Sym3 index of the diagonal of axis a and of the off-diagonal of axes (a, b).
    const fn diag(a: usize) -> usize {
        a
    }
    const fn off(a: usize, b: usize) -> usize {
        // [xx, yy, zz, yz, xz, xy]
        3 + (3 - a - b)
    }
    let half = T::splat(0.5);
    let cc = [X, Y, Z];
    let nz = (X != 0) as usize + (Y != 0) as usize + (Z != 0) as usize;
    if nz == 1 {
        let a = if X != 0 {
            0
        } else if Y != 0 {
            1
        } else {
            2
        };
        for b in 0..3 {
            if b != a {
                t[off(a, b)] += half * es[off(a, b)];
            }
        }
    } else {
        let g = if X == 0 {
            0
        } else if Y == 0 {
            1
        } else {
            2
        };
        let (a, b) = match g {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let r = T::splat((cc[a] * cc[b]) as f64);
        let delta = half * (es[diag(a)] - es[diag(b)]);
        t[diag(a)] += delta;
        t[diag(b)] -= delta;
        let sag = half * (es[off(g, a)] + r * es[off(g, b)]);
        t[off(a, g)] += sag;
        t[off(b, g)] += r * sag;
    }
}

/// Force pass term: normal part gn += (du . c) c / |c|^2 (times k_n later), multi-body part
/// gm += M_o c (times d later), and for a single neighbour the direction sum cs += c of the
/// M_p term (a pair's c and -c cancel).
#[inline(always)]
fn force_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(
    gn: &mut [T; 3],
    gm: &mut [T; 3],
    cs: &mut [i32; 3],
    du: &[T; 3],
    mo: &[T; 9],
) {
    normal_dir::<T, X, Y, Z>(gn, du);
    let v = mat_c::<T, X, Y, Z>(mo);
    for r in 0..3 {
        gm[r] += v[r];
    }
    cs[0] += X;
    cs[1] += Y;
    cs[2] += Z;
}

/// Normal part of a force pass term: gn += (du . c) c / |c|^2 (times k_n later).
#[inline(always)]
fn normal_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(gn: &mut [T; 3], du: &[T; 3]) {
    let s = dot_c::<T, X, Y, Z>(du) * T::splat(inv_len2(X, Y, Z));
    if X != 0 {
        gn[0] += c::<T>(X) * s;
    }
    if Y != 0 {
        gn[1] += c::<T>(Y) * s;
    }
    if Z != 0 {
        gn[2] += c::<T>(Z) * s;
    }
}

/// Force pass term of an opposite pair p + c, p - c: du = (u_+ - u_p) + (u_- - u_p) in the
/// normal part, M_+ c - M_- c in the multi-body part.
#[inline(always)]
fn force_pair<T: Lane, const X: i32, const Y: i32, const Z: i32>(
    gn: &mut [T; 3],
    gm: &mut [T; 3],
    du: &[T; 3],
    ma: &[T; 9],
    mb: &[T; 9],
) {
    normal_dir::<T, X, Y, Z>(gn, du);
    let (va, vb) = (mat_c::<T, X, Y, Z>(ma), mat_c::<T, X, Y, Z>(mb));
    for r in 0..3 {
        gm[r] += va[r] - vb[r];
    }
}

/// Calls `$m!(k, x, y, z)` for the 9 forward directions c = dir(k); dir(k + 9) = -c.
macro_rules! each_pair {
    ($m:ident) => {
        $m!(0, 1, 0, 0);
        $m!(1, 0, 1, 0);
        $m!(2, 0, 0, 1);
        $m!(3, 1, 1, 0);
        $m!(4, -1, 1, 0);
        $m!(5, 1, 0, 1);
        $m!(6, -1, 0, 1);
        $m!(7, 0, 1, 1);
        $m!(8, 0, -1, 1);
    };
}

/// The full 3x3 of a symmetric [xx, yy, zz, yz, xz, xy].
#[inline(always)]
fn sym_full<T: Lane>(s: &[T; 6]) -> [[T; 3]; 3] {
    [[s[0], s[5], s[4]], [s[5], s[1], s[3]], [s[4], s[3], s[2]]]
}

/// a s for a 3x3 `a` and a symmetric `s` (as `strain::times_sym`, term for term).
#[inline(always)]
fn times_sym<T: Lane>(a: &[[T; 3]; 3], s: &Sym3) -> [[T; 3]; 3] {
    let b = sym_full(&s.map(T::splat));
    let mut g = [[T::splat(0.0); 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            g[r][c] = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
        }
    }
    g
}

/// Symmetric part of a 3x3 (as `strain::sym_part`).
#[inline(always)]
fn sym_part<T: Lane>(g: &[[T; 3]; 3]) -> [T; 6] {
    let half = T::splat(0.5);
    [
        g[0][0],
        g[1][1],
        g[2][2],
        half * (g[1][2] + g[2][1]),
        half * (g[0][2] + g[2][0]),
        half * (g[0][1] + g[1][0]),
    ]
}

/// M = T B^-1 (row-major) for symmetric T and B^-1.
#[inline(always)]
fn m_of<T: Lane>(t: &[T; 6], bi: &Sym3) -> [T; 9] {
    let m = times_sym(&sym_full(t), bi);
    [
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    ]
}

#[inline(always)]
fn sub<T: Lane>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn add6<T: Lane>(a: &[T; 6], b: &[T; 6]) -> [T; 6] {
    [
        a[0] + b[0],
        a[1] + b[1],
        a[2] + b[2],
        a[3] + b[3],
        a[4] + b[4],
        a[5] + b[5],
    ]
}

// ---- where the stride kernels read from ------------------------------------------------------

/// A per-particle field the stride kernels read, as `T` (one particle or a lane group).
trait Src<T, const N: usize> {
    /// The field at particle q (lanes: q..q + LANES). SAFETY: in bounds.
    unsafe fn get(&self, q: usize) -> [T; N];
}

/// Particle-major storage (the model's own arrays).
#[derive(Clone, Copy)]
struct Aos<'a, const N: usize>(&'a [[f64; N]]);

impl<const N: usize> Src<f64, N> for Aos<'_, N> {
    #[inline(always)]
    unsafe fn get(&self, q: usize) -> [f64; N] {
        debug_assert!(q < self.0.len());
        *self.0.get_unchecked(q)
    }
}

/// Component-major storage (the kernel's copies), one slice per component.
#[derive(Clone, Copy)]
pub(crate) struct Soa<'a, const N: usize>([&'a [f64]; N]);

impl<const N: usize> Src<f64, N> for Soa<'_, N> {
    #[inline(always)]
    unsafe fn get(&self, q: usize) -> [f64; N] {
        std::array::from_fn(|c| {
            debug_assert!(q < self.0[c].len());
            *self.0[c].get_unchecked(q)
        })
    }
}

impl<const N: usize> Src<F4, N> for Soa<'_, N> {
    #[inline(always)]
    unsafe fn get(&self, q: usize) -> [F4; N] {
        std::array::from_fn(|c| F4::load(self.0[c], q))
    }
}

impl<'a, const N: usize> Soa<'a, N> {
    fn of(v: &'a [Vec<f64>; N]) -> Self {
        Soa(std::array::from_fn(|c| &v[c][..]))
    }
    /// The field at particle q, checked.
    #[inline(always)]
    fn at(&self, q: usize) -> [f64; N] {
        std::array::from_fn(|c| self.0[c][q])
    }
}

/// A per-particle field as the scattered readers (law pass, generic paths) see it: the
/// particle-major copy where the kernel keeps one, else the component-major one.
#[derive(Clone, Copy)]
enum Field<'a, const N: usize> {
    Aos(&'a [[f64; N]]),
    Soa(Soa<'a, N>),
}

impl<const N: usize> Field<'_, N> {
    #[inline(always)]
    fn at(&self, q: usize) -> [f64; N] {
        match self {
            Field::Aos(a) => a[q],
            Field::Soa(s) => s.at(q),
        }
    }
}

/// Raw particle-major output, written at disjoint particle indices by the parallel chunks
/// (written only by the chunk functions built for a step that keeps the copy).
#[derive(Clone, Copy)]
struct AosOut<const N: usize>(*mut [f64; N], usize);
unsafe impl<const N: usize> Send for AosOut<N> {}
unsafe impl<const N: usize> Sync for AosOut<N> {}

impl<const N: usize> AosOut<N> {
    fn of(v: &mut [[f64; N]]) -> Self {
        AosOut(v.as_mut_ptr(), v.len())
    }
    /// SAFETY: q < len, and no other thread writes particle q.
    #[inline(always)]
    unsafe fn put(&self, q: usize, x: &[f64; N]) {
        debug_assert!(q < self.1);
        *self.0.add(q) = *x;
    }
    /// SAFETY: q + LANES <= len, and no other thread writes these particles.
    #[inline(always)]
    unsafe fn put4(&self, q: usize, x: &[F4; N]) {
        debug_assert!(q + LANES <= self.1);
        // Through memory, so that the compiler does not vectorise the computation along
        // these particle-major stores instead of along the lanes.
        let x = std::hint::black_box(*x);
        for l in 0..LANES {
            *self.0.add(q + l) = std::array::from_fn(|c| x[c].0[l]);
        }
    }
}

/// Raw component-major output, written at disjoint particle indices by the parallel chunks.
#[derive(Clone, Copy)]
struct SoaOut<const N: usize>([*mut f64; N], usize);
unsafe impl<const N: usize> Send for SoaOut<N> {}
unsafe impl<const N: usize> Sync for SoaOut<N> {}

impl<const N: usize> SoaOut<N> {
    fn of(v: &mut [Vec<f64>; N]) -> Self {
        let len = v[0].len();
        assert!(v.iter().all(|x| x.len() == len));
        SoaOut(std::array::from_fn(|c| v[c].as_mut_ptr()), len)
    }
    /// SAFETY: q < len, and no other thread writes particle q.
    #[inline(always)]
    unsafe fn put(&self, q: usize, x: &[f64; N]) {
        debug_assert!(q < self.1);
        for (p, x) in self.0.iter().zip(x) {
            *p.add(q) = *x;
        }
    }
    /// SAFETY: q + LANES <= len, and no other thread writes these particles.
    #[inline(always)]
    unsafe fn put4(&self, q: usize, x: &[F4; N]) {
        debug_assert!(q + LANES <= self.1);
        for (p, x) in self.0.iter().zip(x) {
            for l in 0..LANES {
                *p.add(q + l) = x.0[l];
            }
        }
    }
}

// ---- plain particles (box lattice, stride neighbours) ---------------------------------------

/// Pair k of particle p: whether p + c and p - c exist (c = dir(k)), and their indices (only
/// meaningful where they exist). SAFETY of the reads at these indices: a plain particle's
/// flags come from `Kernel::rebuild`, which sets direction bit k only when p + stride[k] lies
/// inside the box; lanes of a group share their flags, so each lane's neighbour exists too.
#[inline(always)]
fn pair<const CHECK: bool>(
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    k: usize,
) -> (bool, bool, usize, usize) {
    (
        !CHECK || mask & (1 << k) != 0,
        !CHECK || mask & (1 << (k + 9)) != 0,
        (p as isize).wrapping_add(stride[k]) as usize,
        (p as isize).wrapping_add(stride[k + 9]) as usize,
    )
}

// Opposite neighbours p + c and p - c are taken together where both exist: the pair's terms
// share one evaluation of the direction algebra (u_p cancels from the strain, the shear
// operator is even in c, the multi-body term odd), which halves the work in the bulk.

#[inline(always)]
unsafe fn plain_strain<T: Lane, S: Src<T, 3>, const CHECK: bool>(
    u: &S,
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    d: f64,
    class: &FitClass,
) -> [T; 6] {
    let up = u.get(p);
    let mut a = [[T::splat(0.0); 3]; 3];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                strain_dir::<T, { $x }, { $y }, { $z }>(&mut a, &sub(&u.get(op), &u.get(om)));
            } else if plus {
                strain_dir::<T, { $x }, { $y }, { $z }>(&mut a, &sub(&u.get(op), &up));
            } else if minus {
                strain_dir::<T, { $x }, { $y }, { $z }>(&mut a, &sub(&up, &u.get(om)));
            }
        };
    }
    each_pair!(term);
    if class.iso != 0.0 {
        let s = T::splat(d * class.iso);
        let half = T::splat(0.5);
        return [
            s * a[0][0],
            s * a[1][1],
            s * a[2][2],
            half * s * (a[1][2] + a[2][1]),
            half * s * (a[0][2] + a[2][0]),
            half * s * (a[0][1] + a[1][0]),
        ];
    }
    for row in a.iter_mut() {
        for x in row.iter_mut() {
            *x = *x * T::splat(d);
        }
    }
    sym_part(&times_sym(&a, &class.inv))
}

#[inline(always)]
unsafe fn plain_stress<T: Lane, S: Src<T, 6>, const CHECK: bool>(
    eps: &S,
    p: usize,
    mask: u32,
    stride: &[isize; 18],
) -> [T; 6] {
    let ep = eps.get(p);
    let ep2 = add6(&ep, &ep);
    let mut t = [T::splat(0.0); 6];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                let es = add6(&ep2, &add6(&eps.get(op), &eps.get(om)));
                stress_dir::<T, { $x }, { $y }, { $z }>(&mut t, &es);
            } else if plus {
                stress_dir::<T, { $x }, { $y }, { $z }>(&mut t, &add6(&ep, &eps.get(op)));
            } else if minus {
                stress_dir::<T, { $x }, { $y }, { $z }>(&mut t, &add6(&ep, &eps.get(om)));
            }
        };
    }
    each_pair!(term);
    t
}

/// M_p of a plain particle from its T_p (without the factor k_s d^2 / 4, which is `scale`).
#[inline(always)]
fn plain_m<T: Lane>(t: &[T; 6], scale: f64, class: &FitClass) -> [T; 9] {
    if class.iso != 0.0 {
        // M = T B^-1 = iso T.
        let s = T::splat(scale * class.iso);
        [
            s * t[0],
            s * t[5],
            s * t[4],
            s * t[5],
            s * t[1],
            s * t[3],
            s * t[4],
            s * t[3],
            s * t[2],
        ]
    } else {
        let t = t.map(|x| x * T::splat(scale));
        m_of(&t, &class.inv)
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn plain_force<T: Lane, U: Src<T, 3>, M: Src<T, 9>, const CHECK: bool>(
    u: &U,
    m: &M,
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    kn: f64,
    d: f64,
) -> [T; 3] {
    let up = u.get(p);
    let mut gn = [T::splat(0.0); 3];
    let mut gm = [T::splat(0.0); 3];
    let mut cs = [0i32; 3];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                // (u_+ - u_p) + (u_- - u_p) . c and M_+ c + M_- (-c).
                let (a, b) = (u.get(op), u.get(om));
                let du = [
                    (a[0] - up[0]) + (b[0] - up[0]),
                    (a[1] - up[1]) + (b[1] - up[1]),
                    (a[2] - up[2]) + (b[2] - up[2]),
                ];
                force_pair::<T, { $x }, { $y }, { $z }>(
                    &mut gn,
                    &mut gm,
                    &du,
                    &m.get(op),
                    &m.get(om),
                );
            } else if plus {
                force_dir::<T, { $x }, { $y }, { $z }>(
                    &mut gn,
                    &mut gm,
                    &mut cs,
                    &sub(&u.get(op), &up),
                    &m.get(op),
                );
            } else if minus {
                force_dir::<T, { -$x }, { -$y }, { -$z }>(
                    &mut gn,
                    &mut gm,
                    &mut cs,
                    &sub(&u.get(om), &up),
                    &m.get(om),
                );
            }
        };
    }
    each_pair!(term);
    let mut f = [T::splat(0.0); 3];
    let own_m = if CHECK { Some(m.get(p)) } else { None };
    for r in 0..3 {
        // sum over bonds of M_p c, zero for a particle with all 18 neighbours.
        let own = match &own_m {
            Some(mp) => {
                mp[3 * r] * c::<T>(cs[0])
                    + mp[3 * r + 1] * c::<T>(cs[1])
                    + mp[3 * r + 2] * c::<T>(cs[2])
            }
            None => T::splat(0.0),
        };
        f[r] = T::splat(kn) * gn[r] + T::splat(d) * (gm[r] + own);
    }
    f
}

// ---- generic particles (adjacency lists) ---------------------------------------------------

/// What the generic path and the law pass read besides displacements and strains.
#[derive(Clone, Copy)]
pub(crate) struct Bonds<'a> {
    pub broken: &'a [u8],
    pub fit: FitData<'a>,
    /// Breakable flags when the law is active.
    pub law_breakable: Option<&'a [u8]>,
    /// [f_n (N), shear scale, 0] of each law bond, written by the law pass.
    pub law_out: &'a [[f64; 3]],
    /// Broken bonds resist closing (compression-only contact, the dynamic step) or carry
    /// nothing (the linear operator of the static solve).
    pub contact: bool,
}

impl Bonds<'_> {
    #[inline]
    fn is_law_bond(&self, b: usize) -> bool {
        self.broken[b] == 0 && self.law_breakable.is_some_and(|br| br[b] != 0)
    }
}

fn generic_stress(lat: &Lattice, bonds: &Bonds, ks: f64, eps: &Field<6>, p: usize) -> Sym3 {
    let ep = eps.at(p);
    let mut t = [0.0f64; 6];
    for k in lat.adj(p) {
        let b = lat.adj_bond[k] as usize;
        let sc = if bonds.broken[b] != 0 {
            0.0
        } else if bonds.is_law_bond(b) {
            bonds.law_out[b][1]
        } else {
            1.0
        };
        if sc == 0.0 {
            continue;
        }
        let o = lat.adj_other[k] as usize;
        let (n, l) = lat.geom(b);
        let kin = kinematics(
            ShearModel::MultiBody,
            n,
            l,
            &[0.0; 3],
            &[0.0; 3],
            &ep,
            &eps.at(o),
        );
        let w = 0.5 * l * ks * sc;
        let q = &kin.us;
        t[0] += w * q[0] * n[0];
        t[1] += w * q[1] * n[1];
        t[2] += w * q[2] * n[2];
        t[3] += w * 0.5 * (q[1] * n[2] + q[2] * n[1]);
        t[4] += w * 0.5 * (q[0] * n[2] + q[2] * n[0]);
        t[5] += w * 0.5 * (q[0] * n[1] + q[1] * n[0]);
    }
    t
}

fn generic_force(
    lat: &Lattice,
    bonds: &Bonds,
    kn: f64,
    u: &[[f64; 3]],
    m: &Field<9>,
    p: usize,
) -> [f64; 3] {
    let mut f = [0.0f64; 3];
    let at = |q: usize| m.at(q);
    let mp = &at(p);
    for k in lat.adj(p) {
        let b = lat.adj_bond[k] as usize;
        let o = lat.adj_other[k] as usize;
        let s = lat.sign(p, k);
        let (n, l) = lat.geom(b);
        let du = sub(&u[o], &u[p]);
        let un = s * (du[0] * n[0] + du[1] * n[1] + du[2] * n[2]);
        let fnorm = if bonds.broken[b] != 0 {
            if bonds.contact {
                kn * un.min(0.0)
            } else {
                0.0
            }
        } else if bonds.is_law_bond(b) {
            bonds.law_out[b][0]
        } else {
            kn * un
        };
        let w = bonds.fit.weight[b];
        let mo = &at(o);
        for r in 0..3 {
            let mut fr = fnorm * n[r];
            if w != 0.0 {
                fr += w
                    * l
                    * ((mp[3 * r] + mo[3 * r]) * n[0]
                        + (mp[3 * r + 1] + mo[3 * r + 1]) * n[1]
                        + (mp[3 * r + 2] + mo[3 * r + 2]) * n[2]);
            }
            f[r] += s * fr;
        }
    }
    f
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
    e_out: SoaOut<6>,
    e_aos: AosOut<6>,
}

/// The strain pass over particles first..end.
/// SAFETY: these particles are written by no other thread.
#[inline(always)]
unsafe fn strain_chunk<const AOS: bool>(x: &StrainIn, first: usize, end: usize) {
    let (stride, d) = (x.stride, x.d);
    let len = end - first;
    let mut i = 0;
    while i < len {
        let p = first + i;
        let f = x.flags[p];
        let mask = f & FULL;
        if f & GENERIC != 0 {
            let e = strain::strain_at(x.lat, x.fit, &x.inv[p], x.ok[p], x.u, p);
            x.e_out.put(p, &e);
            if AOS {
                if AOS {
                    x.e_aos.put(p, &e);
                }
            }
            i += 1;
            continue;
        }
        let class = &x.classes[(f >> CLASS_SHIFT) as usize];
        if x.lanes && group_at(x.flags, p, i, len) {
            let e: [F4; 6] = if mask == FULL {
                plain_strain::<F4, _, false>(&x.u4, p, mask, stride, d, class)
            } else {
                plain_strain::<F4, _, true>(&x.u4, p, mask, stride, d, class)
            };
            x.e_out.put4(p, &e);
            if AOS {
                x.e_aos.put4(p, &e);
            }
            i += LANES;
            continue;
        }
        let u = Aos(x.u);
        let e: Sym3 = if mask == FULL {
            plain_strain::<f64, _, false>(&u, p, mask, stride, d, class)
        } else {
            plain_strain::<f64, _, true>(&u, p, mask, stride, d, class)
        };
        x.e_out.put(p, &e);
        if AOS {
            x.e_aos.put(p, &e);
        }
        i += 1;
    }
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

/// Run a chunk function compiled for AVX2 where the CPU has it.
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
}

/// Pass 1: particle strains into the kernel (component-major; `Kernel::strain` reads one),
/// after a component-major copy of `u` for the lane groups of this pass and of `force_chunk`.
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
    assert!(e_out.1 == n);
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
        e_out,
        e_aos: AosOut::of(e_aos),
    };
    let (avx, aos) = (*avx2, *aos);
    (0..n.div_ceil(CHUNK)).into_par_iter().for_each(|c| {
        let (first, end) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        // SAFETY: chunk c alone writes its particles; the stride reads are in bounds (`pair`).
        unsafe {
            if aos {
                dispatch!(
                    avx,
                    strain_chunk::<true>,
                    strain_chunk_avx2::<true>,
                    &x,
                    first,
                    end
                )
            } else {
                dispatch!(
                    avx,
                    strain_chunk::<false>,
                    strain_chunk_avx2::<false>,
                    &x,
                    first,
                    end
                )
            }
        }
    });
}

/// What the law pass needs.
pub(crate) struct LawPass<'a> {
    pub law: &'a CohesiveLaw,
    pub var: LawVariable,
    pub shear_damage: DamagedShear,
    pub fit_mode: FitWeight,
    pub dt: f64,
}

#[derive(Clone, Copy)]
struct Ptr<T>(*mut T);
unsafe impl<T> Send for Ptr<T> {}
unsafe impl<T> Sync for Ptr<T> {}

/// What the law pass reports, in bond order.
pub(crate) struct LawPassOut {
    /// Breaks and fit-weight drops.
    pub events: Vec<FitEvent>,
    /// Bonds that left the undamaged state in this step: their particles must take the generic
    /// path from this step's stress pass on.
    pub damaged_now: Vec<u32>,
}

/// Law pass: every intact law bond's normal force and shear scale into `out[b]`, its record
/// advanced once.
#[allow(clippy::too_many_arguments)]
pub(crate) fn law_pass(
    k: &Kernel,
    lat: &Lattice,
    lp: &LawPass,
    kn: f64,
    ks: f64,
    u: &[[f64; 3]],
    broken: &[u8],
    fit_w: &[f64],
    recs: &mut [BondRecord],
    out: &mut [[f64; 3]],
) -> LawPassOut {
    let (rp, op) = (Ptr(recs.as_mut_ptr()), Ptr(out.as_mut_ptr()));
    let (nrec, nout) = (recs.len(), out.len());
    let eps = k.eps_field();
    let lists: Vec<(Vec<FitEvent>, Vec<u32>)> = k
        .law_bonds
        .par_chunks(CHUNK)
        .map(|chunk| {
            let (rp, op) = (rp, op);
            let mut evs = Vec::new();
            let mut damaged = Vec::new();
            for &b in chunk {
                let b = b as usize;
                if broken[b] != 0 {
                    continue;
                }
                assert!(b < nrec && b < nout);
                // SAFETY: law_bonds holds each bond once, so no two iterations touch the same
                // record or output slot; b is in bounds (checked above).
                let (rec, o) = unsafe { (&mut *rp.0.add(b), &mut *op.0.add(b)) };
                let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                let (n, l) = lat.geom(b);
                let (ei, ej) = (eps.at(i), eps.at(j));
                let kin = kinematics(ShearModel::MultiBody, n, l, &u[i], &u[j], &ei, &ej);
                let was_undamaged = lp.law.undamaged(&rec.state);
                let (r, now) =
                    law_response(lp.law, lp.var, lp.shear_damage, kn, ks, lp.dt, &kin, rec);
                *o = [r.fnorm, r.shear_scale, 0.0];
                if was_undamaged && !lp.law.undamaged(&rec.state) {
                    damaged.push(b as u32);
                }
                let du = sub(&u[j], &u[i]);
                if now {
                    evs.push(FitEvent {
                        bond: b as u32,
                        weight: 0.0,
                        broke_now: true,
                        du,
                    });
                } else if lp.fit_mode != FitWeight::Binary {
                    let w = lp.fit_mode.weight(kn, &rec.state);
                    if w < fit_w[b] {
                        evs.push(FitEvent {
                            bond: b as u32,
                            weight: w,
                            broke_now: false,
                            du,
                        });
                    }
                }
            }
            (evs, damaged)
        })
        .collect();
    let mut res = LawPassOut {
        events: Vec::new(),
        damaged_now: Vec::new(),
    };
    for (e, d) in lists {
        res.events.extend(e);
        res.damaged_now.extend(d);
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
    m_out: SoaOut<9>,
    m_aos: AosOut<9>,
}

/// The stress pass over particles first..end.
/// SAFETY: these particles are written by no other thread.
#[inline(always)]
unsafe fn stress_chunk<const AOS: bool>(x: &StressIn, first: usize, end: usize) {
    let (stride, scale) = (x.stride, x.scale);
    let len = end - first;
    let mut i = 0;
    while i < len {
        let p = first + i;
        let f = x.flags[p];
        let mask = f & FULL;
        if f & GENERIC != 0 {
            let t = generic_stress(x.lat, x.bonds, x.ks, &x.e_field, p);
            let m = m_of(&t, &x.inv[p]);
            x.m_out.put(p, &m);
            if AOS {
                x.m_aos.put(p, &m);
            }
            i += 1;
            continue;
        }
        let class = &x.classes[(f >> CLASS_SHIFT) as usize];
        if x.lanes && group_at(x.flags, p, i, len) {
            let t: [F4; 6] = if mask == FULL {
                plain_stress::<F4, _, false>(&x.eps, p, mask, stride)
            } else {
                plain_stress::<F4, _, true>(&x.eps, p, mask, stride)
            };
            let m = plain_m(&t, scale, class);
            x.m_out.put4(p, &m);
            if AOS {
                x.m_aos.put4(p, &m);
            }
            i += LANES;
            continue;
        }
        let t: Sym3 = if mask == FULL {
            plain_stress::<f64, _, false>(&x.eps, p, mask, stride)
        } else {
            plain_stress::<f64, _, true>(&x.eps, p, mask, stride)
        };
        let m = plain_m(&t, scale, class);
        x.m_out.put(p, &m);
        if AOS {
            x.m_aos.put(p, &m);
        }
        i += 1;
    }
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
    assert!(m_out.1 == n && inv.len() == n && e_soa.iter().all(|e| e.len() == n));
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
        m_out,
        m_aos: AosOut::of(m_aos),
    };
    let avx = *avx2;
    (0..n.div_ceil(CHUNK)).into_par_iter().for_each(|c| {
        let (first, end) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        // SAFETY: chunk c alone writes its particles; the stride reads are in bounds (`pair`).
        unsafe {
            if aos {
                dispatch!(
                    avx,
                    stress_chunk::<true>,
                    stress_chunk_avx2::<true>,
                    &x,
                    first,
                    end
                )
            } else {
                dispatch!(
                    avx,
                    stress_chunk::<false>,
                    stress_chunk_avx2::<false>,
                    &x,
                    first,
                    end
                )
            }
        }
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
/// SAFETY: u is what the last `strains` pass saw (its component-major copy is read).
#[inline(always)]
unsafe fn force_chunk_in(x: &ForceIn, first: usize, out: &mut ForceBuf, len: usize) {
    let k = x.k;
    let (stride, d, kn) = (&k.stride, k.d, x.kn);
    let (u, u4, m) = (Aos(x.u), Soa::of(&k.u_soa), Soa::of(&k.m));
    let m_field = if k.aos {
        Field::Aos(&k.m_aos[..])
    } else {
        Field::Soa(m)
    };
    let put = |out: &mut ForceBuf, i: usize, f: [f64; 3]| {
        out[i] = f;
    };
    let mut i = 0;
    while i < len {
        let p = first + i;
        let f = k.flags[p];
        let mask = f & FULL;
        if f & GENERIC != 0 {
            put(out, i, generic_force(x.lat, x.bonds, kn, x.u, &m_field, p));
            i += 1;
            continue;
        }
        if k.lanes && group_at(&k.flags, p, i, len) {
            let g: [F4; 3] = if mask == FULL {
                plain_force::<F4, _, _, false>(&u4, &m, p, mask, stride, kn, d)
            } else {
                plain_force::<F4, _, _, true>(&u4, &m, p, mask, stride, kn, d)
            };
            // Through memory, so that the compiler does not vectorise the computation along
            // these particle-major stores instead of along the lanes.
            let g = std::hint::black_box(g);
            for l in 0..LANES {
                out[i + l] = [g[0].0[l], g[1].0[l], g[2].0[l]];
            }
            i += LANES;
            continue;
        }
        let g = if mask == FULL {
            plain_force::<f64, _, _, false>(&u, &m, p, mask, stride, kn, d)
        } else {
            plain_force::<f64, _, _, true>(&u, &m, p, mask, stride, kn, d)
        };
        put(out, i, g);
        i += 1;
    }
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
    assert!(k.u_soa.iter().chain(k.m.iter()).all(|a| a.len() == n));
    assert!(!k.aos || k.m_aos.len() == n);
    if let Some(p) = (first < n).then_some(first) {
        // The component-major u the lane groups read is the strain pass's copy of this u.
        assert!((0..3).all(|a| k.u_soa[a][p].to_bits() == u[p][a].to_bits()));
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
