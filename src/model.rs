//! The simulation state of one lattice: displacements, velocities, boundary conditions and
//! the time step. The multi-body step and the static solve run the per-particle kernel of
//! `kernel` (strain, shear stress, force + integrate, with a sparse pass for the law bonds
//! between). The other shear models and `bond_forces` use the per-bond reference passes:
//!   1. per particle: least-squares strain (multi-body shear only);
//!   2. per bond: the bond force, written to the bond's own slot;
//!   3. per particle: gather the forces of its bonds in a fixed order, then integrate.
//! No pass writes to another element's slot, so results are bit-identical for any number of
//! threads, and no atomics are needed.

use crate::boundary::{Boundary, Prescribed, HELD_AT_ZERO};
use crate::error::{check_finite, check_positive, Error, Result};
use crate::fracture::{
    broken_response, crosses_rectangle, elastic_response, law_response, secant_ratio, start_record,
    stored_energy, BondRecord, Breakable, BrokenBond, DamagedShear, LawVariable,
};
use crate::integrator::{critical_dt, free_velocity, Damping, PaidPtr, Payback};
use crate::kernel::{self, Classify, Kernel};
use crate::lattice::Lattice;
use crate::law::CohesiveLaw;
use crate::material::{AlphaConvention, Material, MicroParams};
use crate::springs::{bond_force, kinematics, BondKinematics, ShearModel};
use crate::strain::{self, FitData, Sym3};
use rayon::prelude::*;
use std::sync::Arc;

/// Particles per chunk of a reduction: fixed, so sums do not depend on the thread count; the
/// kernel's, so that one chunk's forces fit the kernel's force buffer.
const CHUNK: usize = kernel::CHUNK;

/// A particle whose displacement grows by more than this fraction of the spacing in one step
/// marks the run unstable (a stable explicit run moves particles far less per step).
pub(crate) const UNSTABLE_STEP_FRACTION: f64 = 0.1;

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
    /// Where the external work went: kinetic + elastic + dissipated + damping (J). The audit
    /// compares its change with the change of `external_work`.
    pub fn held(&self) -> f64 {
        self.kinetic + self.elastic + self.dissipated + self.damping
    }
}

/// Result of a static solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveInfo {
    pub iterations: usize,
    /// Euclidean norm of the out-of-balance force on the free DOFs (N).
    pub residual: f64,
    /// The same relative to the norm of the internal forces at the solution.
    pub relative_residual: f64,
}

#[derive(Clone)]
pub struct Model {
    pub(crate) lat: Lattice,
    mat: Material,
    conv: AlphaConvention,
    micro: MicroParams,
    shear: ShearModel,
    pub(crate) u: Vec<[f64; 3]>,
    pub(crate) v: Vec<[f64; 3]>,
    pub(crate) v_prev: Vec<[f64; 3]>,
    f_ext: Vec<[f64; 3]>,
    /// No external force was ever set to anything but +0.0 (the step then skips reading them).
    f_ext_zero: bool,
    /// The integrator's flat loop when undamped and without external forces (`set_fast_paths`).
    fast_integration: bool,
    /// Particle strains: scratch of the strain fits (`strains_of`). A kernel step keeps its
    /// strains in the kernel and leaves this as it was; every reader refits first.
    pub(crate) eps: Vec<Sym3>,
    /// Per-bond weight in the strain fit (1 intact, 0 out).
    pub(crate) fit_w: Vec<f64>,
    /// Per-bond weight in the fit matrix B (0 for pre-crack cuts; follows fit_w under Refit).
    fit_b: Vec<f64>,
    /// Per-bond frozen relative displacement in the fit (Freeze, FreezeMidstep), oriented i -> j (m).
    fit_frozen: Vec<[f64; 3]>,
    fit_update: FitUpdate,
    fit_inv: Vec<Sym3>,
    fit_ok: Vec<bool>,
    bond_f: Vec<[f64; 3]>,
    scratch: Scratch,
    /// The multi-body step's per-particle kernel state (classification, M_p).
    kern: Kernel,
    reference_kernel: bool,
    /// 1 for a bond broken by the law or cut by a pre-crack.
    pub(crate) broken: Vec<u8>,
    /// The cohesive law of breakable bonds (None: every bond elastic).
    law: Option<CohesiveLaw>,
    law_var: LawVariable,
    fracture_on: bool,
    /// 1 for a bond that may break.
    breakable: Vec<u8>,
    /// Per-bond law records (allocated with the law; touched only for breakable bonds).
    recs: Vec<BondRecord>,
    /// Bonds broken by the law, in the order they broke.
    log: Vec<BrokenBond>,
    cut: usize,
    /// Dissipation banked when records were restarted (J).
    dissipated_banked: f64,
    /// Energy created by law bonds, step by step (J, see `energy_created`).
    energy_created: f64,
    fit_mode: FitWeight,
    damaged_shear: DamagedShear,
    /// Pay back the energy law bonds create by damping the particles that carry it
    /// (`set_energy_payback`).
    payback: bool,
    /// Per-particle energy still to pay back (J; empty unless `payback`).
    debt: Vec<f64>,
    /// Energy paid back so far (J, part of `work_damp`).
    energy_paid: f64,
    pub(crate) bc: Boundary,
    dt: f64,
    dt_crit: f64,
    time: f64,
    steps: u64,
    damping: Damping,
    work_ext: f64,
    work_damp: f64,
    threads: usize,
    pool: Arc<rayon::ThreadPool>,
}

fn make_pool(threads: usize) -> Result<Arc<rayon::ThreadPool>> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map(Arc::new)
        .map_err(|e| {
            Error::invalid(format!(
                "cannot build a thread pool of {threads} threads: {e}"
            ))
        })
}

impl Model {
    /// A model at rest, all DOFs free, time step 0.5 x critical, one thread.
    pub fn new(lat: Lattice, mat: Material, conv: AlphaConvention) -> Result<Self> {
        let micro = MicroParams::compute(&mat, &lat, conv)?;
        let n = lat.num_particles();
        let nb = lat.num_bonds();
        let dt_crit = critical_dt(&lat, micro.kn, micro.ks, micro.mass);
        let mut m = Model {
            mat,
            conv,
            micro,
            shear: ShearModel::MultiBody,
            u: vec![[0.0; 3]; n],
            v: vec![[0.0; 3]; n],
            v_prev: vec![[0.0; 3]; n],
            f_ext: vec![[0.0; 3]; n],
            f_ext_zero: true,
            fast_integration: true,
            eps: vec![[0.0; 6]; n],
            fit_w: vec![1.0; nb],
            fit_b: vec![1.0; nb],
            fit_frozen: Vec::new(),
            fit_update: FitUpdate::FreezeMidstep,
            fit_inv: vec![[0.0; 6]; n],
            fit_ok: vec![false; n],
            bond_f: vec![[0.0; 3]; nb],
            scratch: Scratch::default(),
            kern: Kernel::new(),
            reference_kernel: false,
            broken: vec![0; nb],
            law: None,
            law_var: LawVariable::Norm,
            fracture_on: false,
            breakable: vec![1; nb],
            recs: Vec::new(),
            log: Vec::new(),
            cut: 0,
            dissipated_banked: 0.0,
            energy_created: 0.0,
            fit_mode: FitWeight::Binary,
            damaged_shear: DamagedShear::SameRatio,
            payback: false,
            debt: Vec::new(),
            energy_paid: 0.0,
            bc: Boundary::new(n),
            dt: 0.5 * dt_crit,
            dt_crit,
            time: 0.0,
            steps: 0,
            damping: Damping::default(),
            work_ext: 0.0,
            work_damp: 0.0,
            threads: 1,
            pool: make_pool(1)?,
            lat,
        };
        m.refresh_fit();
        Ok(m)
    }

    // ---- configuration -------------------------------------------------------------------

    pub fn lattice(&self) -> &Lattice {
        &self.lat
    }
    pub fn material(&self) -> &Material {
        &self.mat
    }
    pub fn micro(&self) -> &MicroParams {
        &self.micro
    }
    pub fn alpha_convention(&self) -> AlphaConvention {
        self.conv
    }

    /// Change the material (recomputes k_n, k_s, mass and the critical step). If the current
    /// time step exceeds the new critical one it is lowered to 0.5 x critical. A cohesive law
    /// set before keeps its k_n: fracture steps return an InvalidState error until a law for
    /// the new k_n is set.
    pub fn set_material(&mut self, mat: Material, conv: AlphaConvention) -> Result<()> {
        let micro = MicroParams::compute(&mat, &self.lat, conv)?;
        self.mat = mat;
        self.conv = conv;
        self.micro = micro;
        self.dt_crit = critical_dt(&self.lat, micro.kn, micro.ks, micro.mass);
        if self.dt > self.dt_crit {
            self.dt = 0.5 * self.dt_crit;
        }
        Ok(())
    }

