//! Fracture bookkeeping of a `Model`: the cohesive law and its settings, which bonds may
//! break, pre-cracks (cut at rest or in a loaded lattice), the records of intact law bonds,
//! and what a break does to the strain fit (`record_breaks`). The law itself is in `law`, a
//! bond's response and energy account in `crate::fracture`.

use super::energy::BondEnergy;
use super::Model;
use crate::error::{Error, Result};
use crate::fracture::{
    crosses_rectangle, start_record, BondRecord, Breakable, BrokenBond, DamagedShear, FitEvent,
    FitUpdate, FitWeight, LawVariable, RecordIndex, DENSE_RECORDS, NO_SLOT,
};
use crate::law::BondState;
use crate::law::CohesiveLaw;
use crate::springs::bond_kin;
use crate::strain;
use crate::strain::{FIT_B_ONE, FIT_FROZEN};
use rayon::prelude::*;

impl Model {
    /// Set the cohesive law followed by breakable bonds. Its k_n must equal the model's (build it
    /// with [`Model::law_from_material`]). Fracture stays as switched (off until `set_fracture`).
    pub fn set_law(&mut self, law: CohesiveLaw) -> Result<()> {
        law_stiffness_matches(&law, self.micro.kn).map_err(Error::invalid)?;
        self.assign_records(&[]);
        self.law = Some(law);
        self.kern.dirty = true;
        if self.fracture_on {
            self.start_records();
        }
        self.state_changed();
        Ok(())
    }

    /// The law's k_n must still be the lattice's: `set_material` and `set_stiffness` change
    /// k_n but cannot rescale a law's thresholds, so a fracture step after them needs a new law.
    pub(crate) fn check_law_stiffness(&self) -> Result<()> {
        match &self.law {
            Some(l) => law_stiffness_matches(l, self.micro.kn).map_err(|m| {
                Error::state(format!(
                    "{m} (the material or stiffness changed after the law was set): set a law for the new k_n"
                ))
            }),
            None => Ok(()),
        }
    }

    /// A law with the lattice's k_n and parameters from material by Eqs. 12-14 (l* = spacing).
    pub fn law_from_material(
        &self,
        kind: crate::law::LawKind,
        m: &crate::law::MaterialLawInputs,
        rate: crate::law::RateParams,
    ) -> Result<CohesiveLaw> {
        CohesiveLaw::from_material(kind, self.micro.kn, m, rate)
    }

    pub fn law(&self) -> Option<&CohesiveLaw> {
        self.law.as_ref()
    }

    /// How damaged bonds leave the particles' strain fit (see [`FitWeight`]).
    pub fn set_fit_weight(&mut self, f: FitWeight) {
        self.fit_mode = f;
        self.state_changed();
    }

    /// What the fit does with the weight a bond loses (see [`FitUpdate`]). Set it before any
    /// bond breaks.
    pub fn set_fit_update(&mut self, f: FitUpdate) -> Result<()> {
        if f != self.fit_update
            && self
                .fit_w
                .iter()
                .zip(&self.broken)
                .any(|(w, b)| *w < 1.0 && *b == 0)
        {
            return Err(Error::state(
                "the fit update rule cannot change once bonds have left the fit",
            ));
        }
        if !self.log.is_empty() && f != self.fit_update {
            return Err(Error::state(
                "the fit update rule cannot change once bonds have broken",
            ));
        }
        self.fit_update = f;
        self.state_changed();
        Ok(())
    }

    pub fn fit_update(&self) -> FitUpdate {
        self.fit_update
    }

    pub fn fit_weight(&self) -> FitWeight {
        self.fit_mode
    }

    /// How a softening bond's shear spring follows its damage (see [`DamagedShear`]).
    pub fn set_damaged_shear(&mut self, d: DamagedShear) {
        self.damaged_shear = d;
        self.state_changed();
    }

    pub fn damaged_shear(&self) -> DamagedShear {
        self.damaged_shear
    }

    pub fn set_law_variable(&mut self, v: LawVariable) {
        self.law_var = v;
        self.state_changed();
    }

