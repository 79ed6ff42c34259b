//! The energy account of a `Model`: kinetic, elastic and dissipated energy at the last integer
//! time level, per-bond energies, the energy law bonds create, and its payback by damping
//! (`set_energy_payback`). Every sum runs over fixed chunks (`chunked_sum`), so it does not
//! depend on the thread count.

use super::Model;
use crate::fracture::{
    broken_response, elastic_response, law_variable, secant_ratio, shear_damage, stored_energy,
    BondRecord, DamagedShear, LawVariable, RecordIndex,
};
use crate::lattice::Lattice;
use crate::law::CohesiveLaw;
use crate::springs::{bond_kin, BondKinematics, ShearModel};
use crate::step::kernel::lane::{Lane, F4, LANES};
use crate::step::kernel::CHUNK;
use crate::strain::Sym3;
use rayon::prelude::*;

thread_local! {
    /// `with_generic_audit` is running on this thread.
    static GENERIC_AUDIT: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether the audit and the outputs take the generic strain fit and bond-energy pass
/// (`with_generic_audit`) instead of the box lattice's (the same bits).
pub(crate) fn generic_audit() -> bool {
    GENERIC_AUDIT.with(|g| g.get())
}

/// Run `f` with the energy audit, the per-bond energies and the outputs that fit strains on
/// the generic paths (adjacency fit with per-bond normal patterns, the per-bond energy through
/// `BondEnergy::at`), for the tests that check the box lattice's paths against them bit for bit.
#[doc(hidden)]
pub fn with_generic_audit<R>(f: impl FnOnce() -> R) -> R {
    struct Reset(bool);
    impl Drop for Reset {
        fn drop(&mut self) {
            GENERIC_AUDIT.with(|g| g.set(self.0));
        }
    }
    let _reset = Reset(GENERIC_AUDIT.with(|g| g.replace(true)));
    f()
}

/// Energies of the lattice at the last completed integer time level t_n (J).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// Time t_n (s) the energies refer to (one step before `Model::time`).
    pub time: f64,
    /// 1/2 sum m v_{n-1/2} . v_{n+1/2}: the kinetic energy that central differences conserve.
    pub kinetic: f64,
    /// Elastic energy of the springs at u_n.
    pub elastic: f64,
    /// Work done on the lattice by prescribed displacements and external forces.
    pub external_work: f64,
    /// Energy removed by damping.
    pub damping: f64,
    /// Energy dissipated by the bonds' cohesive law: work done on them beyond what their damaged
    /// secants store (J).
    pub dissipated: f64,
}

impl Energies {
    /// Err(Numerical) naming the first NaN or Inf among the energies: the state is not finite
    /// (the C functions do not return OK with such values).
    pub fn check_finite(&self) -> crate::error::Result<()> {
        let named = [
            ("kinetic", self.kinetic),
            ("elastic", self.elastic),
            ("external work", self.external_work),
            ("damping work", self.damping),
            ("dissipated", self.dissipated),
        ];
        match named.iter().find(|(_, v)| !v.is_finite()) {
            None => Ok(()),
            Some((name, v)) => Err(crate::error::Error::numerical(format!(
                "the state is not finite: the {name} energy is {v}"
            ))),
        }
    }

    /// Where the external work went: kinetic + elastic + dissipated + damping (J). The audit
    /// compares its change with the change of `external_work`.
    pub fn held(&self) -> f64 {
        self.kinetic + self.elastic + self.dissipated + self.damping
    }
}

