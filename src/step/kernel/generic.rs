//! The generic path: particles near cracks, with damaged law bonds or on host point sets walk
//! their adjacency lists.

use super::field::Field;
use super::stride::sub;
use crate::fracture::RecordIndex;
use crate::lattice::{by_normal_pattern, Lattice};
use crate::springs::bond_strain;
use crate::strain::{FitData, Sym3};

// ---- generic particles (adjacency lists) ---------------------------------------------------

/// What the generic path and the law pass read besides displacements and strains.
#[derive(Clone, Copy)]
pub(crate) struct Bonds<'a> {
    pub broken: &'a [u8],
    pub fit: FitData<'a>,
    /// Breakable flags when the law is active.
    pub law_breakable: Option<&'a [u8]>,
    /// [f_n (N), shear scale, 0] of each law bond, written by the law pass, at its record's
    /// slot.
    pub law_out: &'a [[f64; 3]],
    pub rec: RecordIndex<'a>,
    /// Broken bonds resist closing (compression-only contact, the dynamic step) or carry
    /// nothing (the linear operator of the static solve).
    pub contact: bool,
}

impl Bonds<'_> {
    #[inline]
    fn is_law_bond(&self, b: usize) -> bool {
        self.broken[b] == 0 && self.law_breakable.is_some_and(|br| br[b] != 0)
    }

    /// What the law pass wrote for law bond b.
    #[inline]
    fn law_out_of(&self, b: usize) -> &[f64; 3] {
        let s = self.rec.get(b).expect("a law bond holds a law record");
        &self.law_out[s]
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
            bonds.law_out_of(b)[1]
        } else {
            1.0
        };
        if sc == 0.0 {
            continue;
        }
        let o = lat.adj_other[k] as usize;
        let (n, l) = lat.geom(b);
        let w = 0.5 * l * ks * sc;
        by_normal_pattern!(lat, b, stress_term(&mut t, n, l, w, &ep, &eps.at(o)));
    }
    t
}

/// One bond's term of `generic_stress`: `springs::kinematics`' multi-body shear u_s and
/// t += w sym(u_s n^T), with the terms of n's zero components (X, Y, Z false) left out.
#[inline(always)]
fn stress_term<const X: bool, const Y: bool, const Z: bool>(
    t: &mut [f64; 6],
    n: &[f64; 3],
    l: f64,
    w: f64,
    ep: &Sym3,
    eo: &Sym3,
) {
    let nz = [X, Y, Z];
    // sum_r a[r] n[r] over the nonzero components, in order (a zero term adds +-0).
    let dot = |a: [f64; 3]| {
        let mut s = -0.0;
        for r in 0..3 {
            if nz[r] {
                s += a[r] * n[r];
            }
        }
        s
    };
    let eb = bond_strain(ep, eo);
    // eb n (strain::sym_mul_vec), its normal part, and u_s = l (eb n - (n . eb n) n).
    let tv = [
        dot([eb[0], eb[5], eb[4]]),
        dot([eb[5], eb[1], eb[3]]),
        dot([eb[4], eb[3], eb[2]]),
    ];
    let tn = dot(tv);
    let mut q = [0.0; 3];
    for r in 0..3 {
        q[r] = if nz[r] {
            l * (tv[r] - tn * n[r])
        } else {
            l * tv[r]
        };
    }
    for r in 0..3 {
        if nz[r] {
            t[r] += w * q[r] * n[r];
        }
    }
    // Off-diagonals [yz, xz, xy]: w / 2 (q_a n_b + q_b n_a).
    for (slot, a, b) in [(3, 1, 2), (4, 0, 2), (5, 0, 1)] {
        if nz[a] || nz[b] {
            let mut s = -0.0;
            if nz[b] {
                s += q[a] * n[b];
            }
            if nz[a] {
                s += q[b] * n[a];
            }
            t[slot] += w * 0.5 * s;
        }
    }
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
        let w = bonds.fit.weight[b];
        by_normal_pattern!(
            lat,
            b,
            force_term(&mut f, bonds, b, kn, n, l, s, w, &du, mp, &at(o))
        );
    }
    f
}