    pub fn law_variable(&self) -> LawVariable {
        self.law_var
    }

    /// Switch fracture on (bonds follow the law from the next step; each record starts at the
    /// current deformation, so the first step sees no rate spike) or off (bonds elastic, broken
    /// bonds stay broken).
    pub fn set_fracture(&mut self, on: bool) -> Result<()> {
        if on && self.law.is_none() {
            return Err(Error::state(
                "set a cohesive law before switching fracture on",
            ));
        }
        if on {
            self.check_law_stiffness()?;
        }
        self.kern.dirty = true;
        if on && !self.fracture_on {
            self.fracture_on = true;
            self.start_records();
        } else if !on {
            self.fracture_on = false;
        }
        self.state_changed();
        Ok(())
    }

    pub fn fracture_enabled(&self) -> bool {
        self.fracture_on
    }

    /// (Re)start the records of intact breakable bonds at the current displacements, banking
    /// what they had dissipated.
    fn start_records(&mut self) {
        let u = self.u.clone();
        // bond_energies_of leaves the strains of `u` in eps for the records below.
        let (_, d) = self.bond_energies_of(&u);
        self.dissipated_banked = d;
        let Model {
            lat,
            kern,
            micro,
            shear,
            pool,
            broken,
            law_var,
            breakable,
            recs,
            rec_bond,
            ..
        } = self;
        let (kn, ks, shear, var) = (micro.kn, micro.ks, *shear, *law_var);
        let eps = kern.eps_scratch();
        pool.install(|| {
            recs.par_iter_mut()
                .zip(rec_bond.par_iter())
                .with_min_len(2048)
                .for_each(|(r, &b)| {
                    let b = b as usize;
                    if breakable[b] != 0 && broken[b] == 0 {
                        let k = bond_kin(lat, shear, &u, eps, b);
                        start_record(var, kn, ks, &k, r);
                    }
                });
        });
    }

    /// Choose which bonds may break. Bonds already broken stay broken.
    pub fn set_breakable(&mut self, which: Breakable) -> Result<()> {
        match which {
            Breakable::CrossingPlane { axis, value } if axis > 2 || !value.is_finite() => {
                return Err(Error::invalid(format!(
                    "breakable plane: axis must be 0, 1 or 2 and the value finite, got axis = {axis}, value = {value}"
                )));
            }
            Breakable::InsideBox { lo, hi }
                if lo.iter().chain(hi.iter()).any(|x| !x.is_finite()) =>
            {
                return Err(Error::invalid(format!(
                    "breakable box: lo = {lo:?} and hi = {hi:?} must be finite"
                )));
            }
            _ => {}
        }
        for b in 0..self.num_bonds() {
            self.breakable[b] = which.admits(&self.lat, b) as u8;
        }
        if self.law.is_some() || !self.rec_bond.is_empty() {
            self.assign_records(&[]);
        }
        self.kern.dirty = true;
        if self.fracture_on {
            self.start_records();
        }
        self.state_changed();
        Ok(())
    }