impl Model {
    /// Energies at the last integer time level (see `Energies`).
    pub fn energies(&mut self) -> Energies {
        let dt = self.dt;
        // The parallel sums run in the model's pool: outside an `install` they would start
        // rayon's global pool, threads that freeing the lattice cannot join.
        let pool = std::sync::Arc::clone(&self.pool);
        let un = self.u_integer_level();
        let (elastic, dissipated) = self.bond_energies_of(&un);
        let m = self.micro.mass;
        let kinetic = pool.install(|| {
            chunked_sum(self.u.len(), |p| {
                let (a, b) = (self.v_prev[p], self.v[p]);
                0.5 * m * (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
            })
        });
        Energies {
            time: self.time - if self.steps > 0 { dt } else { 0.0 },
            kinetic,
            elastic,
            external_work: self.work_ext,
            damping: self.work_damp,
            dissipated,
        }
    }

    /// The displacements at the last integer time level, where the law records' work was
    /// last advanced (the velocities are at the half level after it).
    fn u_integer_level(&self) -> Vec<[f64; 3]> {
        let dt = self.dt;
        // In the model's pool, as every parallel pass (rayon's global pool's threads could not
        // be joined when the lattice is freed).
        self.pool.install(|| {
            self.u
                .par_iter()
                .zip(self.v.par_iter())
                .map(|(u, v)| [u[0] - dt * v[0], u[1] - dt * v[1], u[2] - dt * v[2]])
                .collect()
        })
    }

    /// Elastic energy of the springs at the current displacements (J).
    pub fn elastic_energy(&mut self) -> f64 {
        let u = self.u.clone();
        self.bond_energies_of(&u).0
    }

    /// (stored, dissipated) energy of all bonds at displacements `u` with the current records.
    pub(super) fn bond_energies_of(&mut self, u: &[[f64; 3]]) -> (f64, f64) {
        self.strains_of(u);
        let banked = self.dissipated_banked;
        let e = BondEnergy::of(self, u);
        let generic = generic_audit();
        self.pool.install(|| {
            let n = e.lat.num_bonds();
            let [stored, dissipated] = if generic {
                chunked_sum2(n, |b| {
                    let (s, d) = e.at(b);
                    [s, d]
                })
            } else {
                // `at` with the shear model fixed outside the loop, four elastic bonds at a
                // time (one per lane) and the law bonds out of line: the same operations per
                // bond, summed in the same chunks and order.
                let avx2 = self.kern.avx2();
                let two = e.shear == ShearModel::TwoBody;
                chunked_sum2_by(n, |first, end| match (two, avx2) {
                    (true, false) => e.sum_range::<false>(first, end),
                    (false, false) => e.sum_range::<true>(first, end),
                    // SAFETY: `avx2` only where the CPU has it (`Kernel::avx2`).
                    (true, true) => unsafe { e.sum_range_avx2::<false>(first, end) },
                    (false, true) => unsafe { e.sum_range_avx2::<true>(first, end) },
                })
            };
            (stored, banked + dissipated)
        })
    }

    /// Per-bond (stored, dissipated) energy (J) at the last integer time level (as `energies`),
    /// in bond order: where a run stored and spent its energy. The dissipated part is the work
    /// done on the bond by its law since fracture was switched on less what it stores now (0
    /// for bonds without a started law record); `energies().dissipated` is their sum plus what
    /// earlier fracture stages and loaded cuts banked. A negative value is energy the bond's
    /// forces created.
    pub fn bond_energies(&mut self) -> Vec<[f64; 2]> {
        let u = self.u_integer_level();
        self.strains_of(&u);
        let e = BondEnergy::of(self, &u);
        // As `bond_energies_of`: the shear model fixed outside the loop (the same bits).
        let generic = generic_audit();
        let shear = match e.shear {
            ShearModel::TwoBody => ShearModel::TwoBody,
            _ => ShearModel::MultiBody,
        };
        self.pool.install(|| {
            (0..e.lat.num_bonds())
                .into_par_iter()
                .map(|b| {
                    let (s, d) = if generic {
                        e.at(b)
                    } else {
                        e.at_with(b, e.kin_of(shear, b))
                    };
                    [s, d]
                })
                .collect()
        })
    }

    /// Energy the law bonds created since the model was built (J, >= 0): for each bond and step,
    /// the negative part of its dissipation increment (work done on it over the step less the
    /// change of what it stores), summed. An energy-honest law gives 0 up to its time
    /// integration (RI with k_s = 0: exactly 0; RD-F adds a little where a bond on the
    /// rate-boosted envelope starts to unload). With
    /// k_s < 0 it counts the energy a damaged bond's fading or dropped negative shear spring
    /// releases at fixed deformation, when it is released; `bond_energies` shows only each
    /// bond's net dissipation, in which a bond that later breaks pays that energy back from
    /// its fracture work. A failed `step` call puts it back with the rest of the state.
    pub fn energy_created(&self) -> f64 {
        self.energy_created
    }

    /// Stored energy of the bonds whose reference midpoint lies at x > `x` (J), at the current
    /// displacements.
    pub fn bond_energy_beyond_x(&mut self, x: f64) -> f64 {
        let u = self.u.clone();
        self.strains_of(&u);
        let e = BondEnergy::of(self, &u);
        let lat = e.lat;
        self.pool.install(|| {
            chunked_sum(lat.num_bonds(), |b| {
                let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                if 0.5 * (lat.pos[i][0] + lat.pos[j][0]) <= x || e.broken[b] != 0 {
                    return 0.0;
                }
                elastic_response(e.kn, e.ks, &e.kin(b)).stored
            })
        })
    }

    /// Pay back, as kinetic energy removed, the energy the law bonds create (`energy_created`).
    /// With k_s < 0 a damaged bond's fading or dropped negative shear spring releases energy no
    /// work paid for (`DamagedShear`). With payback on, the change over a step of each bond's
    /// net creation (the negative part of its net dissipation, `fracture::law_response`)
    /// becomes a debt of its two particles, half each, or a credit when the bond pays it back
    /// from its fracture work. A particle in debt feels the damping force -c m (v - v_nbr)
    /// (v_nbr: the mean velocity of its lattice neighbours, so rigid motion is not damped),
    /// with c set each step to remove the debt in that step, at most c dt = 1/2. What it
    /// removes is counted in `Energies::damping` and `energy_paid_back`, and taken off the
    /// debt; a particle that does not move relative to its neighbours, or whose DOFs are all
    /// prescribed, keeps its debt (`energy_unpaid`). Energy a bond creates and later pays
    /// back itself is paid twice, the second time as extra dissipation. Off by default. A
    /// numerical remedy, not the paper's: the force jump that created the energy is unchanged
    /// (docs/formulation.md).
    pub fn set_energy_payback(&mut self, on: bool) {
        self.payback = on;
        if on && self.debt.len() != self.lat.num_particles() {
            self.debt = vec![0.0; self.lat.num_particles()];
        }
        self.state_changed();
    }

    pub fn energy_payback(&self) -> bool {
        self.payback
    }

    /// Energy paid back so far (J, see `set_energy_payback`).
    pub fn energy_paid_back(&self) -> f64 {
        self.energy_paid
    }

    /// Energy still owed by the particles, net (J, see `set_energy_payback`): negative where
    /// bonds paid back more than was still owed (a credit).
    pub fn energy_debt(&self) -> f64 {
        // fold from +0.0: an empty sum of f64 is -0.0.
        self.debt.iter().fold(0.0, |a, d| a + d)
    }

    /// The particles' debts without their credits (J, >= 0): what the payback has not yet
    /// taken back.
    pub fn energy_unpaid(&self) -> f64 {
        self.debt.iter().fold(0.0, |a, d| a + d.max(0.0))
    }
}

/// What the energy of one bond depends on (`Model::bond_energies_of`, `Model::bond_energies`).
pub(super) struct BondEnergy<'a> {
    lat: &'a Lattice,
    u: &'a [[f64; 3]],
    eps: &'a [Sym3],
    kn: f64,
    ks: f64,
    shear: ShearModel,
    var: LawVariable,
    ds: DamagedShear,
    law: Option<&'a CohesiveLaw>,
    broken: &'a [u8],
    breakable: &'a [u8],
    recs: &'a [BondRecord],
    rec: RecordIndex<'a>,
}