    /// Override the spring stiffnesses directly (N/m); the critical step follows. As with
    /// `set_material`, a law for the old k_n is refused by fracture steps until replaced.
    pub fn set_stiffness(&mut self, kn: f64, ks: f64) -> Result<()> {
        check_positive("k_n", kn)?;
        check_finite("k_s", ks)?;
        self.micro.kn = kn;
        self.micro.ks = ks;
        self.dt_crit = critical_dt(&self.lat, kn, ks, self.micro.mass);
        if self.dt > self.dt_crit {
            self.dt = 0.5 * self.dt_crit;
        }
        Ok(())
    }

    pub fn shear_model(&self) -> ShearModel {
        self.shear
    }
    pub fn set_shear_model(&mut self, s: ShearModel) {
        self.shear = s;
    }

    pub fn critical_dt(&self) -> f64 {
        self.dt_crit
    }
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Set the time step (s). Refused when not finite, not positive, or above the critical step.
    pub fn set_dt(&mut self, dt: f64) -> Result<()> {
        check_positive("time step", dt)?;
        if dt > self.dt_crit {
            return Err(Error::invalid(format!(
                "time step {dt:.4e} s exceeds the critical time step {:.4e} s of this lattice",
                self.dt_crit
            )));
        }
        self.dt = dt;
        Ok(())
    }

    pub fn set_damping(&mut self, d: Damping) -> Result<()> {
        d.validate()?;
        self.damping = d;
        Ok(())
    }
    pub fn damping(&self) -> Damping {
        self.damping
    }

