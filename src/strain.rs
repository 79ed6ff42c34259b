//! Particle strain by least squares over a particle's bonds (the DLSM local strain):
//! eps_i = sym[(sum_j w du_ij dx_ij^T)(sum_j w dx_ij dx_ij^T)^-1], w the bond's fit weight.
//!
//! Strain is stored as [xx, yy, zz, yz, xz, xy]. A particle without fitted bonds has zero strain.

use crate::fracture::RecordIndex;
use crate::lattice::{by_normal_pattern, Lattice};
use rayon::prelude::*;

/// Floor on the eigenvalues of a particle's fit matrix sum(w dx dx^T), relative to d^2 (the bulk
/// SC-18 value is 10 d^2, a box corner's smallest 2 d^2). A particle left with few or faded bonds
/// has directions its bonds barely span; fitting a strain there amplifies noise into large,
/// spurious strains, which with k_s < 0 feed negative-stiffness runaways. Eigenvalues below the
/// floor are raised to it (a continuous regularisation, so the strain does not jump when a bond
/// leaves the fit): the strain along a poorly spanned direction is damped, not invented.
pub(crate) const FIT_EIG_FLOOR_REL: f64 = 1.0;

pub type Sym3 = [f64; 6];

#[inline]
pub fn sym_mul_vec(e: &Sym3, n: &[f64; 3]) -> [f64; 3] {
    [
        e[0] * n[0] + e[5] * n[1] + e[4] * n[2],
        e[5] * n[0] + e[1] * n[1] + e[3] * n[2],
        e[4] * n[0] + e[3] * n[1] + e[2] * n[2],
    ]
}

/// The full 3x3 of a symmetric [xx, yy, zz, yz, xz, xy].
#[inline(always)]
pub fn sym_full(s: &Sym3) -> [[f64; 3]; 3] {
    [[s[0], s[5], s[4]], [s[5], s[1], s[3]], [s[4], s[3], s[2]]]
}

/// a s for a 3x3 `a` and a symmetric `s`.
#[inline(always)]
pub fn times_sym(a: &[[f64; 3]; 3], s: &Sym3) -> [[f64; 3]; 3] {
    let b = sym_full(s);
    let mut g = [[0.0f64; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            g[r][c] = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
        }
    }
    g
}

/// Symmetric part of a 3x3, as [xx, yy, zz, yz, xz, xy].
#[inline(always)]
pub fn sym_part(g: &[[f64; 3]; 3]) -> Sym3 {
    [
        g[0][0],
        g[1][1],
        g[2][2],
        0.5 * (g[1][2] + g[2][1]),
        0.5 * (g[0][2] + g[2][0]),
        0.5 * (g[0][1] + g[1][0]),
    ]
}

/// s += w v v^T, for symmetric s [xx, yy, zz, yz, xz, xy] (each entry w v_a v_b, left to right).
#[inline(always)]
fn add_outer(s: &mut Sym3, w: f64, v: &[f64; 3]) {
    s[0] += w * v[0] * v[0];
    s[1] += w * v[1] * v[1];
    s[2] += w * v[2] * v[2];
    s[3] += w * v[1] * v[2];
    s[4] += w * v[0] * v[2];
    s[5] += w * v[0] * v[1];
}

/// Inverse of a symmetric 3x3 [xx, yy, zz, yz, xz, xy] with its eigenvalues floored at `floor`;
/// None when the matrix is zero (no bonds).
fn sym_inverse_floored(m: &Sym3, floor: f64) -> Option<Sym3> {
    if m.iter().all(|&x| x == 0.0) {
        return None;
    }
    let mat = nalgebra::Matrix3::new(m[0], m[5], m[4], m[5], m[1], m[3], m[4], m[3], m[2]);
    let eig = mat.symmetric_eigen();
    let q = eig.eigenvectors;
    let mut inv = [0.0; 6];
    for k in 0..3 {
        let l = 1.0 / eig.eigenvalues[k].max(floor);
        let v = q.column(k);
        add_outer(&mut inv, l, &[v[0], v[1], v[2]]);
    }
    Some(inv)
}