    /// Give every breakable bond, and the bonds of `extra` (increasing), a law record, keeping
    /// the records (and frozen fit data) bonds already have. A bond no longer breakable keeps
    /// its record only if it has a history (started, a state other than a virgin one, or
    /// frozen fit data): one that could be read again. Any other record equals the fresh one
    /// such a bond would get, so dropping it changes nothing. Records stay in bond order.
    pub(crate) fn assign_records(&mut self, extra: &[usize]) {
        let nb = self.num_bonds();
        let old_slot = std::mem::take(&mut self.rec_slot);
        let old_bond = std::mem::take(&mut self.rec_bond);
        let old_recs = std::mem::take(&mut self.recs);
        let old_frozen = std::mem::take(&mut self.fit_frozen);
        let index = RecordIndex {
            slot: &old_slot,
            bonds: &old_bond,
        };
        let flags = &self.fit_flags;
        let holds = |b: usize| {
            self.breakable[b] != 0
                || extra.binary_search(&b).is_ok()
                || flags[b] & FIT_FROZEN != 0
                || index.get(b).is_some_and(|s| {
                    let r = &old_recs[s];
                    r.started || r.state != BondState::default()
                })
        };
        let count = (0..nb).filter(|&b| holds(b)).count();
        let mut recs = Vec::with_capacity(count);
        let mut bonds = Vec::with_capacity(count);
        let mut frozen = Vec::with_capacity(if old_frozen.is_empty() { 0 } else { count });
        for b in (0..nb).filter(|&b| holds(b)) {
            let old = index.get(b);
            recs.push(old.map_or_else(BondRecord::default, |s| old_recs[s]));
            bonds.push(b as u32);
            if !old_frozen.is_empty() {
                frozen.push(old.map_or([0.0; 3], |s| old_frozen[s]));
            }
        }
        let mut slot = Vec::new();
        if count * DENSE_RECORDS > nb {
            slot = vec![NO_SLOT; nb];
            for (s, &b) in bonds.iter().enumerate() {
                slot[b as usize] = s as u32;
            }
        }
        self.recs = recs;
        self.rec_bond = bonds;
        self.rec_slot = slot;
        self.fit_frozen = frozen;
        self.rec_f = vec![[0.0; 3]; count];
        self.kern.dirty = true;
    }

    /// Bond b's law record, if it holds one.
    pub(crate) fn record_mut(&mut self, b: usize) -> Option<&mut BondRecord> {
        let s = self.rec_index().get(b)?;
        Some(&mut self.recs[s])
    }

    /// Per-bond breakable flags (1 may break).
    pub fn breakable_mask(&self) -> &[u8] {
        &self.breakable
    }

    /// Cut every bond crossing the rectangle in the plane `x[axis] = value` spanning
    /// `[lo, hi]` in the two other axes (a pre-crack). Cut bonds are broken from the start:
    /// they leave the strain fit and keep only compression contact. They are not in the
    /// broken-bond log. Returns the number of bonds cut.
    pub fn cut_rectangle(
        &mut self,
        axis: usize,
        value: f64,
        lo: [f64; 3],
        hi: [f64; 3],
    ) -> Result<usize> {
        let cut = self.bonds_crossing(axis, value, &lo, &hi)?;
        let mut touched = Vec::with_capacity(2 * cut.len());
        for &b in &cut {
            self.broken[b] = 1;
            self.fit_w[b] = 0.0;
            // B follows the fit weight: 0.
            self.fit_flags[b] &= !FIT_B_ONE;
            if let Some(r) = self.record_mut(b) {
                r.state.broken = 1;
            }
            touched.push(self.lat.bond_i[b] as usize);
            touched.push(self.lat.bond_j[b] as usize);
        }
        self.cut += cut.len();
        self.kern.dirty = true;
        self.refit_particles(&mut touched);
        self.state_changed();
        Ok(cut.len())
    }

    /// Cut every bond crossing the rectangle (as `cut_rectangle`) now, in a loaded lattice: the
    /// way a strip test seeds its crack in a plate already strained, instead of preloading a
    /// plate with the crack in it. Each cut bond leaves the strain fit as a bond that breaks
    /// does (with `FitUpdate::Freeze` its relative displacement stays in the fit's data, so no
    /// particle's strain jumps and no energy is created); the energy it stored is removed with
    /// it and counted as dissipated by the cut. Returns (bonds cut, energy removed in J). Cut
    /// bonds are not in the broken-bond log. The energies are taken at the current
    /// displacements, while `energies` reads the last integer time level: cut at rest (as the
    /// PMMA scene does, after its static stage) for an exact account.
    pub fn cut_rectangle_loaded(
        &mut self,
        axis: usize,
        value: f64,
        lo: [f64; 3],
        hi: [f64; 3],
    ) -> Result<(usize, f64)> {
        let cut = self.bonds_crossing(axis, value, &lo, &hi)?;
        let u = self.u.clone();
        self.strains_of(&u);
        let e = BondEnergy::of(self, &u);
        let mut events = Vec::new();
        let (mut removed, mut banked) = (0.0, 0.0);
        for &b in &cut {
            let (i, j) = (self.lat.bond_i[b] as usize, self.lat.bond_j[b] as usize);
            let stored = e.at(b).0;
            removed += stored;
            // A law record's work already holds what the bond stores, and once broken its whole
            // account counts as dissipated; any other bond's energy is banked here.
            if e.law_of(b).is_none() {
                banked += stored;
            }
            events.push(FitEvent {
                bond: b as u32,
                weight: 0.0,
                broke_now: false,
                du: [u[j][0] - u[i][0], u[j][1] - u[i][1], u[j][2] - u[i][2]],
            });
        }
        // Every bond whose weight drops holds a record (for its frozen fit data).
        if cut.iter().any(|&b| self.rec_index().get(b).is_none()) {
            self.assign_records(&cut);
        }
        self.record_breaks(&events, self.time);
        for ev in &events {
            let b = ev.bond as usize;
            self.broken[b] = 1;
            if let Some(r) = self.record_mut(b) {
                r.state.broken = 1;
            }
        }
        self.dissipated_banked += banked;
        self.cut += events.len();
        self.kern.dirty = true;
        self.state_changed();
        Ok((events.len(), removed))
    }