/// One bond's term of `generic_force`: f += s (f_n n + w l (M_p + M_o) n), with the terms of
/// n's zero components (X, Y, Z false) left out.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn force_term<const X: bool, const Y: bool, const Z: bool>(
    f: &mut [f64; 3],
    bonds: &Bonds,
    b: usize,
    kn: f64,
    n: &[f64; 3],
    l: f64,
    s: f64,
    w: f64,
    du: &[f64; 3],
    mp: &[f64; 9],
    mo: &[f64; 9],
) {
    let nz = [X, Y, Z];
    let mut dn = -0.0;
    for r in 0..3 {
        if nz[r] {
            dn += du[r] * n[r];
        }
    }
    let un = s * dn;
    let fnorm = if bonds.broken[b] != 0 {
        if bonds.contact {
            kn * un.min(0.0)
        } else {
            0.0
        }
    } else if bonds.is_law_bond(b) {
        bonds.law_out_of(b)[0]
    } else {
        kn * un
    };
    for r in 0..3 {
        let mut sh = -0.0;
        if w != 0.0 {
            let mut c = -0.0;
            for a in 0..3 {
                if nz[a] {
                    c += (mp[3 * r + a] + mo[3 * r + a]) * n[a];
                }
            }
            sh = w * l * c;
        }
        // f_n n_r + shear; for a zero n_r, f_n n_r is +-0 and only the shear is left.
        let fr = if nz[r] { fnorm * n[r] + sh } else { sh };
        if nz[r] || w != 0.0 {
            f[r] += s * fr;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strain::gradient_at;

    /// The terms left out for a box bond's zero normal components change nothing: the same
    /// lattice without its direction table (every term computed) gives the same numbers, on
    /// a box with every kind of bond state (broken with and without contact, law bonds,
    /// partial and zero fit weights with frozen data).
    #[test]
    fn skipping_zero_normal_components_gives_the_same_numbers() {
        let box_lat = Lattice::new_box(5, 4, 3, 1e-4).unwrap();
        let mut full = box_lat.clone();
        full.dir_table = None;
        let (n, nb) = (box_lat.num_particles(), box_lat.num_bonds());
        // A fixed pseudo-random sequence in [-1, 1).
        let mut s = 0x2545_f491_4f6c_dd1d_u64;
        let mut r = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let u: Vec<[f64; 3]> = (0..n)
            .map(|_| [r() * 1e-6, r() * 1e-6, r() * 1e-6])
            .collect();
        let eps: Vec<Sym3> = (0..n)
            .map(|_| std::array::from_fn(|_| r() * 1e-2))
            .collect();
        let m: Vec<[f64; 9]> = (0..n).map(|_| std::array::from_fn(|_| r() * 1e3)).collect();
        let broken: Vec<u8> = (0..nb).map(|b| (b % 7 == 0) as u8).collect();
        let weight: Vec<f64> = (0..nb)
            .map(|b| match b % 5 {
                0 => 0.0,
                1 => 0.5 + 0.4 * r(),
                _ => 1.0,
            })
            .collect();
        let frozen: Vec<[f64; 3]> = (0..nb)
            .map(|_| [r() * 1e-7, r() * 1e-7, r() * 1e-7])
            .collect();
        // Records for every other bond (in the first half of the slots, the rest after them:
        // a sparse index is searched), frozen data for every third bond with a record.
        let rec_bonds: Vec<u32> = (0..nb as u32).filter(|b| b % 2 == 0).collect();
        let rec = RecordIndex {
            slot: &[],
            bonds: &rec_bonds,
        };
        let flags: Vec<u8> = (0..nb)
            .map(|b| {
                if b % 6 == 0 {
                    crate::strain::FIT_FROZEN
                } else {
                    0
                }
            })
            .collect();
        // Law bonds must hold a record: here the breakable ones are those with one.
        let breakable: Vec<u8> = (0..nb).map(|b| (b % 2 == 0) as u8).collect();
        let law_out: Vec<[f64; 3]> = (0..nb).map(|_| [r(), 0.5 + 0.5 * r(), 0.0]).collect();
        let fit = FitData {
            weight: &weight,
            frozen: &frozen,
            flags: &flags,
            rec,
        };
        let inv: Sym3 = [2.0, 3.0, 4.0, 0.1, 0.2, 0.3];
        for contact in [true, false] {
            let bonds = Bonds {
                broken: &broken,
                fit,
                law_breakable: Some(&breakable),
                law_out: &law_out,
                rec,
                contact,
            };
            let (ef, mf) = (Field::Aos(&eps), Field::Aos(&m));
            let mut nonzero = 0;
            for p in 0..n {
                let a = generic_stress(&box_lat, &bonds, -6e4, &ef, p);
                let b = generic_stress(&full, &bonds, -6e4, &ef, p);
                assert_eq!(a, b, "stress of particle {p}");
                let a = generic_force(&box_lat, &bonds, 2e5, &u, &mf, p);
                let b = generic_force(&full, &bonds, 2e5, &u, &mf, p);
                assert_eq!(a, b, "force of particle {p}");
                nonzero += a.iter().filter(|x| **x != 0.0).count();
                let a = gradient_at(&box_lat, fit, &inv, true, &u, p);
                let b = gradient_at(&full, fit, &inv, true, &u, p);
                assert_eq!(a, b, "gradient of particle {p}");
            }
            assert!(nonzero > 2 * n, "too few nonzero forces to compare");
        }
    }
}
