//! Bond springs: the normal spring (Eq. 6) and the shear spring, multi-body (DLSM, Eqs. 7-8
//! with the bond length restored) or classic two-body. Small-displacement formulation: the
//! reference normal n is used throughout, as in the paper.

use crate::lattice::Lattice;
use crate::strain::{sym_mul_vec, Sym3};

/// How a bond's shear displacement is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShearModel {
    /// DLSM multi-body spring, energy-consistent (the default): the shear energy
    /// sum_b 1/2 k_s |u_s|^2 with u_s = l (eps_b n - (n . eps_b n) n), eps_b = (eps_i + eps_j)/2
    /// from the least-squares particle strains, and bond forces that are its exact gradient.
    /// Each bond still carries one equal-and-opposite force, f_b = (M_i + M_j) dx_b with
    /// M_p = T_p B_p^-1 and T_p = 1/2 sum_{b of p} k_s sym(u_s,b dx_b^T). Same elastic constants
    /// (Eq. 2) as the literal form; symmetric stiffness, so energy is conserved and k_s < 0 is
    /// stable. Rotation invariant.
    MultiBody,
    /// The multi-body spring as printed (Eq. 8): F_s = k_s u_s on the two particles. Its
    /// stiffness is not symmetric (docs/formulation.md), so undamped energy is not
    /// conserved: kept for comparison with the paper.
    MultiBodyLiteral,
    /// Textbook lattice spring: u_s = tangential part of u_j - u_i. Not rotation invariant, and
    /// with k_s < 0 (nu > 0.25) it has negative-stiffness modes: kept as the failing comparison.
    TwoBody,
}

/// Relative displacement of a bond split into its normal elongation and shear vector.
#[derive(Clone, Copy, Debug, Default)]
pub struct BondKinematics {
    /// Normal elongation u_ij . n (m), > 0 in tension.
    pub un: f64,
    /// Shear displacement vector (m), orthogonal to n.
    pub us: [f64; 3],
}

#[inline]
pub fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The strain of a bond: the mean of its two particles' strains.
#[inline(always)]
pub(crate) fn bond_strain(ei: &Sym3, ej: &Sym3) -> Sym3 {
    [
        0.5 * (ei[0] + ej[0]),
        0.5 * (ei[1] + ej[1]),
        0.5 * (ei[2] + ej[2]),
        0.5 * (ei[3] + ej[3]),
        0.5 * (ei[4] + ej[4]),
        0.5 * (ei[5] + ej[5]),
    ]
}

/// Kinematics of one bond from the particle displacements (and strains for multi-body shear).
#[inline(always)]
pub fn kinematics(
    model: ShearModel,
    n: &[f64; 3],
    l: f64,
    ui: &[f64; 3],
    uj: &[f64; 3],
    ei: &Sym3,
    ej: &Sym3,
) -> BondKinematics {
    let du = [uj[0] - ui[0], uj[1] - ui[1], uj[2] - ui[2]];
    let un = dot(&du, n);
    let us = match model {
        ShearModel::MultiBody | ShearModel::MultiBodyLiteral => {
            let eb = bond_strain(ei, ej);
            let t = sym_mul_vec(&eb, n);
            let tn = dot(&t, n);
            [
                l * (t[0] - tn * n[0]),
                l * (t[1] - tn * n[1]),
                l * (t[2] - tn * n[2]),
            ]
        }
        ShearModel::TwoBody => [du[0] - un * n[0], du[1] - un * n[1], du[2] - un * n[2]],
    };
    BondKinematics { un, us }
}

/// Kinematics of bond b of `lat` from the displacements `u` and the particle strains `eps`.
#[inline(always)]
pub(crate) fn bond_kin(
    lat: &Lattice,
    shear: ShearModel,
    u: &[[f64; 3]],
    eps: &[Sym3],
    b: usize,
) -> BondKinematics {
    let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
    let (n, l) = lat.geom(b);
    kinematics(shear, n, l, &u[i], &u[j], &eps[i], &eps[j])
}

/// Force on particle i (the force on j is its negative) for normal force `fnorm` (N, > 0 in
/// tension) and shear force k_s u_s scaled by `shear_scale`.
#[inline]
pub fn bond_force(
    n: &[f64; 3],
    k: &BondKinematics,
    fnorm: f64,
    ks: f64,
    shear_scale: f64,
) -> [f64; 3] {
    let s = ks * shear_scale;
    [
        fnorm * n[0] + s * k.us[0],
        fnorm * n[1] + s * k.us[1],
        fnorm * n[2] + s * k.us[2],
    ]
}