    /// The intact bonds crossing a pre-crack rectangle, in bond order (its arguments checked).
    fn bonds_crossing(
        &self,
        axis: usize,
        value: f64,
        lo: &[f64; 3],
        hi: &[f64; 3],
    ) -> Result<Vec<usize>> {
        check_rectangle(axis, value, lo, hi)?;
        let lat = &self.lat;
        Ok((0..lat.num_bonds())
            .filter(|&b| {
                let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                self.broken[b] == 0
                    && crosses_rectangle(&lat.pos[i], &lat.pos[j], axis, value, lo, hi)
            })
            .collect())
    }

    /// What the bonds of `events` leaving the fit (and breaking, where `broke_now`) at time `t`
    /// do: their fit weights drop (`FitUpdate`: refit, or the lost part frozen), their
    /// particles take the kernel's generic path, and a break enters the broken-bond log.
    pub(crate) fn record_breaks(&mut self, events: &[FitEvent], t: f64) {
        let mut touched = Vec::with_capacity(2 * events.len());
        for ev in events {
            let b = ev.bond as usize;
            let (i, j) = (self.lat.bond_i[b] as usize, self.lat.bond_j[b] as usize);
            let lost = self.fit_w[b] - ev.weight;
            let b_weight = Model::fit_b_weight(&self.fit_w, &self.fit_flags, b);
            self.fit_w[b] = ev.weight;
            self.kern.mark_generic(i);
            self.kern.mark_generic(j);
            touched.push(i);
            touched.push(j);
            match self.fit_update {
                FitUpdate::Refit => {
                    // B follows the fit weight.
                    self.fit_flags[b] &= !FIT_B_ONE;
                }
                FitUpdate::Freeze | FitUpdate::FreezeMidstep => {
                    // B keeps its weight, which is 1 here: it can be below 1 only by a cut
                    // (the bond is broken then, and has no events) or under Refit (which
                    // cannot change to Freeze while a bond is out of the fit and intact).
                    debug_assert!(b_weight == 1.0, "bond {b}: weight {b_weight} in B");
                    self.fit_flags[b] |= FIT_B_ONE | FIT_FROZEN;
                    let s = self
                        .rec_index()
                        .get(b)
                        .expect("a bond whose fit weight drops holds a law record");
                    if self.fit_frozen.is_empty() {
                        self.fit_frozen = vec![[0.0; 3]; self.recs.len()];
                    }
                    for (fz, du) in self.fit_frozen[s].iter_mut().zip(&ev.du) {
                        *fz += lost * du;
                    }
                }
            }
            if !ev.broke_now {
                continue;
            }
            self.broken[b] = 1;
            let (pi, pj) = (self.lat.pos[i], self.lat.pos[j]);
            self.log.push(BrokenBond {
                i: i as u32,
                j: j as u32,
                time: t,
                midpoint: [
                    0.5 * (pi[0] + pj[0]),
                    0.5 * (pi[1] + pj[1]),
                    0.5 * (pi[2] + pj[2]),
                ],
            });
        }
        if self.fit_update == FitUpdate::Refit {
            self.refit_particles(&mut touched);
        }
    }

