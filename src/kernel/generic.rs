//! The generic path: particles near cracks, with damaged law bonds or on host point sets walk
//! their adjacency lists.

use super::field::Field;
use super::stride::sub;
use crate::lattice::Lattice;
use crate::springs::{kinematics, ShearModel};
use crate::strain::{FitData, Sym3};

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

pub(super) fn generic_stress(
    lat: &Lattice,
    bonds: &Bonds,
    ks: f64,
    eps: &Field<6>,
    p: usize,
) -> Sym3 {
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

pub(super) fn generic_force(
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