impl<'a> BondEnergy<'a> {
    pub(super) fn of(m: &'a Model, u: &'a [[f64; 3]]) -> Self {
        BondEnergy {
            lat: &m.lat,
            u,
            eps: m.kern.eps_scratch(),
            kn: m.micro.kn,
            ks: m.micro.ks,
            shear: m.shear,
            var: m.law_var,
            ds: m.damaged_shear,
            law: m.law.as_ref(),
            broken: &m.broken,
            breakable: &m.breakable,
            recs: &m.recs,
            rec: m.rec_index(),
        }
    }

    /// (stored, dissipated) of bond b. The records hold the work done up to the last bond pass
    /// (t_n); their stored energy is evaluated there too.
    /// The law bond b follows, if it is a law bond with a started record.
    pub(super) fn law_of(&self, b: usize) -> Option<&'a CohesiveLaw> {
        self.law
            .filter(|_| self.breakable[b] != 0 && self.rec(b).is_some_and(|r| r.started))
    }

    /// Bond b's law record, if it holds one.
    fn rec(&self, b: usize) -> Option<&'a BondRecord> {
        self.rec.get(b).map(|s| &self.recs[s])
    }

    /// Bond b's kinematics.
    fn kin(&self, b: usize) -> BondKinematics {
        bond_kin(self.lat, self.shear, self.u, self.eps, b)
    }

    /// Bond b's kinematics, normal force (N, > 0 in tension) and factor on k_s u_s at the
    /// displacements and strains it was made with, a law bond at the damaged secant of its
    /// current state (no state change): the response `stored_energy` stores.
    pub(super) fn secant(&self, b: usize) -> (BondKinematics, f64, f64) {
        let k = self.kin(b);
        let (fnorm, scale) = self.secant_at(b, &k);
        (k, fnorm, scale)
    }

    /// `secant` at the kinematics `k` of bond b. The normal force reads only `k.un`: a damaged
    /// bond is in tension (law variable > 0 and u_n > 0) exactly when u_n > 0, whatever the
    /// law variable (each is > 0 only when u_n > 0 or, `TensileNorm`, with a shear opening).
    pub(super) fn secant_at(&self, b: usize, k: &BondKinematics) -> (f64, f64) {
        let k = *k;
        let r = match self.law_of(b).zip(self.rec(b)) {
            None if self.broken[b] != 0 => broken_response(self.kn, &k),
            None => elastic_response(self.kn, self.ks, &k),
            Some((_, r)) if r.state.broken != 0 => broken_response(self.kn, &k),
            Some((law, r)) if law.undamaged(&r.state) => elastic_response(self.kn, self.ks, &k),
            Some((_, r)) => {
                let d = secant_ratio(self.kn, &r.state);
                let fnorm = if law_variable(self.var, &k) > 0.0 && k.un > 0.0 {
                    d * self.kn * k.un
                } else {
                    self.kn * k.un
                };
                return (fnorm, shear_damage(self.ds, self.ks, d) * d);
            }
        };
        (r.fnorm, r.shear_scale)
    }

    pub(super) fn at(&self, b: usize) -> (f64, f64) {
        self.at_law(b, self.kin(b))
    }

    /// Bond b's kinematics with the shear model `shear` (the model's, or `MultiBody` for
    /// `MultiBodyLiteral`, whose kinematics are the same), fixed by the caller.
    #[inline(always)]
    fn kin_of(&self, shear: ShearModel, b: usize) -> BondKinematics {
        bond_kin(self.lat, shear, self.u, self.eps, b)
    }

    /// `at` at bond b's kinematics `k`: a bond that follows no law inline, a law bond through
    /// `at_law` (the same result).
    #[inline(always)]
    fn at_with(&self, b: usize, k: BondKinematics) -> (f64, f64) {
        if self.law.is_some() && self.breakable[b] != 0 {
            return self.at_law(b, k);
        }
        let stored = if self.broken[b] != 0 {
            broken_response(self.kn, &k).stored
        } else {
            elastic_response(self.kn, self.ks, &k).stored
        };
        (stored, 0.0)
    }

    /// Bond b follows no law and is not broken: its energy is the linear spring's.
    #[inline(always)]
    fn elastic(&self, b: usize) -> bool {
        (self.law.is_none() || self.breakable[b] == 0) && self.broken[b] == 0
    }

    /// The sums of `at` over bonds first..end, from 0.0, in bond order: four elastic bonds at
    /// a time through `elastic_stored` (MB: multi-body shear, else two-body), the others
    /// through `at_with`.
    #[inline(always)]
    fn sum_range<const MB: bool>(&self, first: usize, end: usize) -> [f64; 2] {
        let shear = if MB {
            ShearModel::MultiBody
        } else {
            ShearModel::TwoBody
        };
        let (lat, u, eps) = (self.lat, self.u, self.eps);
        let (hkn, hks) = (F4::splat(0.5 * self.kn), F4::splat(0.5 * self.ks));
        let mut s = [0.0f64; 2];
        let mut b = first;
        while b < end {
            if b + LANES <= end
                && self.elastic(b)
                && self.elastic(b + 1)
                && self.elastic(b + 2)
                && self.elastic(b + 3)
            {
                let (i0, i1, i2, i3) = (
                    lat.bond_i[b] as usize,
                    lat.bond_i[b + 1] as usize,
                    lat.bond_i[b + 2] as usize,
                    lat.bond_i[b + 3] as usize,
                );
                let (j0, j1, j2, j3) = (
                    lat.bond_j[b] as usize,
                    lat.bond_j[b + 1] as usize,
                    lat.bond_j[b + 2] as usize,
                    lat.bond_j[b + 3] as usize,
                );
                let (g0, g1, g2, g3) = (
                    lat.geom(b),
                    lat.geom(b + 1),
                    lat.geom(b + 2),
                    lat.geom(b + 3),
                );
                macro_rules! lanes {
                    ($v:expr, $c:expr, $a:expr, $b2:expr, $c2:expr, $d:expr) => {
                        F4([$v[$a][$c], $v[$b2][$c], $v[$c2][$c], $v[$d][$c]])
                    };
                }
                let mut g = Gathered {
                    n: [
                        F4([g0.0[0], g1.0[0], g2.0[0], g3.0[0]]),
                        F4([g0.0[1], g1.0[1], g2.0[1], g3.0[1]]),
                        F4([g0.0[2], g1.0[2], g2.0[2], g3.0[2]]),
                    ],
                    l: F4([g0.1, g1.1, g2.1, g3.1]),
                    ui: [
                        lanes!(u, 0, i0, i1, i2, i3),
                        lanes!(u, 1, i0, i1, i2, i3),
                        lanes!(u, 2, i0, i1, i2, i3),
                    ],
                    uj: [
                        lanes!(u, 0, j0, j1, j2, j3),
                        lanes!(u, 1, j0, j1, j2, j3),
                        lanes!(u, 2, j0, j1, j2, j3),
                    ],
                    ei: Default::default(),
                    ej: Default::default(),
                };
                if MB {
                    g.ei = [
                        lanes!(eps, 0, i0, i1, i2, i3),
                        lanes!(eps, 1, i0, i1, i2, i3),
                        lanes!(eps, 2, i0, i1, i2, i3),
                        lanes!(eps, 3, i0, i1, i2, i3),
                        lanes!(eps, 4, i0, i1, i2, i3),
                        lanes!(eps, 5, i0, i1, i2, i3),
                    ];
                    g.ej = [
                        lanes!(eps, 0, j0, j1, j2, j3),
                        lanes!(eps, 1, j0, j1, j2, j3),
                        lanes!(eps, 2, j0, j1, j2, j3),
                        lanes!(eps, 3, j0, j1, j2, j3),
                        lanes!(eps, 4, j0, j1, j2, j3),
                        lanes!(eps, 5, j0, j1, j2, j3),
                    ];
                }
                let v = elastic_stored::<MB>(&g, hkn, hks);
                for q in 0..LANES {
                    s[0] += v.0[q];
                    s[1] += 0.0;
                }
                b += LANES;
            } else {
                let (st, d) = self.at_with(b, self.kin_of(shear, b));
                s[0] += st;
                s[1] += d;
                b += 1;
            }
        }
        s
    }

    /// `sum_range` compiled for AVX2. SAFETY: the CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sum_range_avx2<const MB: bool>(&self, first: usize, end: usize) -> [f64; 2] {
        self.sum_range::<MB>(first, end)
    }

    #[cfg(not(target_arch = "x86_64"))]
    unsafe fn sum_range_avx2<const MB: bool>(&self, first: usize, end: usize) -> [f64; 2] {
        self.sum_range::<MB>(first, end)
    }

    /// `at` at bond b's kinematics `k`.
    #[inline(never)]
    fn at_law(&self, b: usize, k: BondKinematics) -> (f64, f64) {
        let law = match self.law_of(b) {
            Some(law) => law,
            None => {
                let stored = if self.broken[b] != 0 {
                    broken_response(self.kn, &k).stored
                } else {
                    elastic_response(self.kn, self.ks, &k).stored
                };
                return (stored, 0.0);
            }
        };
        let Some(r) = self.rec(b) else {
            unreachable!("law_of gave a law only for a bond with a record")
        };
        let stored = stored_energy(law, self.var, self.ds, self.kn, self.ks, &k, &r.state);
        if r.state.broken != 0 {
            // A broken bond's account closed when it broke (in tension, storing nothing); its
            // later contact energy is stored energy, not a refund.
            return (stored, r.work);
        }
        (stored, r.work - stored)
    }
}

