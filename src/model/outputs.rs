//! What a host reads beyond the state: each bond's normal force, damage and law state, each
//! particle's virial stress, and the VTK snapshot of them all (`crate::vtk`).
//!
//! Forces and stresses are taken at the current displacements with every law bond at the
//! damaged secant of the state its last step left (no state is changed): the response whose
//! energy the audit counts as stored. The stress is the virial of the bond springs' forces, the
//! gradient of their energy, so in a homogeneous strain it is the continuum stress of the
//! lattice's elastic constants.

use super::energy::BondEnergy;
use super::Model;
use crate::error::Result;
use crate::law::BondState;
use crate::springs::{dot, BondKinematics};
use crate::strain::Sym3;
use crate::vtk;
use rayon::prelude::*;
use std::path::Path;

/// The kind of each cell of a snapshot's broken bonds (`Model::write_vtk`).
pub const BOND_BROKEN_BY_LAW: i32 = 1;
pub const BOND_CUT: i32 = 2;

impl Model {
    /// Per bond, the force of its normal spring (N, > 0 in tension) at the current
    /// displacements: k_n u_n for an intact elastic or undamaged law bond, d k_n u_n in tension
    /// for a damaged law bond (d its secant ratio f_max / (u_max k_n)), k_n min(u_n, 0) (contact
    /// only) for a broken or cut one. It reads only the normal elongation u_n (`secant_at`),
    /// so no strain is fitted: one pass over the bonds.
    pub fn bond_normal_forces(&self) -> Vec<f64> {
        let (lat, u) = (&self.lat, &self.u[..]);
        let e = BondEnergy::of(self, u);
        self.pool.install(|| {
            (0..lat.num_bonds())
                .into_par_iter()
                .with_min_len(4096)
                .map(|b| {
                    let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                    let (n, _) = lat.geom(b);
                    let du = [u[j][0] - u[i][0], u[j][1] - u[i][1], u[j][2] - u[i][2]];
                    let k = BondKinematics {
                        un: dot(&du, n),
                        us: [0.0; 3],
                    };
                    e.secant_at(b, &k).0
                })
                .collect()
        })
    }

    /// Per bond, its damage in [0, 1]: 1 - (f_max / u_max) / k_n, the loss of its secant
    /// stiffness, for a law bond; 1 for a bond broken by the law or cut by a pre-crack; 0 for an
    /// intact bond without a law record or one still undamaged. One pass over the bonds.
    pub fn bond_damage(&self) -> Vec<f64> {
        let rec = self.rec_index();
        let kn = self.micro.kn;
        (0..self.lat.num_bonds())
            .map(|b| {
                if self.broken[b] != 0 {
                    return 1.0;
                }
                let law = match &self.law {
                    Some(l) if self.breakable[b] != 0 => l,
                    _ => return 0.0,
                };
                match rec.get(b).map(|s| &self.recs[s]) {
                    Some(r) if r.started && !law.undamaged(&r.state) => {
                        (1.0 - crate::fracture::secant_ratio(kn, &r.state)).clamp(0.0, 1.0)
                    }
                    _ => 0.0,
                }
            })
            .collect()
    }

    /// Per bond, its law state: the record of a bond that holds one, else a virgin state; `broken`
    /// is 1 for every bond broken by the law or cut (a cut bond's record may not say so).
    /// A copy: the records are placed by their bond list, not searched bond by bond.
    pub fn bond_states(&self) -> Vec<BondState> {
        let mut out = vec![BondState::default(); self.lat.num_bonds()];
        for (r, &b) in self.recs.iter().zip(&self.rec_bond) {
            out[b as usize] = r.state;
        }
        for (s, &x) in out.iter_mut().zip(&self.broken) {
            if x != 0 {
                s.broken = 1;
            }
        }
        out
    }

