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

use crate::fracture::{law_response, BondRecord, DamagedShear, LawVariable};
use crate::lattice::{Lattice, SC18_FORWARD};
use crate::law::CohesiveLaw;
use crate::model::{FitEvent, FitWeight};
use crate::springs::{kinematics, ShearModel};
use crate::strain::{self, FitData, Sym3};
use rayon::prelude::*;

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
    /// M_p = T_p B_p^-1, row-major.
    pub m: Vec<[f64; 9]>,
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
            ..Kernel::default()
        }
    }

    /// Rebuild the flags and the law list.
    pub fn rebuild(&mut self, lat: &Lattice, c: &Classify) {
        let n = lat.num_particles();
        self.m.resize(n, [0.0; 9]);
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

    /// Send particle p down the generic path from now on.
    pub fn mark_generic(&mut self, p: usize) {
        if let Some(f) = self.flags.get_mut(p) {
            *f |= GENERIC;
        }
    }

    pub fn bytes(&self) -> usize {
        self.flags.capacity() * 4 + self.m.capacity() * 72 + self.law_bonds.capacity() * 4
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
fn dot_c<const X: i32, const Y: i32, const Z: i32>(v: &[f64; 3]) -> f64 {
    let mut s = -0.0f64;
    if X != 0 {
        s += X as f64 * v[0];
    }
    if Y != 0 {
        s += Y as f64 * v[1];
    }
    if Z != 0 {
        s += Z as f64 * v[2];
    }
    s
}

/// Row-major 3x3 times c.
#[inline(always)]
fn mat_c<const X: i32, const Y: i32, const Z: i32>(m: &[f64; 9]) -> [f64; 3] {
    let mut v = [-0.0f64; 3];
    for r in 0..3 {
        if X != 0 {
            v[r] += X as f64 * m[3 * r];
        }
        if Y != 0 {
            v[r] += Y as f64 * m[3 * r + 1];
        }
        if Z != 0 {
            v[r] += Z as f64 * m[3 * r + 2];
        }
    }
    v
}

/// Strain pass term: a += (u_o - u_p) c^T (the factor d is applied once per particle).
#[inline(always)]
fn strain_dir<const X: i32, const Y: i32, const Z: i32>(a: &mut [[f64; 3]; 3], du: &[f64; 3]) {
    for r in 0..3 {
        if X != 0 {
            a[r][0] += X as f64 * du[r];
        }
        if Y != 0 {
            a[r][1] += Y as f64 * du[r];
        }
        if Z != 0 {
            a[r][2] += Z as f64 * du[r];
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
fn stress_dir<const X: i32, const Y: i32, const Z: i32>(t: &mut [f64; 6], es: &Sym3) {
    // Sym3 index of the diagonal of axis a and of the off-diagonal of axes (a, b).
    const fn diag(a: usize) -> usize {
        a
    }
    const fn off(a: usize, b: usize) -> usize {
        // [xx, yy, zz, yz, xz, xy]
        3 + (3 - a - b)
    }
    let c = [X, Y, Z];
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
                t[off(a, b)] += 0.5 * es[off(a, b)];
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
        let r = (c[a] * c[b]) as f64;
        let delta = 0.5 * (es[diag(a)] - es[diag(b)]);
        t[diag(a)] += delta;
        t[diag(b)] -= delta;
        let sag = 0.5 * (es[off(g, a)] + r * es[off(g, b)]);
        t[off(a, g)] += sag;
        t[off(b, g)] += r * sag;
    }
}

/// Force pass term: normal part gn += (du . c) c / |c|^2 (times k_n later), multi-body part
/// gm += M_o c (times d later), and for a single neighbour the direction sum cs += c of the
/// M_p term (a pair's c and -c cancel).
#[inline(always)]
fn force_dir<const X: i32, const Y: i32, const Z: i32>(
    gn: &mut [f64; 3],
    gm: &mut [f64; 3],
    cs: &mut [i32; 3],
    du: &[f64; 3],
    mo: &[f64; 9],
    single: bool,
) {
    normal_dir::<X, Y, Z>(gn, du);
    let v = mat_c::<X, Y, Z>(mo);
    for r in 0..3 {
        gm[r] += v[r];
    }
    if single {
        cs[0] += X;
        cs[1] += Y;
        cs[2] += Z;
    }
}

/// Normal part of a force pass term: gn += (du . c) c / |c|^2 (times k_n later).
#[inline(always)]
fn normal_dir<const X: i32, const Y: i32, const Z: i32>(gn: &mut [f64; 3], du: &[f64; 3]) {
    let s = dot_c::<X, Y, Z>(du) * inv_len2(X, Y, Z);
    if X != 0 {
        gn[0] += X as f64 * s;
    }
    if Y != 0 {
        gn[1] += Y as f64 * s;
    }
    if Z != 0 {
        gn[2] += Z as f64 * s;
    }
}

/// Force pass term of an opposite pair p + c, p - c: du = (u_+ - u_p) + (u_- - u_p) in the
/// normal part, M_+ c - M_- c in the multi-body part.
#[inline(always)]
fn force_pair<const X: i32, const Y: i32, const Z: i32>(
    gn: &mut [f64; 3],
    gm: &mut [f64; 3],
    du: &[f64; 3],
    ma: &[f64; 9],
    mb: &[f64; 9],
) {
    normal_dir::<X, Y, Z>(gn, du);
    let (va, vb) = (mat_c::<X, Y, Z>(ma), mat_c::<X, Y, Z>(mb));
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

/// M = T B^-1 (row-major) for symmetric T and B^-1.
#[inline(always)]
fn m_of(t: &Sym3, bi: &Sym3) -> [f64; 9] {
    let m = strain::times_sym(&strain::sym_full(t), bi);
    [
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    ]
}

#[inline(always)]
fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn add6(a: &Sym3, b: &Sym3) -> Sym3 {
    [
        a[0] + b[0],
        a[1] + b[1],
        a[2] + b[2],
        a[3] + b[3],
        a[4] + b[4],
        a[5] + b[5],
    ]
}

// ---- plain particles (box lattice, stride neighbours) ---------------------------------------

/// Unchecked element access for the stride loops. SAFETY: a plain particle's flags come from
/// `Kernel::rebuild`, which sets direction bit k only when p + stride[k] lies inside the box,
/// and every per-particle array has the lattice's particle count (debug builds check).
macro_rules! at {
    ($a:expr, $i:expr) => {{
        debug_assert!($i < $a.len());
        unsafe { $a.get_unchecked($i) }
    }};
}
/// Pair k of particle p: whether p + c and p - c exist (c = dir(k)), and their indices (only
/// meaningful where they exist).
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
fn plain_strain<const CHECK: bool>(
    u: &[[f64; 3]],
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    d: f64,
    class: &FitClass,
) -> Sym3 {
    let up = at!(u, p);
    let mut a = [[0.0f64; 3]; 3];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                strain_dir::<{ $x }, { $y }, { $z }>(&mut a, &sub(at!(u, op), at!(u, om)));
            } else if plus {
                strain_dir::<{ $x }, { $y }, { $z }>(&mut a, &sub(at!(u, op), up));
            } else if minus {
                strain_dir::<{ $x }, { $y }, { $z }>(&mut a, &sub(up, at!(u, om)));
            }
        };
    }
    each_pair!(term);
    if class.iso != 0.0 {
        let s = d * class.iso;
        return [
            s * a[0][0],
            s * a[1][1],
            s * a[2][2],
            0.5 * s * (a[1][2] + a[2][1]),
            0.5 * s * (a[0][2] + a[2][0]),
            0.5 * s * (a[0][1] + a[1][0]),
        ];
    }
    for row in a.iter_mut() {
        for x in row.iter_mut() {
            *x *= d;
        }
    }
    strain::sym_part(&strain::times_sym(&a, &class.inv))
}

#[inline(always)]
fn plain_stress<const CHECK: bool>(
    eps: &[Sym3],
    p: usize,
    mask: u32,
    stride: &[isize; 18],
) -> Sym3 {
    let ep = at!(eps, p);
    let ep2 = add6(ep, ep);
    let mut t = [0.0f64; 6];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                let es = add6(&ep2, &add6(at!(eps, op), at!(eps, om)));
                stress_dir::<{ $x }, { $y }, { $z }>(&mut t, &es);
            } else if plus {
                stress_dir::<{ $x }, { $y }, { $z }>(&mut t, &add6(ep, at!(eps, op)));
            } else if minus {
                stress_dir::<{ $x }, { $y }, { $z }>(&mut t, &add6(ep, at!(eps, om)));
            }
        };
    }
    each_pair!(term);
    t
}

