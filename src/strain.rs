//! Particle strain by least squares over a particle's bonds (the DLSM local strain):
//! eps_i = sym[(sum_j w du_ij dx_ij^T)(sum_j w dx_ij dx_ij^T)^-1], w the bond's fit weight.
//!
//! Strain is stored as [xx, yy, zz, yz, xz, xy].

use crate::lattice::Lattice;
use rayon::prelude::*;

/// Smallest eigenvalue of sum(w dx dx^T), relative to d^2, below which the fit is taken as
/// singular (bonds all in a plane or on a line). Such a particle gets zero strain: its bonds
/// then see only the partner's half of the bond strain (documented fallback).
pub const FIT_MIN_EIG_REL: f64 = 1e-3;

pub type Sym3 = [f64; 6];

#[inline]
pub fn sym_mul_vec(e: &Sym3, n: &[f64; 3]) -> [f64; 3] {
    [
        e[0] * n[0] + e[5] * n[1] + e[4] * n[2],
        e[5] * n[0] + e[1] * n[1] + e[3] * n[2],
        e[4] * n[0] + e[3] * n[1] + e[2] * n[2],
    ]
}

/// Inverse of a symmetric 3x3 [xx, yy, zz, yz, xz, xy], or None when its smallest eigenvalue is
/// below `min_eig` (checked through the determinant against the largest-eigenvalue bound).
fn sym_inverse(m: &Sym3, min_eig: f64) -> Option<Sym3> {
    let [a, b, c, d, e, f] = *m; // xx yy zz yz xz xy
    let c00 = b * c - d * d;
    let c11 = a * c - e * e;
    let c22 = a * b - f * f;
    let c12 = e * f - a * d; // yz cofactor
    let c02 = f * d - b * e; // xz
    let c01 = d * e - c * f; // xy
    let det = a * c00 + f * c01 + e * c02;
    let trace = a + b + c;
    // lambda_min >= det / lambda_max^2 and lambda_max <= trace.
    if !(det > 0.0) || det / (trace * trace) < min_eig {
        return None;
    }
    Some([c00 / det, c11 / det, c22 / det, c12 / det, c02 / det, c01 / det])
}

/// Per-particle inverse fit matrices for the given bond weights (1 intact, 0 out of the fit).
/// `ok[p]` is false where the fit is singular.
pub fn fit_inverses(lat: &Lattice, weight: &[f64], inv: &mut [Sym3], ok: &mut [bool]) {
    let d2 = lat.spacing * lat.spacing;
    inv.par_iter_mut().zip(ok.par_iter_mut()).enumerate().with_min_len(512).for_each(|(p, (inv, ok))| {
        let mut m = [0.0; 6];
        for k in lat.adj(p) {
            let b = lat.adj_bond[k] as usize;
            let w = weight[b];
            if w == 0.0 {
                continue;
            }
            let n = &lat.bond_n[b];
            let l2 = lat.bond_len[b] * lat.bond_len[b] * w;
            m[0] += l2 * n[0] * n[0];
            m[1] += l2 * n[1] * n[1];
            m[2] += l2 * n[2] * n[2];
            m[3] += l2 * n[1] * n[2];
            m[4] += l2 * n[0] * n[2];
            m[5] += l2 * n[0] * n[1];
        }
        match sym_inverse(&m, FIT_MIN_EIG_REL * d2) {
            Some(v) => {
                *inv = v;
                *ok = true;
            }
            None => {
                *inv = [0.0; 6];
                *ok = false;
            }
        }
    });
}

/// Fitted strain of every particle from displacements `u`.
pub fn particle_strains(lat: &Lattice, weight: &[f64], inv: &[Sym3], ok: &[bool], u: &[[f64; 3]], eps: &mut [Sym3]) {
    eps.par_iter_mut().enumerate().with_min_len(512).for_each(|(p, e)| {
        *e = strain_at(lat, weight, &inv[p], ok[p], u, p);
    });
}

#[inline]
pub fn strain_at(lat: &Lattice, weight: &[f64], inv: &Sym3, ok: bool, u: &[[f64; 3]], p: usize) -> Sym3 {
    if !ok {
        return [0.0; 6];
    }
    // A = sum w du dx^T (full 3x3, row = du component).
    let mut a = [[0.0f64; 3]; 3];
    let up = u[p];
    for k in lat.adj(p) {
        let b = lat.adj_bond[k] as usize;
        let w = weight[b];
        if w == 0.0 {
            continue;
        }
        let o = lat.adj_other[k] as usize;
        let s = lat.adj_sign[k] * lat.bond_len[b] * w;
        let n = &lat.bond_n[b];
        let dx = [s * n[0], s * n[1], s * n[2]];
        let du = [u[o][0] - up[0], u[o][1] - up[1], u[o][2] - up[2]];
        for r in 0..3 {
            for c in 0..3 {
                a[r][c] += du[r] * dx[c];
            }
        }
    }
    // G = A B^-1 with B^-1 symmetric.
    let bi = [[inv[0], inv[5], inv[4]], [inv[5], inv[1], inv[3]], [inv[4], inv[3], inv[2]]];
    let mut g = [[0.0f64; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            g[r][c] = a[r][0] * bi[0][c] + a[r][1] * bi[1][c] + a[r][2] * bi[2][c];
        }
    }
    [g[0][0], g[1][1], g[2][2], 0.5 * (g[1][2] + g[2][1]), 0.5 * (g[0][2] + g[2][0]), 0.5 * (g[0][1] + g[1][0])]
}