/// Four bonds' inputs of `elastic_stored`, one per lane, component by component.
#[derive(Default)]
struct Gathered {
    n: [F4; 3],
    l: F4,
    ui: [F4; 3],
    uj: [F4; 3],
    ei: [F4; 6],
    ej: [F4; 6],
}

/// The stored energy of an intact linear spring, `kinematics` (MB: multi-body shear, else
/// two-body) then `elastic_response(..).stored`, written out with the same operations in the
/// same order, one bond per lane (`hkn`, `hks`: 0.5 k_n, 0.5 k_s), so each lane's value is the
/// scalar one bit for bit.
#[inline(always)]
fn elastic_stored<const MB: bool>(g: &Gathered, hkn: F4, hks: F4) -> F4 {
    let (n, l, ui, uj, ei, ej) = (g.n, g.l, g.ui, g.uj, g.ei, g.ej);
    let du = [uj[0] - ui[0], uj[1] - ui[1], uj[2] - ui[2]];
    let un = du[0] * n[0] + du[1] * n[1] + du[2] * n[2];
    let us = if MB {
        let h = F4::splat(0.5);
        let eb = [
            h * (ei[0] + ej[0]),
            h * (ei[1] + ej[1]),
            h * (ei[2] + ej[2]),
            h * (ei[3] + ej[3]),
            h * (ei[4] + ej[4]),
            h * (ei[5] + ej[5]),
        ];
        let t = [
            eb[0] * n[0] + eb[5] * n[1] + eb[4] * n[2],
            eb[5] * n[0] + eb[1] * n[1] + eb[3] * n[2],
            eb[4] * n[0] + eb[3] * n[1] + eb[2] * n[2],
        ];
        let tn = t[0] * n[0] + t[1] * n[1] + t[2] * n[2];
        [
            l * (t[0] - tn * n[0]),
            l * (t[1] - tn * n[1]),
            l * (t[2] - tn * n[2]),
        ]
    } else {
        [du[0] - un * n[0], du[1] - un * n[1], du[2] - un * n[2]]
    };
    let us2 = us[0] * us[0] + us[1] * us[1] + us[2] * us[2];
    hkn * un * un + hks * us2
}