    /// Threads of this model's own rayon pool (0 = one per core). Results do not depend on it.
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        let t = if threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            threads
        };
        if t > 1024 {
            return Err(Error::invalid(format!("thread count {t} is unreasonable")));
        }
        self.pool = make_pool(t)?;
        self.threads = t;
        Ok(())
    }
    pub fn threads(&self) -> usize {
        self.threads
    }

    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn steps_taken(&self) -> u64 {
        self.steps
    }
    pub fn num_particles(&self) -> usize {
        self.lat.num_particles()
    }
    pub fn num_bonds(&self) -> usize {
        self.lat.num_bonds()
    }

    fn check_particle(&self, p: usize) -> Result<()> {
        if p >= self.num_particles() {
            Err(Error::invalid(format!(
                "particle index {p} out of range (n = {})",
                self.num_particles()
            )))
        } else {
            Ok(())
        }
    }

    /// Prescribe (or free) one DOF of particle p. A `Value` also moves the particle there now.
    pub fn prescribe(&mut self, p: usize, axis: usize, what: Prescribed) -> Result<()> {
        self.check_particle(p)?;
        if axis > 2 {
            return Err(Error::invalid(format!(
                "axis must be 0, 1 or 2, got {axis}"
            )));
        }
        self.bc.set(p, axis, what, self.u[p][axis], self.time)?;
        match what {
            Prescribed::Value(x) => {
                self.u[p][axis] = x;
                self.v[p][axis] = 0.0;
                self.v_prev[p][axis] = 0.0;
            }
            Prescribed::Velocity(w) => {
                self.v[p][axis] = w;
                self.v_prev[p][axis] = w;
            }
            Prescribed::Free => {}
        }
        Ok(())
    }

    /// External force on particle p (N), held until changed.
    pub fn set_external_force(&mut self, p: usize, f: [f64; 3]) -> Result<()> {
        self.check_particle(p)?;
        for a in 0..3 {
            check_finite("external force", f[a])?;
        }
        self.f_ext[p] = f;
        self.f_ext_zero &= f.iter().all(|x| x.to_bits() == 0);
        Ok(())
    }

    /// Replace all displacements (m); prescribed DOFs keep their prescription.
    pub fn set_displacements(&mut self, u: &[[f64; 3]]) -> Result<()> {
        self.check_len(u.len())?;
        if u.iter().flatten().any(|x| !x.is_finite()) {
            return Err(Error::invalid("displacements must be finite"));
        }
        self.u.copy_from_slice(u);
        Ok(())
    }

    /// Replace all velocities (m/s), taken as the velocity at t - dt/2 and t + dt/2 alike.
    pub fn set_velocities(&mut self, v: &[[f64; 3]]) -> Result<()> {
        self.check_len(v.len())?;
        if v.iter().flatten().any(|x| !x.is_finite()) {
            return Err(Error::invalid("velocities must be finite"));
        }
        self.v.copy_from_slice(v);
        self.v_prev.copy_from_slice(v);
        Ok(())
    }

    fn check_len(&self, n: usize) -> Result<()> {
        if n != self.num_particles() {
            Err(Error::invalid(format!(
                "expected {} particles, got {n}",
                self.num_particles()
            )))
        } else {
            Ok(())
        }
    }

    pub fn displacements(&self) -> &[[f64; 3]] {
        &self.u
    }
    /// Velocities at t - dt/2 (the leapfrog half step).
    pub fn velocities(&self) -> &[[f64; 3]] {
        &self.v
    }
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.lat.pos
    }

    /// Particle strains [xx, yy, zz, yz, xz, xy] of the current displacements.
    pub fn strains(&mut self) -> &[Sym3] {
        self.update_strain_of_u();
        &self.eps
    }

    // ---- kernels -------------------------------------------------------------------------

    /// Recompute the strain-fit inverses after fit weights changed.
    pub(crate) fn refresh_fit(&mut self) {
        let (lat, w, inv, ok) = (&self.lat, &self.fit_b, &mut self.fit_inv, &mut self.fit_ok);
        self.pool.install(|| strain::fit_inverses(lat, w, inv, ok));
        self.kern.dirty = true;
    }

    /// Fill `eps` with the particle strains of displacements `u` (nothing for two-body shear).
    fn strains_of(&mut self, u: &[[f64; 3]]) {
        let Model {
            lat,
            fit_w,
            fit_frozen,
            fit_inv,
            fit_ok,
            eps,
            shear,
            pool,
            ..
        } = self;
        let fit = FitData {
            weight: fit_w,
            frozen: fit_frozen,
        };
        pool.install(|| fit_strains(lat, *shear, fit, fit_inv, fit_ok, u, eps));
    }

    fn update_strain_of_u(&mut self) {
        let (lat, inv, ok, u, eps) = (
            &self.lat,
            &self.fit_inv,
            &self.fit_ok,
            &self.u,
            &mut self.eps,
        );
        let fit = FitData {
            weight: &self.fit_w,
            frozen: &self.fit_frozen,
        };
        self.pool
            .install(|| strain::particle_strains(lat, fit, inv, ok, u, eps));
    }

    /// Internal force on every particle for displacements `u` (linear elastic springs).
    /// Uses `eps` and `bond_f` as scratch.
    fn internal_forces_of(&mut self, u: &[[f64; 3]], out: &mut [[f64; 3]]) {
        if self.uses_kernel() {
            // The linear operator through the per-particle kernel: no law, broken bonds open.
            self.ensure_kernel(false);
            let Model {
                lat,
                fit_w,
                fit_frozen,
                fit_inv,
                fit_ok,
                bond_f,
                micro,
                pool,
                kern,
                broken,
                ..
            } = self;
            let (kn, ks) = (micro.kn, micro.ks);
            let fit = FitData {
                weight: fit_w,
                frozen: fit_frozen,
            };
            let bonds = kernel::Bonds {
                broken,
                fit,
                law_breakable: None,
                law_out: bond_f,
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
        let Model {
            lat,
            fit_w,
            fit_frozen,
            fit_inv,
            fit_ok,
            eps,
            bond_f,
            micro,
            shear,
            pool,
            scratch,
            broken,
            ..
        } = self;
        let (kn, ks, shear) = (micro.kn, micro.ks, *shear);
        pool.install(|| {
            fit_strains(
                lat,
                shear,
                FitData {
                    weight: fit_w,
                    frozen: fit_frozen,
                },
                fit_inv,
                fit_ok,
                u,
                eps,
            );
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

    /// Advance `n` steps. Returns Err(Numerical) and stops, with the state finite, as soon as a
    /// particle moves more than `UNSTABLE_STEP_FRACTION` of the spacing in a step or any value
    /// turns non-finite. The displacements, velocities, time and step count of the offending
    /// step are not applied; its law records, breaks and work counters are (for inspection: a
    /// run should stop there).
    pub fn step(&mut self, n: u64) -> Result<()> {
        if self.fracture_on {
            self.check_law_stiffness()?;
        }
        for _ in 0..n {
            self.step_once()?;
        }
        Ok(())
    }

    /// Use the per-bond reference passes (bond forces, then a gather) instead of the
    /// per-particle kernel for the multi-body step: slower, kept to check the kernel against.
    #[doc(hidden)]
    pub fn set_reference_kernel(&mut self, on: bool) {
        self.reference_kernel = on;
    }

    /// The step's fast paths on or off: the kernel's lane groups of four particles, their AVX2
    /// build (where the CPU has it), and the integrator's flat loop over a chunk's DOFs (when
    /// undamped and no external force was set). Each computes exactly what the plain path
    /// does; the tests
    /// check the results are the same bit for bit.
    #[doc(hidden)]
    pub fn set_fast_paths(&mut self, lanes: bool, avx2: bool, integration: bool) {
        self.kern.set_simd(lanes, avx2);
        self.fast_integration = integration;
    }

    fn uses_kernel(&self) -> bool {
        self.shear == ShearModel::MultiBody && !self.reference_kernel
    }

    /// Rebuild the kernel's classification when the bonds changed or the law's activity differs
    /// from what it was built for.
    fn ensure_kernel(&mut self, law_on: bool) {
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
                fit_inv: &self.fit_inv,
            };
            self.kern.rebuild(&self.lat, &c);
        }
    }

    fn step_once(&mut self) -> Result<()> {
        let use_kernel = self.uses_kernel();
        if use_kernel {
            self.ensure_kernel(self.law.is_some() && self.fracture_on);
        }
        let Model {
            lat,
            fit_w,
            fit_frozen,
            fit_inv,
            fit_ok,
            eps,
            bond_f,
            micro,
            shear,
            pool,
            u,
            v,
            v_prev,
            f_ext,
            f_ext_zero,
            fast_integration,
            bc,
            dt,
            time,
            damping,
            scratch,
            kern,
            broken,
            law,
            law_var,
            fracture_on,
            breakable,
            recs,
            fit_mode,
            damaged_shear,
            payback,
            debt,
            ..
        } = self;
        let (kn, ks, shear, mass, dt, t) = (micro.kn, micro.ks, *shear, micro.mass, *dt, *time);
        let limit = UNSTABLE_STEP_FRACTION * lat.spacing;
        let damping = *damping;
        let active_law = if *fracture_on { law.as_ref() } else { None };
        let fit = FitData {
            weight: fit_w,
            frozen: fit_frozen,
        };
        let mut newly_broken = Vec::new();
        let mut created = 0.0;
        scratch.u_new.resize(u.len(), [0.0; 3]);
        let payback = *payback && active_law.is_some();
        if payback {
            scratch.paid.resize(u.len(), 0.0);
        }
        let paid_ptr = PaidPtr(scratch.paid.as_mut_ptr());
        let partial: Vec<(f64, f64, f64, bool)> = pool.install(|| {
            let mut integ = Integrate {
                bc,
                f_ext,
                f_ext_zero: *f_ext_zero,
                fast: *fast_integration,
                avx2: kern.avx2(),
                mass,
                dt,
                t,
                limit,
                damping,
                payback: None,
            };
            // The change of each bond's net creation is a debt (or a credit) of its two
            // particles, half each (bond order: the same bits for any thread count).
            let mut owe = |owed_by: &[(u32, f64)]| {
                if payback {
                    for &(b, c) in owed_by {
                        debt[lat.bond_i[b as usize] as usize] += 0.5 * c;
                        debt[lat.bond_j[b as usize] as usize] += 0.5 * c;
                    }
                }
            };
            if use_kernel {
                // The per-particle kernel (see `kernel`).
                kernel::strains(kern, lat, fit, fit_inv, fit_ok, u);
                if let Some(l) = active_law {
                    let lp = kernel::LawPass {
                        law: l,
                        var: *law_var,
                        shear_damage: *damaged_shear,
                        fit_mode: *fit_mode,
                        dt,
                    };
                    let out =
                        kernel::law_pass(kern, lat, &lp, kn, ks, u, broken, fit_w, recs, bond_f);
                    for &b in &out.damaged_now {
                        kern.mark_generic(lat.bond_i[b as usize] as usize);
                        kern.mark_generic(lat.bond_j[b as usize] as usize);
                    }
                    newly_broken = out.events;
                    created = out.created;
                    owe(&out.owed_by);
                }
                let bonds = kernel::Bonds {
                    broken,
                    fit,
                    law_breakable: active_law.map(|_| &breakable[..]),
                    law_out: bond_f,
                    contact: true,
                };
                kernel::stress(kern, lat, &bonds, ks, fit_inv);
                let kern = &*kern;
                if payback {
                    integ.payback = Some(Payback {
                        lat,
                        debt,
                        paid: paid_ptr,
                    });
                }
                integ.run(u, &mut scratch.u_new, v, v_prev, |first, len, out| {
                    kernel::force_chunk(kern, lat, &bonds, kn, u, first, len, out)
                })
            } else {
                let mode = PassMode::Dynamic {
                    law: active_law.map(|l| LawCtx {
                        law: l,
                        var: *law_var,
                        breakable,
                        recs: RecPtr(recs.as_mut_ptr()),
                        dt,
                        fit: *fit_mode,
                        shear_damage: *damaged_shear,
                    }),
                };
                fit_strains(lat, shear, fit, fit_inv, fit_ok, u, eps);
                let owed_by;
                (newly_broken, created, owed_by) = bond_pass(
                    lat, shear, kn, ks, u, eps, fit_w, fit_inv, broken, &mode, scratch, bond_f,
                );
                owe(&owed_by);
                let bond_f = &*bond_f;
                if payback {
                    integ.payback = Some(Payback {
                        lat,
                        debt,
                        paid: paid_ptr,
                    });
                }
                integ.run(u, &mut scratch.u_new, v, v_prev, |first, len, out| {
                    for i in 0..len {
                        out[i] = gather(lat, bond_f, first + i);
                    }
                })
            }
        });
        let mut bad = false;
        let mut paid = 0.0;
        for (we, wd, wp, b) in partial {
            self.work_ext += we;
            self.work_damp += wd;
            paid += wp;
            bad |= b;
        }
        if payback && !bad {
            // (A rolled-back step pays nothing: its velocities are not kept.)
            self.work_damp += paid;
            self.energy_paid += paid;
            let paid = &self.scratch.paid;
            self.debt
                .par_iter_mut()
                .zip(paid.par_iter())
                .with_min_len(4096)
                .for_each(|(d, p)| *d -= *p);
        }
        if !bad {
            std::mem::swap(&mut self.u, &mut self.scratch.u_new);
            // v_prev holds the new velocities: swapped in, the old ones become v_prev.
            std::mem::swap(&mut self.v, &mut self.v_prev);
        }
        self.energy_created += created;
        // Bonds that broke at t_n leave the strain fit from the next step on.
        if !newly_broken.is_empty() {
            if self.fit_update == FitUpdate::FreezeMidstep && !bad {
                // The weight dropped in the step from t_n to t_n+1: freeze the mean of the
                // relative displacements at the two levels (u is now at t_n+1), see
                // `FitUpdate::FreezeMidstep`.
                for ev in newly_broken.iter_mut() {
                    let b = ev.bond as usize;
                    let (i, j) = (self.lat.bond_i[b] as usize, self.lat.bond_j[b] as usize);
                    for a in 0..3 {
                        ev.du[a] = 0.5 * (ev.du[a] + (self.u[j][a] - self.u[i][a]));
                    }
                }
            }
            self.record_breaks(&newly_broken, t);
        }
        self.time += self.dt;
        self.steps += 1;
        if bad {
            // Roll back to the last finite state so the caller never sees NaN: u and v were
            // not replaced; v_prev, which received the new velocities, returns to the old ones
            // (both hold the start-of-step v, as they always did after a failed step).
            self.v_prev.copy_from_slice(&self.v);
            self.time -= self.dt;
            self.steps -= 1;
            return Err(Error::numerical(format!(
                "instability detected at step {} (t = {:.6e} s): a particle moved more than {} spacing in one step \
                 (kinetic-energy runaway); the last stable state is kept",
                self.steps + 1,
                self.time,
                UNSTABLE_STEP_FRACTION
            )));
        }
        Ok(())
    }

    /// Energies at the last integer time level (see `Energies`).
    pub fn energies(&mut self) -> Energies {
        let dt = self.dt;
        let un = self.u_integer_level();
        let (elastic, dissipated) = self.bond_energies_of(&un);
        let m = self.micro.mass;
        let kinetic = chunked_sum(self.u.len(), |p| {
            let (a, b) = (self.v_prev[p], self.v[p]);
            0.5 * m * (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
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
        self.u
            .par_iter()
            .zip(self.v.par_iter())
            .map(|(u, v)| [u[0] - dt * v[0], u[1] - dt * v[1], u[2] - dt * v[2]])
            .collect()
    }

    /// Elastic energy of the springs at the current displacements (J).
    pub fn elastic_energy(&mut self) -> f64 {
        let u = self.u.clone();
        self.bond_energies_of(&u).0
    }

    /// (stored, dissipated) energy of all bonds at displacements `u` with the current records.
    fn bond_energies_of(&mut self, u: &[[f64; 3]]) -> (f64, f64) {
        self.strains_of(u);
        let banked = self.dissipated_banked;
        let e = BondEnergy::of(self, u);
        self.pool.install(|| {
            let [stored, dissipated] = chunked_sum2(e.lat.num_bonds(), |b| {
                let (s, d) = e.at(b);
                [s, d]
            });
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
        self.pool.install(|| {
            (0..e.lat.num_bonds())
                .into_par_iter()
                .map(|b| {
                    let (s, d) = e.at(b);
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
    /// its fracture work. Steps that were rolled back as unstable still count.
    pub fn energy_created(&self) -> f64 {
        self.energy_created
    }

    /// Stored energy of the bonds whose reference midpoint lies at x > `x` (J), at the current
    /// displacements.
    pub fn bond_energy_beyond_x(&mut self, x: f64) -> f64 {
        let u = self.u.clone();
        self.strains_of(&u);
        let Model {
            lat,
            eps,
            micro,
            shear,
            pool,
            broken,
            ..
        } = self;
        let (kn, ks, shear) = (micro.kn, micro.ks, *shear);
        pool.install(|| {
            chunked_sum(lat.num_bonds(), |b| {
                let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                if 0.5 * (lat.pos[i][0] + lat.pos[j][0]) <= x || broken[b] != 0 {
                    return 0.0;
                }
                elastic_response(kn, ks, &bond_kin(lat, shear, &u, eps, b)).stored
            })
        })
    }

    /// Heap bytes held by the model's arrays (lattice, state, records, scratch).
    pub fn memory_bytes(&self) -> usize {
        fn v<T>(x: &Vec<T>) -> usize {
            x.capacity() * std::mem::size_of::<T>()
        }
        let l = &self.lat;
        v(&l.pos)
            + v(&l.bond_i)
            + v(&l.bond_j)
            + v(&l.bond_n)
            + v(&l.bond_len)
            + v(&l.adj_start)
            + v(&l.adj_bond)
            + v(&l.adj_other)
            + v(&l.adj_sign)
            + v(&l.bond_dir)
            + v(&self.u)
            + v(&self.v)
            + v(&self.v_prev)
            + v(&self.f_ext)
            + v(&self.eps)
            + v(&self.fit_w)
            + v(&self.fit_b)
            + v(&self.fit_frozen)
            + v(&self.fit_inv)
            + v(&self.fit_ok)
            + v(&self.bond_f)
            + v(&self.scratch.q)
            + v(&self.scratch.m)
            + v(&self.scratch.u_new)
            + v(&self.broken)
            + v(&self.breakable)
            + v(&self.recs)
            + v(&self.log)
            + self.kern.bytes()
            + self.bc.kind.capacity()
            + 8 * (self.bc.u0.capacity() + self.bc.vel.capacity() + self.bc.t0.capacity())
    }

    // ---- fracture --------------------------------------------------------------------------

    /// Set the cohesive law followed by breakable bonds. Its k_n must equal the model's (build it
    /// with [`Model::law_from_material`]). Fracture stays as switched (off until `set_fracture`).
    pub fn set_law(&mut self, law: CohesiveLaw) -> Result<()> {
        law_stiffness_matches(&law, self.micro.kn).map_err(Error::invalid)?;
        if self.recs.is_empty() {
            self.recs = vec![BondRecord::default(); self.num_bonds()];
        }
        self.law = Some(law);
        self.kern.dirty = true;
        if self.fracture_on {
            self.start_records();
        }
        Ok(())
    }

    /// The law's k_n must still be the lattice's: `set_material` and `set_stiffness` change
    /// k_n but cannot rescale a law's thresholds, so a fracture step after them needs a new law.
    fn check_law_stiffness(&self) -> Result<()> {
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
    }
    pub fn damaged_shear(&self) -> DamagedShear {
        self.damaged_shear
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
    /// (README, "Paying back the energy the bonds create").
    pub fn set_energy_payback(&mut self, on: bool) {
        self.payback = on;
        if on && self.debt.len() != self.lat.num_particles() {
            self.debt = vec![0.0; self.lat.num_particles()];
        }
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

    pub fn set_law_variable(&mut self, v: LawVariable) {
        self.law_var = v;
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
            eps,
            micro,
            shear,
            pool,
            broken,
            law_var,
            breakable,
            recs,
            ..
        } = self;
        let (kn, ks, shear, var) = (micro.kn, micro.ks, *shear, *law_var);
        pool.install(|| {
            recs.par_iter_mut()
                .enumerate()
                .with_min_len(2048)
                .for_each(|(b, r)| {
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
                return Err(Error::invalid(
                    "breakable plane: axis must be 0, 1 or 2 and the value finite",
                ));
            }
            Breakable::InsideBox { lo, hi }
                if lo.iter().chain(hi.iter()).any(|x| !x.is_finite()) =>
            {
                return Err(Error::invalid("breakable box: coordinates must be finite"));
            }
            _ => {}
        }
        for b in 0..self.num_bonds() {
            self.breakable[b] = which.admits(&self.lat, b) as u8;
        }
        self.kern.dirty = true;
        if self.fracture_on {
            self.start_records();
        }
        Ok(())
    }

    /// Per-bond breakable flags (1 may break).
    pub fn breakable_mask(&self) -> &[u8] {
        &self.breakable
    }

    /// Cut every bond crossing the rectangle in the plane x[axis] = value spanning [lo, hi] in
    /// the two other axes (a pre-crack). Cut bonds are broken from the start: they leave the
    /// strain fit and keep only compression contact. They are not in the broken-bond log.
    /// Returns the number of bonds cut.
    pub fn cut_rectangle(
        &mut self,
        axis: usize,
        value: f64,
        lo: [f64; 3],
        hi: [f64; 3],
    ) -> Result<usize> {
        check_rectangle(axis, value, &lo, &hi)?;
        let mut touched = Vec::new();
        let mut count = 0;
        for b in 0..self.num_bonds() {
            if self.broken[b] != 0 {
                continue;
            }
            let (i, j) = (self.lat.bond_i[b] as usize, self.lat.bond_j[b] as usize);
            if crosses_rectangle(&self.lat.pos[i], &self.lat.pos[j], axis, value, &lo, &hi) {
                self.broken[b] = 1;
                self.fit_w[b] = 0.0;
                self.fit_b[b] = 0.0;
                if !self.recs.is_empty() {
                    self.recs[b].state.broken = 1;
                }
                touched.push(i);
                touched.push(j);
                count += 1;
            }
        }
        self.cut += count;
        self.kern.dirty = true;
        self.refit_particles(&mut touched);
        Ok(count)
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
        check_rectangle(axis, value, &lo, &hi)?;
        let u = self.u.clone();
        self.strains_of(&u);
        let e = BondEnergy::of(self, &u);
        let mut events = Vec::new();
        let (mut removed, mut banked) = (0.0, 0.0);
        for b in 0..self.num_bonds() {
            if self.broken[b] != 0 {
                continue;
            }
            let (i, j) = (self.lat.bond_i[b] as usize, self.lat.bond_j[b] as usize);
            if !crosses_rectangle(&self.lat.pos[i], &self.lat.pos[j], axis, value, &lo, &hi) {
                continue;
            }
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
        self.record_breaks(&events, self.time);
        for ev in &events {
            let b = ev.bond as usize;
            self.broken[b] = 1;
            if !self.recs.is_empty() {
                self.recs[b].state.broken = 1;
            }
        }
        self.dissipated_banked += banked;
        self.cut += events.len();
        self.kern.dirty = true;
        Ok((events.len(), removed))
    }

    fn record_breaks(&mut self, events: &[FitEvent], t: f64) {
        let mut touched = Vec::with_capacity(2 * events.len());
        for ev in events {
            let b = ev.bond as usize;
            let (i, j) = (self.lat.bond_i[b] as usize, self.lat.bond_j[b] as usize);
            let lost = self.fit_w[b] - ev.weight;
            self.fit_w[b] = ev.weight;
            self.kern.mark_generic(i);
            self.kern.mark_generic(j);
            touched.push(i);
            touched.push(j);
            match self.fit_update {
                FitUpdate::Refit => {
                    self.fit_b[b] = ev.weight;
                }
                FitUpdate::Freeze | FitUpdate::FreezeMidstep => {
                    if self.fit_frozen.is_empty() {
                        self.fit_frozen = vec![[0.0; 3]; self.lat.num_bonds()];
                    }
                    let fz = &mut self.fit_frozen[b];
                    for a in 0..3 {
                        fz[a] += lost * ev.du[a];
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
    fn refit_particles(&mut self, ps: &mut Vec<usize>) {
        ps.sort_unstable();
        ps.dedup();
        for &p in ps.iter() {
            let (inv, ok) = strain::fit_inverse_at(&self.lat, &self.fit_b, p);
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
    /// Per-bond law records (empty until a law is set), in bond order.
    pub fn bond_records(&self) -> &[BondRecord] {
        &self.recs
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

    // ---- static preload -------------------------------------------------------------------

    /// Static equilibrium of the linear lattice under the current prescriptions and external
    /// forces: preconditioned conjugate gradients (Jacobi), matrix-free, on the free DOFs, from the
    /// current displacements as the initial guess, until |residual| <= tol x (|internal force| +
    /// |external force|). Broken bonds count as open (no contact). Velocities are set to the
    /// prescribed ones (zero elsewhere). Err(Numerical) when it does not converge in `max_iter`.
    /// The conjugate-gradient method needs a symmetric stiffness: the default energy-consistent
    /// multi-body and the two-body springs have one; the literal multi-body form does not, and is
    /// refused.
    pub fn static_solve(&mut self, tol: f64, max_iter: usize) -> Result<SolveInfo> {
        check_positive("tolerance", tol)?;
        if self.shear == ShearModel::MultiBodyLiteral {
            return Err(Error::state(
                "static solve needs a symmetric stiffness; the literal multi-body spring has none (use MultiBody)",
            ));
        }
        let n = self.num_particles();
        let t = self.time;
        for k in 0..3 * n {
            if self.bc.is_prescribed(k) {
                self.u[k / 3][k % 3] = self.bc.value_at(k, t);
            }
        }
        let free: Vec<[f64; 3]> = (0..n)
            .map(|p| {
                [0, 1, 2].map(|a| {
                    if self.bc.is_prescribed(3 * p + a) {
                        0.0
                    } else {
                        1.0
                    }
                })
            })
            .collect();
        // Jacobi preconditioner from the normal springs (always positive).
        let mut diag = vec![[0.0f64; 3]; n];
        let kn = self.micro.kn;
        for b in 0..self.num_bonds() {
            if self.broken[b] != 0 {
                continue;
            }
            let nrm = self.lat.bond_n[b];
            for a in 0..3 {
                let d = kn * nrm[a] * nrm[a];
                diag[self.lat.bond_i[b] as usize][a] += d;
                diag[self.lat.bond_j[b] as usize][a] += d;
            }
        }
        let minv: Vec<[f64; 3]> = diag
            .iter()
            .zip(&free)
            .map(|(d, f)| [0, 1, 2].map(|a| if d[a] > 0.0 { f[a] / d[a] } else { 0.0 }))
            .collect();
        let dot = |a: &[[f64; 3]], b: &[[f64; 3]]| {
            chunked_sum(a.len(), |k| {
                a[k][0] * b[k][0] + a[k][1] * b[k][1] + a[k][2] * b[k][2]
            })
        };
        let fext_norm = dot(&self.f_ext, &self.f_ext).sqrt();
        let mut x = self.u.clone();
        let mut fbuf = vec![[0.0; 3]; n];
        let mut r = vec![[0.0; 3]; n];
        // r = (F_int(x) + f_ext) on free DOFs; returns the force scale |F_int| + |f_ext|.
        let residual = |m: &mut Model,
                        x: &[[f64; 3]],
                        fbuf: &mut Vec<[f64; 3]>,
                        r: &mut Vec<[f64; 3]>|
         -> f64 {
            m.internal_forces_of(x, fbuf);
            for p in 0..n {
                for a in 0..3 {
                    r[p][a] = (fbuf[p][a] + m.f_ext[p][a]) * free[p][a];
                }
            }
            dot(fbuf, fbuf).sqrt() + fext_norm
        };
        let mut fscale = residual(self, &x, &mut fbuf, &mut r).max(1e-300);
        let precond = |r: &[[f64; 3]], z: &mut Vec<[f64; 3]>| {
            for p in 0..n {
                for a in 0..3 {
                    z[p][a] = r[p][a] * minv[p][a];
                }
            }
        };
        let mut z = vec![[0.0; 3]; n];
        precond(&r, &mut z);
        let mut pdir = z.clone();
        let mut rz = dot(&r, &z);
        let mut kp = vec![[0.0; 3]; n];
        let mut iters = 0;
        let mut res = dot(&r, &r).sqrt();
        while res > tol * fscale {
            if iters >= max_iter {
                return Err(Error::numerical(format!(
                    "static solve did not converge in {max_iter} iterations (relative residual {:.3e} > {tol:.1e})",
                    res / fscale
                )));
            }
            self.internal_forces_of(&pdir, &mut kp);
            // K p = -F_int(p) on free DOFs.
            for p in 0..n {
                for a in 0..3 {
                    kp[p][a] = -kp[p][a] * free[p][a];
                }
            }
            let pkp = dot(&pdir, &kp);
            if !(pkp > 0.0) {
                return Err(Error::numerical(format!(
                    "static solve: the stiffness is not positive definite on the free DOFs (p.Kp = {pkp:.3e}); \
                     is the model constrained against rigid motion?"
                )));
            }
            let alpha = rz / pkp;
            for p in 0..n {
                for a in 0..3 {
                    x[p][a] += alpha * pdir[p][a];
                    r[p][a] -= alpha * kp[p][a];
                }
            }
            precond(&r, &mut z);
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            for p in 0..n {
                for a in 0..3 {
                    pdir[p][a] = z[p][a] + beta * pdir[p][a];
                }
            }
            iters += 1;
            res = dot(&r, &r).sqrt();
            if iters % 200 == 0 || res <= tol * fscale {
                // The true residual guards against drift of the recursive one.
                fscale = residual(self, &x, &mut fbuf, &mut r).max(1e-300);
                res = dot(&r, &r).sqrt();
                precond(&r, &mut z);
                rz = dot(&r, &z);
            }
        }
        self.u = x;
        for p in 0..n {
            for a in 0..3 {
                let dof = 3 * p + a;
                let vel = if self.bc.is_prescribed(dof) {
                    self.bc.vel[dof]
                } else {
                    0.0
                };
                self.v[p][a] = vel;
                self.v_prev[p][a] = vel;
            }
        }
        Ok(SolveInfo {
            iterations: iters,
            residual: res,
            relative_residual: res / fscale,
        })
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

/// The central-difference update of one step (prescribed DOFs follow their path, free DOFs
/// their force), with the work of supports, external forces and damping.
struct Integrate<'a> {
    bc: &'a Boundary,
    f_ext: &'a [[f64; 3]],
    /// Every entry of `f_ext` is +0.0.
    f_ext_zero: bool,
    /// Take the flat loop when undamped and without external forces.
    fast: bool,
    /// Its AVX2 build (where the CPU has it; the same arithmetic).
    avx2: bool,
    mass: f64,
    dt: f64,
    t: f64,
    limit: f64,
    damping: Damping,
    /// The energy payback's debts (`Model::set_energy_payback`).
    payback: Option<Payback<'a>>,
}

impl Integrate<'_> {
    /// One step from displacements `u` into `u_new` (so every force reads the old
    /// neighbours) and from velocities `v` into `v_new` (the caller swaps both in, so the old
    /// v becomes v_prev without a copy);
    /// `force(first, len, out)` writes the internal forces of particles first..first + len
    /// (one chunk), component-major, into `out`. Returns per chunk (external work, damping
    /// work, unstable).
    fn run<F>(
        &self,
        u: &[[f64; 3]],
        u_new: &mut [[f64; 3]],
        v: &[[f64; 3]],
        v_new: &mut [[f64; 3]],
        force: F,
    ) -> Vec<(f64, f64, f64, bool)>
    where
        F: Fn(usize, usize, &mut kernel::ForceBuf) + Sync,
    {
        let pb = self.payback.as_ref();
        let (bc, f_ext, f_ext_zero, fast, mass, dt, t, limit, damping) = (
            self.bc,
            self.f_ext,
            self.f_ext_zero,
            self.fast,
            self.mass,
            self.dt,
            self.t,
            self.limit,
            &self.damping,
        );
        let damped = damping.local > 0.0 || damping.mass_proportional > 0.0;
        u_new
            .par_chunks_mut(CHUNK)
            .zip(v.par_chunks(CHUNK))
            .zip(v_new.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((unc, vc), vnc))| {
                let mut w_ext = 0.0;
                let mut w_damp = 0.0;
                let mut w_pay = 0.0;
                let mut bad = false;
                // The chunk's internal forces first (on the stack: no allocation in a step).
                let mut fc = [[0.0f64; 3]; CHUNK];
                force(c * CHUNK, unc.len(), &mut fc);
                let first = 3 * c * CHUNK;
                let n3 = 3 * unc.len();
                let inv_mass = 1.0 / mass;
                let owing = pb.is_some_and(|pb| {
                    pb.debt[c * CHUNK..c * CHUNK + unc.len()]
                        .iter()
                        .any(|&d| d > 0.0)
                });
                if fast && !damped && f_ext_zero && !owing {
                    // Undamped, every f_ext +0.0: the arithmetic of the general loop below,
                    // flat over the chunk's DOFs so that it vectorises (`FlatChunk`).
                    let x = FlatChunk {
                        bc,
                        first,
                        u: &u[c * CHUNK..c * CHUNK + unc.len()].as_flattened()[..n3],
                        fc: &fc.as_flattened()[..n3],
                        vc: &vc.as_flattened()[..n3],
                        t,
                        dt,
                        mass,
                        inv_mass,
                        limit,
                    };
                    let (vnc, unc) = (
                        &mut vnc.as_flattened_mut()[..n3],
                        &mut unc.as_flattened_mut()[..n3],
                    );
                    (w_ext, bad) = x.run(self.avx2, vnc, unc);
                    if let Some(pb) = pb {
                        // (unc is the flattened chunk here: n3 / 3 particles.)
                        for p in c * CHUNK..c * CHUNK + n3 / 3 {
                            // SAFETY: p lies in this chunk, which no other iteration writes.
                            unsafe { *pb.paid.0.add(p) = 0.0 };
                        }
                    }
                    return (w_ext, w_damp, w_pay, bad);
                }
                for k in 0..unc.len() {
                    let p = c * CHUNK + k;
                    let fi = fc[k];
                    let fe = f_ext[p];
                    let up = &u[p];
                    let fp = match pb {
                        Some(pb) if owing => pb.force(p, v, mass, dt),
                        _ => [0.0; 3],
                    };
                    let mut paid = 0.0;
                    for a in 0..3 {
                        let dof = 3 * p + a;
                        let v_old = vc[k][a];
                        let (u_new, v_new) = if bc.is_prescribed(dof) {
                            let un = bc.value_at(dof, t + dt);
                            let vn = (un - up[a]) / dt;
                            // Reaction of the support: what keeps this DOF on its path.
                            let reaction = mass * (vn - v_old) / dt - fi[a];
                            w_ext += reaction * 0.5 * dt * (vn + v_old);
                            (un, vn)
                        } else {
                            let ftot = fi[a] + fe[a];
                            let vn = free_velocity(v_old, ftot + fp[a], 1.0 / mass, dt, damping);
                            let vmid = 0.5 * (vn + v_old);
                            w_ext += fe[a] * dt * vmid;
                            if damped {
                                w_damp += (ftot + fp[a] - mass * (vn - v_old) / dt) * dt * vmid;
                            }
                            // The payback force's work removed (J).
                            paid -= fp[a] * dt * vmid;
                            (up[a] + dt * vn, vn)
                        };
                        if !(u_new.is_finite() && v_new.is_finite())
                            || (u_new - up[a]).abs() > limit
                        {
                            bad = true;
                        }
                        vnc[k][a] = v_new;
                        unc[k][a] = u_new;
                    }
                    if let Some(pb) = pb {
                        // SAFETY: p lies in this chunk, which no other iteration writes.
                        unsafe { *pb.paid.0.add(p) = paid };
                        w_pay += paid;
                    }
                }
                (w_ext, w_damp, w_pay, bad)
            })
            .collect()
    }
}

/// One chunk of the integrator's flat loop (undamped, every f_ext +0.0): the arithmetic of
/// `Integrate::run`'s general loop over the chunk's DOFs `first..first + u.len()`.
struct FlatChunk<'a> {
    bc: &'a Boundary,
    first: usize,
    u: &'a [f64],
    fc: &'a [f64],
    vc: &'a [f64],
    t: f64,
    dt: f64,
    mass: f64,
    inv_mass: f64,
    limit: f64,
}

impl FlatChunk<'_> {
    /// New velocities and displacements into `vnc`, `unc`; returns (external work, unstable).
    fn run(&self, avx2: bool, vnc: &mut [f64], unc: &mut [f64]) -> (f64, bool) {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2 (`Kernel::avx2`).
            return unsafe { self.run_avx2(vnc, unc) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = avx2;
        self.run_in(vnc, unc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, vnc: &mut [f64], unc: &mut [f64]) -> (f64, bool) {
        self.run_in(vnc, unc)
    }

    /// f + 0.0 is what f + f_ext was. Every DOF first as free, then the prescribed ones
    /// overwritten; the work of f_ext on free DOFs is +-0 (it cannot change the sum, which is
    /// never -0) unless a velocity turned non-finite, and then the step is unstable and the
    /// chunk's work is summed again term by term, as the general loop does.
    #[inline(always)]
    fn run_in(&self, vnc: &mut [f64], unc: &mut [f64]) -> (f64, bool) {
        let (bc, first, u, fc, vc) = (self.bc, self.first, self.u, self.fc, self.vc);
        let (t, dt, mass, inv_mass, limit) =
            (self.t, self.dt, self.mass, self.inv_mass, self.limit);
        let n3 = u.len();
        assert!(fc.len() == n3 && vc.len() == n3 && vnc.len() == n3 && unc.len() == n3);
        let kind = &bc.kind[first..first + n3];
        let mut w_ext = 0.0;
        for i in 0..n3 {
            let vn = vc[i] + dt * (fc[i] + 0.0) * inv_mass;
            vnc[i] = vn;
            unc[i] = u[i] + dt * vn;
        }
        let mut far = 0u32;
        if kind.iter().any(|&k| k != 0) {
            for i in 0..n3 {
                if kind[i] == HELD_AT_ZERO && u[i] == 0.0 && vc[i] == 0.0 && fc[i].is_finite() {
                    // Held at +0.0 and at rest: the general branch gives v = (+0 - u) / dt =
                    // +0 and u = +0, and adds the reaction's work -f x +0 = +-0, which leaves
                    // w_ext as it is (a sum begun at +0.0 is never -0.0). The same without
                    // reading the DOF's u0, vel, t0 or dividing.
                    vnc[i] = 0.0;
                    unc[i] = 0.0;
                } else if kind[i] != 0 {
                    let un = bc.value_at(first + i, t + dt);
                    let vn = (un - u[i]) / dt;
                    let reaction = mass * (vn - vc[i]) / dt - fc[i];
                    w_ext += reaction * 0.5 * dt * (vn + vc[i]);
                    far |= !vn.is_finite() as u32;
                    vnc[i] = vn;
                    unc[i] = un;
                }
            }
        }
        // Finite and within the limit exactly when |u_new - u| <= limit (a non-finite v makes
        // a free u_new non-finite).
        for i in 0..n3 {
            far |= !((unc[i] - u[i]).abs() <= limit) as u32;
        }
        let bad = far != 0;
        if bad {
            w_ext = 0.0;
            for i in 0..n3 {
                if kind[i] != 0 {
                    let reaction = mass * (vnc[i] - vc[i]) / dt - fc[i];
                    w_ext += reaction * 0.5 * dt * (vnc[i] + vc[i]);
                } else {
                    w_ext += 0.0 * dt * (0.5 * (vnc[i] + vc[i]));
                }
            }
        }
        (w_ext, bad)
    }
}

/// Particle strains for `u` when the shear model needs them (the two-body spring does not).
#[allow(clippy::too_many_arguments)]
fn fit_strains(
    lat: &Lattice,
    shear: ShearModel,
    fit: FitData,
    fit_inv: &[Sym3],
    fit_ok: &[bool],
    u: &[[f64; 3]],
    eps: &mut [Sym3],
) {
    if shear != ShearModel::TwoBody {
        strain::particle_strains(lat, fit, fit_inv, fit_ok, u, eps);
    }
}

/// The arguments of a pre-crack rectangle (`Model::cut_rectangle` and its loaded form).
fn check_rectangle(axis: usize, value: f64, lo: &[f64; 3], hi: &[f64; 3]) -> Result<()> {
    if axis > 2 {
        return Err(Error::invalid(format!(
            "axis must be 0, 1 or 2, got {axis}"
        )));
    }
    if !value.is_finite() || lo.iter().chain(hi.iter()).any(|x| !x.is_finite()) {
        return Err(Error::invalid(
            "pre-crack rectangle: coordinates must be finite",
        ));
    }
    Ok(())
}

/// What the energy of one bond depends on (`Model::bond_energies_of`, `Model::bond_energies`).
struct BondEnergy<'a> {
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
}

impl<'a> BondEnergy<'a> {
    fn of(m: &'a Model, u: &'a [[f64; 3]]) -> Self {
        BondEnergy {
            lat: &m.lat,
            u,
            eps: &m.eps,
            kn: m.micro.kn,
            ks: m.micro.ks,
            shear: m.shear,
            var: m.law_var,
            ds: m.damaged_shear,
            law: m.law.as_ref().filter(|_| !m.recs.is_empty()),
            broken: &m.broken,
            breakable: &m.breakable,
            recs: &m.recs,
        }
    }

    /// (stored, dissipated) of bond b. The records hold the work done up to the last bond pass
    /// (t_n); their stored energy is evaluated there too.
    /// The law bond b follows, if it is a law bond with a started record.
    fn law_of(&self, b: usize) -> Option<&'a CohesiveLaw> {
        self.law
            .filter(|_| self.breakable[b] != 0 && self.recs[b].started)
    }

    fn at(&self, b: usize) -> (f64, f64) {
        let k = bond_kin(self.lat, self.shear, self.u, self.eps, b);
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
        let r = &self.recs[b];
        let stored = stored_energy(law, self.var, self.ds, self.kn, self.ks, &k, &r.state);
        if r.state.broken != 0 {
            // A broken bond's account closed when it broke (in tension, storing nothing); its
            // later contact energy is stored energy, not a refund.
            return (stored, r.work);
        }
        (stored, r.work - stored)
    }
}

#[inline(always)]
fn bond_kin(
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

/// Scratch arrays of the force passes.
#[derive(Clone, Default)]
pub(crate) struct Scratch {
    /// Bond shear force vector s k_s u_s (N), pass 2.
    pub q: Vec<[f64; 3]>,
    /// M_p = T_p B_p^-1 (row-major 3x3) of the energy-consistent multi-body spring, pass 3.
    pub m: Vec<[f64; 9]>,
    /// The displacements a step writes (then swapped with the model's).
    pub u_new: Vec<[f64; 3]>,
    /// Energy each particle paid back in the step (J; `Model::set_energy_payback`).
    pub paid: Vec<f64>,
}

/// How pass 2 treats bonds.
pub(crate) enum PassMode<'a> {
    /// Linear operator of the intact lattice (static solve): broken bonds open, no contact.
    Linear,
    /// A time step: broken bonds keep compression-only contact; with `law`, breakable intact
    /// bonds follow it and their records are updated.
    Dynamic { law: Option<LawCtx<'a>> },
}

pub(crate) struct LawCtx<'a> {
    pub law: &'a CohesiveLaw,
    pub var: LawVariable,
    pub breakable: &'a [u8],
    pub recs: RecPtr,
    pub dt: f64,
    pub fit: FitWeight,
    pub shear_damage: DamagedShear,
}

/// How a damaged bond's weight in the particles' strain fit follows its damage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitWeight {
    /// Default. 1 while intact, 0 once broken (the paper's DLSM). With `FitUpdate::Freeze` the
    /// strain stays continuous when the bond leaves and no energy is created.
    Binary,
    /// The bond's damaged-secant ratio d = k_sec / k_n (1 intact, 0 broken): the bond fades out
    /// of the fit as it softens. Also energy-honest with `Freeze`, but a softening bond then
    /// stops carrying its share of the strain early, which slows RD-F cracks by about 10 %
    /// (README).
    Fade,
    /// 1 until the bond's history maximum passes the static ultimate deformation u* (its
    /// damaged secant is then zero: the rate-independent law would have broken it), 0 from then
    /// on, though the rate boost of Eq. 15 (RD-P, RD-F) still holds it together. Such a bond is a
    /// crack bridged by a rate-held cohesive force: its opening is a displacement jump, not
    /// strain. Kept in the fit (`Binary`), openings of many u* (RD-P bonds reach 100-200 um, over
    /// a spacing, at 0.1 mm spacing) become the crack-face particles' fitted strain; with k_s < 0
    /// the shear energy of their intact neighbours then falls as the square of the opening while
    /// the bridging force stays bounded: an energy unbounded below, and a kinetic-energy runaway
    /// (every RD-P run with two layers). With `Freeze` the weight leaves without creating energy.
    /// Softening bonds below u* keep their full weight, as in `Binary`. Measured (PMMA plate,
    /// two layers): every RD-P and RD-F run stable except RD-P at 0.16 mm with every bond
    /// breakable (a torn-out fibre whose last bonds carry negative shear runs away sideways),
    /// audits 0.3-0.9 % (RD-F 0.16 mm: 1.9 %); RD-F 2.6-6.8 % slower than `Binary` at
    /// 0.06-0.14 mm; RI unchanged (its bonds break at u*). One layer, RD-F at 0.10 mm: 471 m/s
    /// against 485 (`Fade`: 441). Not the default: README, PMMA section.
    Ultimate,
}

impl FitWeight {
    /// The fit weight this rule gives a bond with law state `s` (k_n for the secant ratio).
    #[inline]
    pub(crate) fn weight(self, kn: f64, s: &crate::law::BondState) -> f64 {
        match self {
            FitWeight::Binary => 1.0,
            FitWeight::Fade => secant_ratio(kn, s).clamp(0.0, 1.0),
            FitWeight::Ultimate => {
                if secant_ratio(kn, s) > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// What happens to the fit when a bond's weight drops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitUpdate {
    /// Remove the lost weight from the fit (A and B) and refit: the literal reading of "broken
    /// bonds drop out of the fit". Removing a stretched bond changes its particles' strain at
    /// fixed displacements, and with k_s < 0 the shear energy of their other bonds with it, with
    /// no work paid: energy is created (22-48 % of the external work in the notched-block test).
    Refit,
    /// The bond's current relative displacement leaves the fit (A), but the part of it that the
    /// lost weight carried is kept, frozen at its value when the weight dropped (at t_n, the
    /// level whose strains found the drop), and the fit matrix B keeps the bond. The strain is
    /// then continuous when a bond leaves, the forces stay the exact gradient of the energy,
    /// and no energy is created in the continuous limit; the fit never becomes ill-conditioned.
    /// The cost: a frozen residual in the strain of crack-face particles. In the time-discrete
    /// run each drop still costs an energy error of order dt: the step from t_n to t_n+1 used
    /// the live map from displacements to strain at t_n and the frozen one from t_n+1 on, and
    /// the two differ at t_n+1 by the bond's motion over the step (1.8 % of the stored energy
    /// in the PMMA plate, RI at 0.06 mm; 0.8 % at half the step).
    Freeze,
    /// Default. As `Freeze`, but frozen at the mean of the relative displacements at t_n and
    /// t_n+1, the two levels around the step in which the weight dropped. The live and frozen
    /// maps then differ by half the bond's motion over the step, with opposite signs at the two
    /// levels, and the first-order parts of the energy error cancel: what is left is of order
    /// dt^2 (0.05 % in the same run, 0.01 % at half the step). Bonds cut at rest
    /// (`cut_rectangle_loaded`) freeze their current relative displacement.
    FreezeMidstep,
}

/// A change of one bond's fit weight found by the bond pass.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FitEvent {
    pub bond: u32,
    pub weight: f64,
    pub broke_now: bool,
    /// Relative displacement u_j - u_i when the weight dropped (m).
    pub du: [f64; 3],
}

/// Raw access to the per-bond records from the parallel bond pass: each bond's record is
/// touched by exactly one iteration, so no two threads alias.
#[derive(Clone, Copy)]
pub(crate) struct RecPtr(pub *mut BondRecord);
unsafe impl Send for RecPtr {}
unsafe impl Sync for RecPtr {}

/// Passes 2-4: the force on each bond's first particle into `out`. Returns the bonds that
/// broke in this pass, in increasing order.
#[allow(clippy::too_many_arguments)]
pub(crate) fn bond_pass(
    lat: &Lattice,
    shear: ShearModel,
    kn: f64,
    ks: f64,
    u: &[[f64; 3]],
    eps: &[Sym3],
    fit_w: &[f64],
    fit_inv: &[Sym3],
    broken: &[u8],
    mode: &PassMode,
    scratch: &mut Scratch,
    out: &mut [[f64; 3]],
) -> (Vec<FitEvent>, f64, Vec<(u32, f64)>) {
    let nb = lat.num_bonds();
    let n = lat.num_particles();
    let multibody = shear == ShearModel::MultiBody;
    if multibody {
        scratch.q.resize(nb, [0.0; 3]);
        scratch.m.resize(n, [0.0; 9]);
    }
    let respond = |b: usize, k: &BondKinematics| -> (f64, f64, Option<FitEvent>, f64, f64) {
        if broken[b] != 0 {
            return match mode {
                PassMode::Linear => (0.0, 0.0, None, 0.0, 0.0),
                PassMode::Dynamic { .. } => (kn * k.un.min(0.0), 0.0, None, 0.0, 0.0),
            };
        }
        if let PassMode::Dynamic { law: Some(c) } = mode {
            if c.breakable[b] != 0 {
                // SAFETY: bond b's record is only touched by this iteration (see RecPtr).
                let rec = unsafe { &mut *c.recs.0.add(b) };
                let (r, now, created, owed) =
                    law_response(c.law, c.var, c.shear_damage, kn, ks, c.dt, k, rec);
                let du = || {
                    let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                    [u[j][0] - u[i][0], u[j][1] - u[i][1], u[j][2] - u[i][2]]
                };
                let ev = if now {
                    Some(FitEvent {
                        bond: b as u32,
                        weight: 0.0,
                        broke_now: true,
                        du: du(),
                    })
                } else if c.fit != FitWeight::Binary {
                    let d = c.fit.weight(kn, &rec.state);
                    if d < fit_w[b] {
                        Some(FitEvent {
                            bond: b as u32,
                            weight: d,
                            broke_now: false,
                            du: du(),
                        })
                    } else {
                        None
                    }
                } else {
                    None
                };
                return (r.fnorm, r.shear_scale, ev, created, owed);
            }
        }
        (kn * k.un, 1.0, None, 0.0, 0.0)
    };
    // Pass 2, in fixed chunks so the list of broken bonds comes out in bond order.
    let qs: &mut [[f64; 3]] = if multibody { &mut scratch.q } else { &mut [] };
    // Per chunk: events, energy created, (bond, owed).
    type ChunkOut = (Vec<FitEvent>, f64, Vec<(u32, f64)>);
    let lists: Vec<ChunkOut> = if multibody {
        out.par_chunks_mut(CHUNK)
            .zip(qs.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (fc, qc))| {
                let mut now = Vec::new();
                let mut created = 0.0;
                let mut owed_by = Vec::new();
                for k in 0..fc.len() {
                    let b = c * CHUNK + k;
                    let kin = bond_kin(lat, shear, u, eps, b);
                    let (fnorm, sc, ev, c, owed) = respond(b, &kin);
                    created += c;
                    if owed != 0.0 {
                        owed_by.push((b as u32, owed));
                    }
                    if let Some(e) = ev {
                        now.push(e);
                    }
                    let nrm = lat.geom(b).0;
                    fc[k] = [fnorm * nrm[0], fnorm * nrm[1], fnorm * nrm[2]];
                    let s = ks * sc;
                    qc[k] = [s * kin.us[0], s * kin.us[1], s * kin.us[2]];
                }
                (now, created, owed_by)
            })
            .collect()
    } else {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, fc)| {
                let mut now = Vec::new();
                let mut created = 0.0;
                let mut owed_by = Vec::new();
                for k in 0..fc.len() {
                    let b = c * CHUNK + k;
                    let kin = bond_kin(lat, shear, u, eps, b);
                    let (fnorm, sc, ev, c, owed) = respond(b, &kin);
                    created += c;
                    if owed != 0.0 {
                        owed_by.push((b as u32, owed));
                    }
                    if let Some(e) = ev {
                        now.push(e);
                    }
                    fc[k] = bond_force(lat.geom(b).0, &kin, fnorm, ks, sc);
                }
                (now, created, owed_by)
            })
            .collect()
    };
    let created: f64 = lists.iter().map(|l| l.1).sum();
    let mut broke = Vec::new();
    let mut owed_by = Vec::new();
    for (e, _, cb) in lists {
        broke.extend(e);
        owed_by.extend(cb);
    }
    if !multibody {
        return (broke, created, owed_by);
    }
    // Pass 3: T_p = dU_s/deps_p = 1/2 sum_b sym(q_b dx_b^T) over p's bonds, M_p = T_p B_p^-1.
    let q = &scratch.q;
    scratch
        .m
        .par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .for_each(|(p, m)| {
            let mut t = [0.0f64; 6];
            for k in lat.adj(p) {
                let b = lat.adj_bond[k] as usize;
                // dx orientation cancels in q dx^T (q flips with n), so no sign is needed. No fit
                // weight here: a bond's shear energy depends on eps_b whatever its own weight.
                let (nb_, l) = lat.geom(b);
                let w = 0.5 * l;
                let qb = &q[b];
                t[0] += w * qb[0] * nb_[0];
                t[1] += w * qb[1] * nb_[1];
                t[2] += w * qb[2] * nb_[2];
                t[3] += w * 0.5 * (qb[1] * nb_[2] + qb[2] * nb_[1]);
                t[4] += w * 0.5 * (qb[0] * nb_[2] + qb[2] * nb_[0]);
                t[5] += w * 0.5 * (qb[0] * nb_[1] + qb[1] * nb_[0]);
            }
            let g = strain::times_sym(&strain::sym_full(&t), &fit_inv[p]);
            for r in 0..3 {
                m[3 * r..3 * r + 3].copy_from_slice(&g[r]);
            }
        });
    // Pass 4: shear part of the bond force, w (M_i + M_j) dx_b (w: the bond's fit weight).
    // (Fusing it into the gather was measured slower: the partner's M is a scattered read.)
    let m = &scratch.m;
    out.par_iter_mut()
        .enumerate()
        .with_min_len(2048)
        .for_each(|(b, f)| {
            let w = fit_w[b];
            if w == 0.0 {
                return;
            }
            let sh = mb_bond_force(
                lat,
                b,
                w,
                &m[lat.bond_i[b] as usize],
                &m[lat.bond_j[b] as usize],
            );
            f[0] += sh[0];
            f[1] += sh[1];
            f[2] += sh[2];
        });
    (broke, created, owed_by)
}

/// Shear part of bond b's force on its first particle: w (M_i + M_j) dx_b.
#[inline(always)]
fn mb_bond_force(lat: &Lattice, b: usize, w: f64, mi: &[f64; 9], mj: &[f64; 9]) -> [f64; 3] {
    let (nb_, l) = lat.geom(b);
    let lw = l * w;
    let mut f = [0.0; 3];
    for r in 0..3 {
        f[r] = lw
            * ((mi[3 * r] + mj[3 * r]) * nb_[0]
                + (mi[3 * r + 1] + mj[3 * r + 1]) * nb_[1]
                + (mi[3 * r + 2] + mj[3 * r + 2]) * nb_[2]);
    }
    f
}

/// Pass 5 gather: total bond force on particle p, summed in the adjacency's fixed order.
#[inline]
fn gather(lat: &Lattice, bond_f: &[[f64; 3]], p: usize) -> [f64; 3] {
    let mut f = [0.0; 3];
    for k in lat.adj(p) {
        let s = lat.sign(p, k);
        let fb = &bond_f[lat.adj_bond[k] as usize];
        f[0] += s * fb[0];
        f[1] += s * fb[1];
        f[2] += s * fb[2];
    }
    f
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

#[cfg(test)]
mod tests {
    use super::FitWeight;
    use crate::law::{BondState, CohesiveLaw, LawKind, MaterialLawInputs, RateParams};

    /// `Ultimate` keeps a softening bond at full weight and drops it once it is past the static
    /// u* but still held by the rate boost; `Binary` keeps both, `Fade` follows the secant.
    #[test]
    fn ultimate_fit_weight_drops_at_the_static_ultimate_deformation() {
        let kn = 2.204e5;
        let law = CohesiveLaw::from_material(
            LawKind::RdP,
            kn,
            &MaterialLawInputs::pmma(),
            RateParams::paper_rdp(),
        )
        .unwrap();
        let u_ult = law.params().u_ult;
        let rate = 500.0; // m/s: u*-hat well above u*
        assert!(law.u_ult_hat(rate) > 1.5 * u_ult);
        let soft = law.eval_with_rate(&BondState::default(), 0.9 * u_ult, rate);
        assert!(soft.state.broken == 0 && soft.state.past_peak == 1);
        assert_eq!(FitWeight::Ultimate.weight(kn, &soft.state), 1.0);
        let fade = FitWeight::Fade.weight(kn, &soft.state);
        assert!(fade > 0.0 && fade < 1.0, "{fade}");
        let held = law.eval_with_rate(&soft.state, 1.2 * u_ult, rate);
        assert!(
            held.state.broken == 0 && held.force > 0.0,
            "rate-held bridging bond"
        );
        assert_eq!(FitWeight::Ultimate.weight(kn, &held.state), 0.0);
        assert_eq!(FitWeight::Fade.weight(kn, &held.state), 0.0);
        assert_eq!(FitWeight::Binary.weight(kn, &held.state), 1.0);
    }
}