/// Inverse fit matrix of particle p for the given bond weights; false where singular.
pub fn fit_inverse_at(lat: &Lattice, weight: impl Fn(usize) -> f64, p: usize) -> (Sym3, bool) {
    let d2 = lat.spacing * lat.spacing;
    let mut m = [0.0; 6];
    for k in lat.adj(p) {
        let b = lat.adj_bond[k] as usize;
        let w = weight(b);
        if w == 0.0 {
            continue;
        }
        let (n, l) = lat.geom(b);
        add_outer(&mut m, l * l * w, n);
    }
    match sym_inverse_floored(&m, FIT_EIG_FLOOR_REL * d2) {
        Some(v) => (v, true),
        None => ([0.0; 6], false),
    }
}

/// Per-particle inverse fit matrices for the given bond weights (1 intact, 0 out of the fit).
/// `ok[p]` is false where the fit is singular.
pub fn fit_inverses(
    lat: &Lattice,
    weight: impl Fn(usize) -> f64 + Sync,
    inv: &mut [Sym3],
    ok: &mut [bool],
) {
    inv.par_iter_mut()
        .zip(ok.par_iter_mut())
        .enumerate()
        .with_min_len(512)
        .for_each(|(p, (inv, ok))| {
            let (v, o) = fit_inverse_at(lat, &weight, p);
            *inv = v;
            *ok = o;
        });
}

/// Per-bond fit flag: the bond's weight in the fit matrix B stays 1 although its fit weight
/// dropped (`FitUpdate::Freeze`, `FreezeMidstep`); without it B uses the fit weight (the
/// weight in B is always one of the two, see `Model::fit_b_weight`).
pub(crate) const FIT_B_ONE: u8 = 1;
/// Per-bond fit flag: the bond has frozen fit data (at its law record's slot).
pub(crate) const FIT_FROZEN: u8 = 2;

/// What the fit reads: each bond's weight on its current relative displacement, and a frozen
/// relative displacement (oriented i -> j) kept for the part of the weight it lost (see
/// `model::FitUpdate::Freeze`). Frozen data is held only for the bonds that lost weight, which
/// all hold a law record: `frozen[s]` for the bond of record slot s, where the bond's flag
/// `FIT_FROZEN` is set. `frozen` is empty while nothing is frozen.
#[derive(Clone, Copy)]
pub struct FitData<'a> {
    pub weight: &'a [f64],
    pub frozen: &'a [[f64; 3]],
    /// Per bond: `FIT_B_ONE`, `FIT_FROZEN` (empty when nothing is frozen).
    pub flags: &'a [u8],
    /// Where each bond's record, and so its frozen data, is.
    pub rec: RecordIndex<'a>,
}

impl FitData<'_> {
    /// Bond b's frozen relative displacement, if it has one.
    #[inline]
    pub fn frozen_at(&self, b: usize) -> Option<&[f64; 3]> {
        if self.frozen.is_empty() || self.flags[b] & FIT_FROZEN == 0 {
            return None;
        }
        self.rec.get(b).map(|s| &self.frozen[s])
    }
}

/// Fitted strain of every particle from displacements `u`.
pub fn particle_strains(
    lat: &Lattice,
    fit: FitData,
    inv: &[Sym3],
    ok: &[bool],
    u: &[[f64; 3]],
    eps: &mut [Sym3],
) {
    eps.par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .for_each(|(p, e)| {
            *e = sym_part(&gradient_at(lat, fit, &inv[p], ok[p], u, p));
        });
}

/// `particle_strains` on a box lattice (`Lattice::dir_table`), the same bits: a particle whose
/// bonds all have fit weight 1 (so no frozen data) takes `gradient_box`, any other particle
/// `gradient_at`. Falls back to `particle_strains` off box lattices.
pub fn particle_strains_box(
    lat: &Lattice,
    fit: FitData,
    inv: &[Sym3],
    ok: &[bool],
    u: &[[f64; 3]],
    eps: &mut [Sym3],
) {
    let Some(dx) = box_dx(lat) else {
        return particle_strains(lat, fit, inv, ok, u, eps);
    };
    eps.par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .for_each(|(p, e)| {
            *e = sym_part(&gradient_box(lat, &dx, fit, &inv[p], ok[p], u, p));
        });
}

/// Per box direction code and orientation (0: p is the bond's i, 1: its j), the vector
/// `gradient_term` weights du with at fit weight 1: (sign l w) n with w = 1, the same
/// operations, so the same bits.
type BoxDx = [[[f64; 3]; 2]; 9];