    /// Recompute the strain-fit inverses of the given particles (after their bonds changed).
    /// Recompute the inverse fit matrices of the given particles after B changed.
    pub(super) fn refit_particles(&mut self, ps: &mut Vec<usize>) {
        ps.sort_unstable();
        ps.dedup();
        for &p in ps.iter() {
            let (w, flags) = (&self.fit_w, &self.fit_flags);
            let (inv, ok) =
                strain::fit_inverse_at(&self.lat, |b| Model::fit_b_weight(w, flags, b), p);
            self.fit_inv[p] = inv;
            self.fit_ok[p] = ok;
        }
    }

    /// Number of bonds broken by the law so far (pre-crack cuts not included).
    pub fn num_broken(&self) -> usize {
        self.log.len()
    }

    /// Number of bonds cut by pre-cracks.
    pub fn num_cut(&self) -> usize {
        self.cut
    }

    /// Bonds broken by the law, in the order they broke; `&log[cursor..]` are those broken
    /// since a caller last read `cursor = log.len()`.
    pub fn broken_log(&self) -> &[BrokenBond] {
        &self.log
    }

    /// The law records (empty until a law is set), one per bond of `record_bonds`: the
    /// breakable bonds (and any bond no longer breakable whose record has a history), in bond
    /// order.
    pub fn bond_records(&self) -> &[BondRecord] {
        &self.recs
    }

    /// The bond of each of `bond_records`, increasing.
    pub fn record_bonds(&self) -> &[u32] {
        &self.rec_bond
    }

    /// Bond b's law record, if it holds one.
    pub fn bond_record(&self, b: usize) -> Option<&BondRecord> {
        if b >= self.num_bonds() {
            return None;
        }
        self.rec_index().get(b).map(|s| &self.recs[s])
    }

    /// Per-bond weight in the particles' strain fit (1 intact, 0 out of the fit's data).
    pub fn fit_weights(&self) -> &[f64] {
        &self.fit_w
    }

    /// Per-bond broken flags (law breaks and cuts).
    pub fn broken_mask(&self) -> &[u8] {
        &self.broken
    }

    /// Per-particle damage: fraction of its bonds broken (law or cut).
    pub fn damage(&self) -> Vec<f64> {
        (0..self.num_particles())
            .map(|p| {
                let r = self.lat.adj(p);
                if r.is_empty() {
                    return 0.0;
                }
                let nb = r.len() as f64;
                r.filter(|&k| self.broken[self.lat.adj_bond[k] as usize] != 0)
                    .count() as f64
                    / nb
            })
            .collect()
    }
}

/// The arguments of a pre-crack rectangle (`Model::cut_rectangle` and its loaded form).
fn check_rectangle(axis: usize, value: f64, lo: &[f64; 3], hi: &[f64; 3]) -> Result<()> {
    if axis > 2 {
        return Err(Error::invalid(format!(
            "axis must be 0, 1 or 2, got {axis}"
        )));
    }
    if !value.is_finite() {
        return Err(Error::invalid(format!(
            "pre-crack rectangle: value must be finite, got {value}"
        )));
    }
    for (name, x) in [("lo", lo), ("hi", hi)] {
        if let Some(a) = x.iter().position(|c| !c.is_finite()) {
            return Err(Error::invalid(format!(
                "pre-crack rectangle: {name}[{a}] must be finite, got {}",
                x[a]
            )));
        }
    }
    Ok(())
}

/// Err(message) when a law's k_n differs from the lattice's k_n (N/m).
fn law_stiffness_matches(law: &CohesiveLaw, kn: f64) -> std::result::Result<(), String> {
    let kn_law = law.params().kn;
    if (kn_law - kn).abs() > 1e-9 * kn {
        Err(format!(
            "the law's k_n = {kn_law:.6e} N/m differs from the lattice's k_n = {kn:.6e} N/m"
        ))
    } else {
        Ok(())
    }
}