#[inline(always)]
fn plain_force<const CHECK: bool>(
    u: &[[f64; 3]],
    m: &[[f64; 9]],
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    kn: f64,
    d: f64,
) -> [f64; 3] {
    let up = at!(u, p);
    let mut gn = [0.0f64; 3];
    let mut gm = [0.0f64; 3];
    let mut cs = [0i32; 3];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                // (u_+ - u_p) + (u_- - u_p) . c and M_+ c + M_- (-c).
                let (a, b) = (at!(u, op), at!(u, om));
                let du = [
                    (a[0] - up[0]) + (b[0] - up[0]),
                    (a[1] - up[1]) + (b[1] - up[1]),
                    (a[2] - up[2]) + (b[2] - up[2]),
                ];
                force_pair::<{ $x }, { $y }, { $z }>(&mut gn, &mut gm, &du, at!(m, op), at!(m, om));
            } else if plus {
                force_dir::<{ $x }, { $y }, { $z }>(
                    &mut gn,
                    &mut gm,
                    &mut cs,
                    &sub(at!(u, op), up),
                    at!(m, op),
                    true,
                );
            } else if minus {
                force_dir::<{ -$x }, { -$y }, { -$z }>(
                    &mut gn,
                    &mut gm,
                    &mut cs,
                    &sub(at!(u, om), up),
                    at!(m, om),
                    true,
                );
            }
        };
    }
    each_pair!(term);
    let mp = at!(m, p);
    let mut f = [0.0; 3];
    for r in 0..3 {
        // sum over bonds of M_p c, zero for a particle with all 18 neighbours.
        let own = if CHECK {
            mp[3 * r] * cs[0] as f64 + mp[3 * r + 1] * cs[1] as f64 + mp[3 * r + 2] * cs[2] as f64
        } else {
            0.0
        };
        f[r] = kn * gn[r] + d * (gm[r] + own);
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

fn generic_stress(lat: &Lattice, bonds: &Bonds, ks: f64, eps: &[Sym3], p: usize) -> Sym3 {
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
            &eps[p],
            &eps[o],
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
    m: &[[f64; 9]],
    p: usize,
) -> [f64; 3] {
    let mut f = [0.0f64; 3];
    let mp = &m[p];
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
        let mo = &m[o];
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

/// Pass 1: particle strains.
pub(crate) fn strains(
    k: &Kernel,
    lat: &Lattice,
    fit: FitData,
    inv: &[Sym3],
    ok: &[bool],
    u: &[[f64; 3]],
    eps: &mut [Sym3],
) {
    let (stride, d) = (&k.stride, k.d);
    eps.par_chunks_mut(CHUNK).enumerate().for_each(|(c, ec)| {
        for (i, e) in ec.iter_mut().enumerate() {
            let p = c * CHUNK + i;
            let f = k.flags[p];
            let mask = f & FULL;
            *e = if f & GENERIC == 0 {
                let class = &k.classes[(f >> CLASS_SHIFT) as usize];
                if mask == FULL {
                    plain_strain::<false>(u, p, mask, stride, d, class)
                } else {
                    plain_strain::<true>(u, p, mask, stride, d, class)
                }
            } else {
                strain::strain_at(lat, fit, &inv[p], ok[p], u, p)
            };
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
    eps: &[Sym3],
    broken: &[u8],
    fit_w: &[f64],
    recs: &mut [BondRecord],
    out: &mut [[f64; 3]],
) -> LawPassOut {
    let (rp, op) = (Ptr(recs.as_mut_ptr()), Ptr(out.as_mut_ptr()));
    let (nrec, nout) = (recs.len(), out.len());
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
                let kin = kinematics(ShearModel::MultiBody, n, l, &u[i], &u[j], &eps[i], &eps[j]);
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

/// Pass 2: M_p = T_p B_p^-1 into `k.m`.
pub(crate) fn stress(
    k: &mut Kernel,
    lat: &Lattice,
    bonds: &Bonds,
    ks: f64,
    inv: &[Sym3],
    eps: &[Sym3],
) {
    let Kernel {
        flags,
        stride,
        d,
        m,
        classes,
        ..
    } = k;
    let scale = 0.25 * ks * *d * *d;
    m.par_chunks_mut(CHUNK).enumerate().for_each(|(c, mc)| {
        for (i, mp) in mc.iter_mut().enumerate() {
            let p = c * CHUNK + i;
            let f = flags[p];
            let mask = f & FULL;
            *mp = if f & GENERIC == 0 {
                let class = &classes[(f >> CLASS_SHIFT) as usize];
                let t = if mask == FULL {
                    plain_stress::<false>(eps, p, mask, stride)
                } else {
                    plain_stress::<true>(eps, p, mask, stride)
                };
                if class.iso != 0.0 {
                    // M = T B^-1 = iso T.
                    let s = scale * class.iso;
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
                    let mut t = t;
                    for x in t.iter_mut() {
                        *x *= scale;
                    }
                    m_of(&t, &class.inv)
                }
            } else {
                m_of(&generic_stress(lat, bonds, ks, eps, p), &inv[p])
            };
        }
    });
}

/// Pass 3 for one particle: its internal force (N).
#[inline(always)]
pub(crate) fn force_at(
    k: &Kernel,
    lat: &Lattice,
    bonds: &Bonds,
    kn: f64,
    u: &[[f64; 3]],
    p: usize,
) -> [f64; 3] {
    let f = k.flags[p];
    let mask = f & FULL;
    if f & GENERIC != 0 {
        generic_force(lat, bonds, kn, u, &k.m, p)
    } else if mask == FULL {
        plain_force::<false>(u, &k.m, p, mask, &k.stride, kn, k.d)
    } else {
        plain_force::<true>(u, &k.m, p, mask, &k.stride, kn, k.d)
    }
}