fn box_dx(lat: &Lattice) -> Option<BoxDx> {
    let table = lat.dir_table.as_ref()?;
    let mut dx = [[[0.0; 3]; 2]; 9];
    for (d, (n, l)) in table.iter().enumerate().take(9) {
        for (o, sign) in [1.0f64, -1.0].into_iter().enumerate() {
            let w = 1.0f64;
            let s = sign * l * w;
            dx[d][o] = [s * n[0], s * n[1], s * n[2]];
        }
    }
    Some(dx)
}

/// `gradient_at` for a particle whose bonds all have fit weight 1, bit for bit: the bonds in
/// the same (adjacency) order, each adding du dx^T over all nine entries. The entries
/// `gradient_at` leaves out are du_r times a zero component of dx, +-0 for a finite du, and
/// adding +-0 to a sum started at +0.0 changes no bit; a non-finite du or product makes A
/// non-finite, and such a particle (or one with a bond of another weight) is redone by
/// `gradient_at`.
#[inline(always)]
fn gradient_box(
    lat: &Lattice,
    dx: &BoxDx,
    fit: FitData,
    inv: &Sym3,
    ok: bool,
    u: &[[f64; 3]],
    p: usize,
) -> [[f64; 3]; 3] {
    if !ok {
        return [[0.0; 3]; 3];
    }
    let mut a = [[0.0f64; 3]; 3];
    let up = u[p];
    for k in lat.adj(p) {
        let b = lat.adj_bond[k] as usize;
        if fit.weight[b] != 1.0 {
            return gradient_at(lat, fit, inv, ok, u, p);
        }
        let o = lat.adj_other[k] as usize;
        let x = &dx[lat.bond_dir[b] as usize][(o < p) as usize];
        let du = [u[o][0] - up[0], u[o][1] - up[1], u[o][2] - up[2]];
        for r in 0..3 {
            for c in 0..3 {
                a[r][c] += du[r] * x[c];
            }
        }
    }
    if !a.iter().flatten().all(|v| v.is_finite()) {
        return gradient_at(lat, fit, inv, ok, u, p);
    }
    times_sym(&a, inv)
}

/// Fitted displacement gradient G = A B^-1 of particle p (zero where the fit is singular).
#[inline]
pub fn gradient_at(
    lat: &Lattice,
    fit: FitData,
    inv: &Sym3,
    ok: bool,
    u: &[[f64; 3]],
    p: usize,
) -> [[f64; 3]; 3] {
    if !ok {
        return [[0.0; 3]; 3];
    }
    // A = sum (w du + frozen) dx^T (full 3x3, row = du component). Both du and dx flip with the
    // bond's orientation, so the frozen vector (stored i -> j) enters with the bond's own dx.
    let mut a = [[0.0f64; 3]; 3];
    let up = u[p];
    for k in lat.adj(p) {
        let b = lat.adj_bond[k] as usize;
        by_normal_pattern!(lat, b, gradient_term(&mut a, lat, fit, u, &up, p, k, b));
    }
    // G = A B^-1 with B^-1 symmetric.
    times_sym(&a, inv)
}

/// One bond's term of `gradient_at`, with the columns of n's zero components (X, Y, Z
/// false), whose terms are +-0, left out.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gradient_term<const X: bool, const Y: bool, const Z: bool>(
    a: &mut [[f64; 3]; 3],
    lat: &Lattice,
    fit: FitData,
    u: &[[f64; 3]],
    up: &[f64; 3],
    p: usize,
    k: usize,
    b: usize,
) {
    let nz = [X, Y, Z];
    let w = fit.weight[b];
    let (n, l) = lat.geom(b);
    if w != 0.0 {
        let o = lat.adj_other[k] as usize;
        let s = lat.sign(p, k) * l * w;
        let dx = [s * n[0], s * n[1], s * n[2]];
        let du = [u[o][0] - up[0], u[o][1] - up[1], u[o][2] - up[2]];
        for r in 0..3 {
            for c in 0..3 {
                if nz[c] {
                    a[r][c] += du[r] * dx[c];
                }
            }
        }
    }
    // A bond without frozen data is left out: a full per-bond array of zeros added +-0 here,
    // which changes no bit (a sum started at +0.0 never becomes -0.0, so adding +-0 leaves it).
    if let Some(fz) = (w != 1.0).then(|| fit.frozen_at(b)).flatten() {
        for r in 0..3 {
            for c in 0..3 {
                if nz[c] {
                    a[r][c] += fz[r] * l * n[c];
                }
            }
        }
    }
}
