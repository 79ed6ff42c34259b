//! Particle strains and internal forces of a `Model` outside a time step: for the static
//! solve, `strains`, `bond_forces` and `internal_forces`, through the per-particle kernel
//! (multi-body shear) or the per-bond reference passes (`step::reference`).

use super::Model;
use crate::fracture::RecordIndex;
use crate::model::{fit_data, rec_index};
use crate::springs::ShearModel;
use crate::step::kernel::{self, Classify, CHUNK};
use crate::step::reference::{bond_pass, fit_strains, gather, PassMode};
use crate::strain::{self, FitData};
use rayon::prelude::*;

impl Model {
    /// Recompute the strain-fit inverses after fit weights changed.
    pub(crate) fn refresh_fit(&mut self) {
        let (lat, inv, ok) = (&self.lat, &mut self.fit_inv, &mut self.fit_ok);
        let (w, flags) = (&self.fit_w, &self.fit_flags);
        let weight = |b| Model::fit_b_weight(w, flags, b);
        self.pool
            .install(|| strain::fit_inverses(lat, weight, inv, ok));
        self.kern.dirty = true;
    }

    /// Fill `eps` with the particle strains of displacements `u` (nothing for two-body shear).
    pub(crate) fn strains_of(&mut self, u: &[[f64; 3]]) {
        let (lat, shear, inv, ok) = (&self.lat, self.shear, &self.fit_inv, &self.fit_ok);
        let fit = fit_data!(self);
        // The particle strains outside a step: scratch in the kernel (`eps_scratch_mut`),
        // sized even for two-body shear, whose kinematics index but do not read them.
        let eps = self.kern.eps_scratch_mut(self.lat.num_particles());
        if shear == ShearModel::TwoBody || super::energy::generic_audit() {
            self.pool
                .install(|| fit_strains(lat, shear, fit, inv, ok, u, eps));
        } else {
            // The box lattice's fit, the same bits (tests/audit_box.rs).
            self.pool
                .install(|| strain::particle_strains_box(lat, fit, inv, ok, u, eps));
        }
    }

    /// Fill `eps` with the particle strains of the current displacements (for any shear model).
    pub(super) fn update_strain_of_u(&mut self) {
        let (lat, inv, ok, u) = (&self.lat, &self.fit_inv, &self.fit_ok, &self.u);
        let fit = fit_data!(self);
        let eps = self.kern.eps_scratch_mut(self.lat.num_particles());
        self.pool
            .install(|| strain::particle_strains(lat, fit, inv, ok, u, eps));
    }

    /// Internal force on every particle for displacements `u` (linear elastic springs).
    /// Uses `eps` (and on the reference passes `bond_f`) as scratch.
    pub(super) fn internal_forces_of(&mut self, u: &[[f64; 3]], out: &mut [[f64; 3]]) {
        if self.uses_kernel() {
            // The linear operator through the per-particle kernel: no law, broken bonds open.
            self.ensure_kernel(false);
            let Model {
                lat,
                fit_w,
                fit_frozen,
                fit_flags,
                rec_slot,
                rec_bond,
                fit_inv,
                fit_ok,
                micro,
                pool,
                kern,
                broken,
                ..
            } = self;
            let (kn, ks) = (micro.kn, micro.ks);
            let rec = RecordIndex {
                slot: rec_slot,
                bonds: rec_bond,
            };
            let fit = FitData {
                weight: fit_w,
                frozen: fit_frozen,
                flags: fit_flags,
                rec,
            };
            let bonds = kernel::Bonds {
                broken,
                fit,
                law_breakable: None,
                law_out: &[],
                rec,
                contact: false,
            };
            pool.install(|| {
                kernel::strains(kern, lat, fit, fit_inv, fit_ok, u);
                kernel::stress(kern, lat, &bonds, ks, fit_inv);
                let kern = &*kern;
                out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, oc)| {
                    let mut fb = [[0.0f64; 3]; CHUNK];
                    kernel::force_chunk(kern, lat, &bonds, kn, u, c * CHUNK, oc.len(), &mut fb);
                    oc.copy_from_slice(&fb[..oc.len()]);
                });
            });
            return;
        }
        self.reference_forces_of(u, out);
    }

    /// `internal_forces_of` by the per-bond reference passes (leaves each bond's force in
    /// `bond_f`).
    fn reference_forces_of(&mut self, u: &[[f64; 3]], out: &mut [[f64; 3]]) {
        self.strains_of(u);
        self.bond_f.resize(self.lat.num_bonds(), [0.0; 3]);
        let Model {
            lat,
            fit_w,
            fit_inv,
            kern,
            bond_f,
            micro,
            shear,
            pool,
            scratch,
            broken,
            ..
        } = self;
        let eps = kern.eps_scratch();
        let (kn, ks, shear) = (micro.kn, micro.ks, *shear);
        pool.install(|| {
            bond_pass(
                lat,
                shear,
                kn,
                ks,
                u,
                eps,
                fit_w,
                fit_inv,
                broken,
                &PassMode::Linear,
                scratch,
                bond_f,
            );
            out.par_iter_mut()
                .enumerate()
                .with_min_len(512)
                .for_each(|(p, f)| {
                    *f = gather(lat, bond_f, p);
                });
        });
    }

    pub(crate) fn uses_kernel(&self) -> bool {
        self.shear == ShearModel::MultiBody && !self.reference_kernel
    }

    /// Rebuild the kernel's classification when the bonds changed or the law's activity differs
    /// from what it was built for.
    pub(crate) fn ensure_kernel(&mut self, law_on: bool) {
        if self.kern.dirty || self.kern.built_law_on != law_on {
            let c = Classify {
                broken: &self.broken,
                fit_w: &self.fit_w,
                fit_ok: &self.fit_ok,
                law_breakable: law_on.then_some(&self.breakable[..]),
                law: self
                    .law
                    .as_ref()
                    .filter(|_| law_on)
                    .map(|l| (l, &self.recs[..])),
                rec: rec_index!(self),
                fit_inv: &self.fit_inv,
            };
            // In the model's pool: outside an `install` the rebuild's parallel iterators
            // would start rayon's global pool, threads that freeing the lattice cannot join.
            let (kern, lat) = (&mut self.kern, &self.lat);
            self.pool.install(|| kern.rebuild(lat, &c));
        }
    }

    /// Force of every bond on its first particle `bond_i` (N; the force on `bond_j` is its
    /// negative) at the current displacements.
    pub fn bond_forces(&mut self) -> Vec<[f64; 3]> {
        let u = self.u.clone();
        let mut out = vec![[0.0; 3]; u.len()];
        self.reference_forces_of(&u, &mut out);
        self.bond_f.clone()
    }

    /// Internal forces at the current displacements (N), for inspection and tests.
    pub fn internal_forces(&mut self) -> Vec<[f64; 3]> {
        let u = self.u.clone();
        let mut out = vec![[0.0; 3]; u.len()];
        self.internal_forces_of(&u, &mut out);
        out
    }
}