/// `chunked_sum2` with each chunk's sums from `f(first, end)` (which must add its bonds' two
/// quantities from 0.0 in order, as `chunked_sum2` does).
fn chunked_sum2_by<F: Fn(usize, usize) -> [f64; 2] + Sync>(n: usize, f: F) -> [f64; 2] {
    let nchunks = n.div_ceil(CHUNK);
    let parts: Vec<[f64; 2]> = (0..nchunks)
        .into_par_iter()
        .map(|c| f(c * CHUNK, ((c + 1) * CHUNK).min(n)))
        .collect();
    [
        parts.iter().map(|p| p[0]).sum(),
        parts.iter().map(|p| p[1]).sum(),
    ]
}

/// Deterministic parallel sum: fixed chunks summed in parallel, then in order.
pub(crate) fn chunked_sum<F: Fn(usize) -> f64 + Sync>(n: usize, f: F) -> f64 {
    let nchunks = n.div_ceil(CHUNK);
    let parts: Vec<f64> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let mut s = 0.0;
            for k in c * CHUNK..((c + 1) * CHUNK).min(n) {
                s += f(k);
            }
            s
        })
        .collect();
    parts.iter().sum()
}

/// `chunked_sum` of two quantities at once (the same chunks and order, so the same sums).
fn chunked_sum2<F: Fn(usize) -> [f64; 2] + Sync>(n: usize, f: F) -> [f64; 2] {
    let nchunks = n.div_ceil(CHUNK);
    let parts: Vec<[f64; 2]> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let mut s = [0.0; 2];
            for k in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let v = f(k);
                s[0] += v[0];
                s[1] += v[1];
            }
            s
        })
        .collect();
    [
        parts.iter().map(|p| p[0]).sum(),
        parts.iter().map(|p| p[1]).sum(),
    ]
}