    /// Per particle, the virial stress (Pa, > 0 in tension) at the current displacements:
    /// sigma_p = 1 / (2 d^3) sum over p's bonds of l_b sym(n_b f_b^T), where f_b = F_n n_b +
    /// s k_s u_s,b is the bond's spring force (its normal force as `bond_normal_forces` and its
    /// shear spring's, scaled as damage scales it), n_b and l_b its reference direction and length,
    /// and d^3 the volume of a particle of the simple cubic lattice. Voigt order [xx, yy, zz, yz,
    /// xz, xy]. A particle with missing neighbours (a surface) sees only its own bonds over the
    /// full volume. One strain fit, one pass over the bonds and one over the particles.
    pub fn particle_stresses(&mut self) -> Vec<Sym3> {
        let u = std::mem::take(&mut self.u);
        self.strains_of(&u);
        let ks = self.micro.ks;
        // Per bond, l sym(n f^T) / 2 (the share of each end) over d^3.
        let d = self.lat.spacing;
        let c = 0.5 / (d * d * d);
        let bond: Vec<Sym3> = {
            let e = BondEnergy::of(self, &u);
            let lat = &self.lat;
            self.pool.install(|| {
                (0..lat.num_bonds())
                    .into_par_iter()
                    .with_min_len(4096)
                    .map(|b| {
                        let (k, fnorm, scale) = e.secant(b);
                        let (n, l) = lat.geom(b);
                        let s = ks * scale;
                        let f = [
                            fnorm * n[0] + s * k.us[0],
                            fnorm * n[1] + s * k.us[1],
                            fnorm * n[2] + s * k.us[2],
                        ];
                        let w = c * l;
                        [
                            w * n[0] * f[0],
                            w * n[1] * f[1],
                            w * n[2] * f[2],
                            0.5 * w * (n[1] * f[2] + n[2] * f[1]),
                            0.5 * w * (n[0] * f[2] + n[2] * f[0]),
                            0.5 * w * (n[0] * f[1] + n[1] * f[0]),
                        ]
                    })
                    .collect()
            })
        };
        self.u = u;
        let lat = &self.lat;
        self.pool.install(|| {
            (0..lat.num_particles())
                .into_par_iter()
                .with_min_len(512)
                .map(|p| {
                    let mut s = [0.0; 6];
                    for k in lat.adj(p) {
                        let t = &bond[lat.adj_bond[k] as usize];
                        for a in 0..6 {
                            s[a] += t[a];
                        }
                    }
                    s
                })
                .collect()
        })
    }

    /// The bonds broken by the law (`BOND_BROKEN_BY_LAW`) or cut (`BOND_CUT`), in bond order:
    /// (i, j, kind).
    pub fn broken_bond_cells(&self) -> Vec<(usize, usize, i32)> {
        let rec = self.rec_index();
        (0..self.lat.num_bonds())
            .filter(|&b| self.broken[b] != 0)
            .map(|b| {
                let by_law = rec
                    .get(b)
                    .is_some_and(|s| self.recs[s].state.broken != 0 && self.recs[s].started);
                (
                    self.lat.bond_i[b] as usize,
                    self.lat.bond_j[b] as usize,
                    if by_law { BOND_BROKEN_BY_LAW } else { BOND_CUT },
                )
            })
            .collect()
    }

    /// Write a VTK snapshot of the lattice to `path` (`crate::vtk::write_particles`): the
    /// particles with displacement, velocity, strain, stress and damage, and the broken bonds
    /// as lines, with `time` (s) as its TIME. Atomic: a temporary file in the same directory
    /// renamed over `path`.
    pub fn write_vtk(
        &mut self,
        path: &Path,
        title: &str,
        time: f64,
        fmt: vtk::Format,
    ) -> Result<()> {
        let strain = self.strains().to_vec();
        let stress = self.particle_stresses();
        let damage = self.damage();
        let lines = self.broken_bond_cells();
        let p = vtk::Particles {
            time,
            positions: self.positions(),
            displacement: self.displacements(),
            velocity: self.velocities(),
            strain: &strain,
            stress: &stress,
            damage: &damage,
            lines: &lines,
        };
        vtk::write_particles(path, title, &p, fmt)
    }
}
