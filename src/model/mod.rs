//! `Model`: the simulation state of one lattice (displacements, velocities, boundary
//! conditions, time step, fracture state), with its accessors and setters. The rest of
//! `Model` is beside it:
//!   - `forces`: particle strains and internal forces outside a step (kernel or reference);
//!   - `fracture`: the cohesive law, breakable bonds, pre-cracks and the record of breaks;
//!   - `energy`: the energy account and the payback of the energy law bonds create;
//!   - `static_solve`: the static preload by conjugate gradients.
//! One time step, its stages, kernels and integrator are in `crate::step`. The module map and
//! the table of a step's stages are in docs/architecture.md.

pub mod checkpoint;
mod distribute;
mod energy;
mod forces;
mod fracture;
mod outputs;
mod static_solve;

pub use crate::fracture::{FitUpdate, FitWeight};
pub(crate) use energy::chunked_sum;
#[doc(hidden)]
pub use energy::with_generic_audit;
pub use energy::Energies;
pub use outputs::{BOND_BROKEN_BY_LAW, BOND_CUT};
pub use static_solve::SolveInfo;

use crate::boundary::{Boundary, Prescribed};
use crate::error::{
    check_derived, check_finite, check_memory, check_normal_positive, check_positive, try_filled,
    Error, Result,
};
use crate::fracture::{BondRecord, BrokenBond, DamagedShear, LawVariable, RecordIndex};
use crate::lattice::Lattice;
use crate::law::CohesiveLaw;
use crate::material::{AlphaConvention, Material, MicroParams};
use crate::springs::ShearModel;
use crate::step::integrate::{critical_dt, Damping};
use crate::step::kernel::Kernel;
use crate::step::reference::Scratch;
use crate::step::rollback::Backup;
pub use crate::step::{FailureReason, StepFailure};
use crate::strain::Sym3;
use std::sync::Arc;

/// One lattice's simulation: its state, parameters and fracture state (see the module doc).
#[derive(Clone)]
pub struct Model {
    pub(crate) lat: Lattice,
    pub(crate) mat: Material,
    pub(crate) conv: AlphaConvention,
    pub(crate) micro: MicroParams,
    pub(crate) shear: ShearModel,
    pub(crate) u: Vec<[f64; 3]>,
    pub(crate) v: Vec<[f64; 3]>,
    pub(crate) v_prev: Vec<[f64; 3]>,
    pub(crate) f_ext: Vec<[f64; 3]>,
    /// No external force was ever set to anything but +0.0 (the step then skips reading them).
    pub(crate) f_ext_zero: bool,
    /// The integrator's flat loop when undamped and without external forces (`set_fast_paths`).
    pub(crate) fast_integration: bool,
    /// Per-bond weight in the strain fit (1 intact, 0 out).
    pub(crate) fit_w: Vec<f64>,
    /// Per-bond fit flags (`strain::FIT_B_ONE`, `FIT_FROZEN`). The weight of a bond in the fit
    /// matrix B is 1 where `FIT_B_ONE` is set, else its fit weight (`fit_b_weight`): 0 for
    /// pre-crack cuts, the fit weight under Refit, 1 for a bond whose weight dropped under
    /// Freeze or FreezeMidstep.
    pub(crate) fit_flags: Vec<u8>,
    /// Frozen relative displacements in the fit (Freeze, FreezeMidstep), oriented i -> j (m),
    /// one per law record (slot by slot, like `recs`; empty until a weight first drops): every
    /// bond whose weight drops holds a record.
    pub(crate) fit_frozen: Vec<[f64; 3]>,
    pub(crate) fit_update: FitUpdate,
    pub(crate) fit_inv: Vec<Sym3>,
    pub(crate) fit_ok: Vec<bool>,
    /// Per-bond force of the reference passes (empty until they first run: the kernel does not
    /// use it).
    pub(crate) bond_f: Vec<[f64; 3]>,
    pub(crate) scratch: Scratch,
    /// The multi-body step's per-particle kernel state (classification, M_p).
    pub(crate) kern: Kernel,
    pub(crate) reference_kernel: bool,
    /// 1 for a bond broken by the law or cut by a pre-crack.
    pub(crate) broken: Vec<u8>,
    /// The cohesive law of breakable bonds (None: every bond elastic).
    pub(crate) law: Option<CohesiveLaw>,
    pub(crate) law_var: LawVariable,
    pub(crate) fracture_on: bool,
    /// 1 for a bond that may break.
    pub(crate) breakable: Vec<u8>,
    /// Law records, one per bond in `rec_bond` (allocated with the law): the breakable bonds,
    /// and bonds no longer breakable whose record has a history (see `assign_records`).
    pub(crate) recs: Vec<BondRecord>,
    /// The bond of each record, increasing.
    pub(crate) rec_bond: Vec<u32>,
    /// Per bond: its record's index in `recs`, or `NO_SLOT`; empty unless more than one bond
    /// in `fracture::DENSE_RECORDS` holds a record (then `rec_bond` is searched, see
    /// `RecordIndex`).
    pub(crate) rec_slot: Vec<u32>,
    /// Per record: [f_n (N), shear scale, 0] of its bond from the kernel's last law pass.
    pub(crate) rec_f: Vec<[f64; 3]>,
    /// Bonds broken by the law, in the order they broke.
    pub(crate) log: Vec<BrokenBond>,
    pub(crate) cut: usize,
    /// Dissipation banked when records were restarted (J).
    pub(crate) dissipated_banked: f64,
    /// Energy created by law bonds, step by step (J, see `energy_created`).
    pub(crate) energy_created: f64,
    pub(crate) fit_mode: FitWeight,
    pub(crate) damaged_shear: DamagedShear,
    /// Pay back the energy law bonds create by damping the particles that carry it
    /// (`set_energy_payback`).
    pub(crate) payback: bool,
    /// Per-particle energy still to pay back (J; empty unless `payback`).
    pub(crate) debt: Vec<f64>,
    /// Energy paid back so far (J, part of `work_damp`).
    pub(crate) energy_paid: f64,
    pub(crate) bc: Boundary,
    pub(crate) dt: f64,
    pub(crate) dt_crit: f64,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) damping: Damping,
    pub(crate) work_ext: f64,
    pub(crate) work_damp: f64,
    pub(crate) threads: usize,
    pub(crate) pool: Arc<Pool>,
    /// The state saved at the start of a `step` call, put back when a step of it fails.
    pub(crate) backup: Backup,
    /// The failed step of the last `step` call.
    pub(crate) last_failure: Option<StepFailure>,
    /// A step failed and no setter changed anything since: steps are refused.
    pub(crate) step_blocked: bool,
    /// The distribution over MPI ranks (`crate::dist`), or none: a serial model.
    pub(crate) dist: crate::dist::DistSlot,
}

/// A model's own rayon pool with the worker threads it spawned. Dropping it (the last `Arc`,
/// when the model is dropped or its thread count changed) terminates the pool and joins every
/// worker, so freeing a lattice leaves no thread of it behind (valgrind then sees their stacks
/// and thread-locals freed, and a host that unloads the library finds no thread running it).
/// It dereferences to the `rayon::ThreadPool`, so the stages call `pool.install` on it.
pub(crate) struct Pool {
    pool: Option<rayon::ThreadPool>,
    workers: Vec<std::thread::JoinHandle<()>>,
}

impl std::ops::Deref for Pool {
    type Target = rayon::ThreadPool;
    fn deref(&self) -> &rayon::ThreadPool {
        self.pool
            .as_ref()
            .expect("the pool lives until its Pool is dropped")
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        // Dropping the ThreadPool only tells its workers to stop; joining waits until they
        // have. A worker that panicked has nothing left to clean up: its result is ignored.
        drop(self.pool.take());
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// A pool of `threads` workers spawned through `spawn_handler`, which keeps their handles for
/// `Pool`'s drop to join.
fn make_pool(threads: usize) -> Result<Arc<Pool>> {
    let spawned = Arc::new(std::sync::Mutex::new(Vec::new()));
    let keep = Arc::clone(&spawned);
    let built = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .spawn_handler(move |worker| {
            let mut b = std::thread::Builder::new();
            if let Some(name) = worker.name() {
                b = b.name(name.to_owned());
            }
            if let Some(size) = worker.stack_size() {
                b = b.stack_size(size);
            }
            let handle = b.spawn(|| worker.run())?;
            keep.lock().unwrap_or_else(|e| e.into_inner()).push(handle);
            Ok(())
        })
        .build();
    // `build` has spawned every worker (or failed) before it returns.
    let workers = std::mem::take(&mut *spawned.lock().unwrap_or_else(|e| e.into_inner()));
    match built {
        Ok(pool) => Ok(Arc::new(Pool {
            pool: Some(pool),
            workers,
        })),
        Err(e) => {
            // rayon terminates the workers it started; wait for them before reporting.
            for w in workers {
                let _ = w.join();
            }
            Err(Error::invalid(format!(
                "cannot build a thread pool of {threads} threads: {e}"
            )))
        }
    }
}

/// The record index of a model (`RecordIndex` over its `rec_slot` and `rec_bond`), borrowing only
/// those two fields, so it can be taken beside mutable borrows of others.
macro_rules! rec_index {
    ($m:expr) => {
        $crate::fracture::RecordIndex {
            slot: &$m.rec_slot,
            bonds: &$m.rec_bond,
        }
    };
}
pub(crate) use rec_index;

/// The strain fit's bond data of a model (`FitData`), borrowing only its fit fields.
macro_rules! fit_data {
    ($m:expr) => {
        $crate::strain::FitData {
            weight: &$m.fit_w,
            frozen: &$m.fit_frozen,
            flags: &$m.fit_flags,
            rec: $crate::model::rec_index!($m),
        }
    };
}
pub(crate) use fit_data;

/// Bytes the state of a `Model` of `n` particles and `nb` bonds holds beside its lattice once
/// it has stepped (the memory check before a lattice and its model are allocated): the
/// particle state, the boundary conditions, the strain fit, the bond forces and flags, and
/// about 300 bytes a particle of the step kernel's arrays.
pub fn state_bytes(n: usize, nb: usize) -> u128 {
    let (n, nb) = (n as u128, nb as u128);
    // u, v, v_prev, f_ext 96; eps, fit_inv 96; fit_ok 1; boundary 75; kernel about 300.
    // fit_w 8, fit_flags 1, bond_f 24, broken, breakable 2 a bond (a generous bound).
    568 * n + 42 * nb
}

/// The mass, the stiffnesses and the critical step of `micro` on `lat`, checked: each must
/// come out finite, > 0 (k_s: finite) and not subnormal, else Err naming it and its source.
fn checked_critical_dt(lat: &Lattice, micro: &MicroParams, from: &str) -> Result<f64> {
    check_derived("the particle mass rho d^3", micro.mass, from)?;
    check_derived("the normal stiffness k_n", micro.kn, from)?;
    if !micro.ks.is_finite() {
        return Err(Error::invalid(format!(
            "the shear stiffness k_s comes out as {:e} from {from}; it must be finite",
            micro.ks
        )));
    }
    let dt_crit = critical_dt(lat, micro.kn, micro.ks, micro.mass);
    // A lattice without bonds has no critical step (infinity): any finite step is stable.
    if lat.num_bonds() > 0 {
        check_derived("the critical time step", dt_crit, from)?;
        check_derived("the time step 0.5 x critical", 0.5 * dt_crit, from)?;
    }
    Ok(dt_crit)
}

impl Model {
    /// A model at rest, all DOFs free, time step 0.5 x critical, one thread.
    ///
    /// Refused when the particle mass, k_n, k_s or the critical step derived from the material
    /// and spacing are not finite and > 0 (or subnormal), and with OutOfMemory when the
    /// state does not fit in the memory available.
    pub fn new(lat: Lattice, mat: Material, conv: AlphaConvention) -> Result<Self> {
        let micro = MicroParams::compute(&mat, &lat, conv)?;
        let n = lat.num_particles();
        let nb = lat.num_bonds();
        let dt_crit = checked_critical_dt(
            &lat,
            &micro,
            &format!(
                "the material (E = {:e} Pa, rho = {:e} kg/m^3) at spacing {:e} m",
                mat.youngs_modulus, mat.density, lat.spacing
            ),
        )?;
        check_memory(
            &format!("the state of a model of {n} particles and {nb} bonds"),
            state_bytes(n, nb),
        )?;
        let state = |what: &str| try_filled([0.0; 3], n, what);
        let mut m = Model {
            mat,
            conv,
            micro,
            shear: ShearModel::MultiBody,
            u: state("the displacements")?,
            v: state("the velocities")?,
            v_prev: state("the velocities")?,
            f_ext: state("the external forces")?,
            f_ext_zero: true,
            fast_integration: true,
            fit_w: try_filled(1.0, nb, "the fit weights")?,
            fit_flags: try_filled(0, nb, "the fit flags")?,
            fit_frozen: Vec::new(),
            fit_update: FitUpdate::FreezeMidstep,
            fit_inv: try_filled([0.0; 6], n, "the strain fits")?,
            fit_ok: try_filled(false, n, "the strain fits")?,
            bond_f: Vec::new(),
            scratch: Scratch::default(),
            kern: Kernel::new(),
            reference_kernel: false,
            broken: try_filled(0, nb, "the broken-bond flags")?,
            law: None,
            law_var: LawVariable::Norm,
            fracture_on: false,
            breakable: try_filled(1, nb, "the breakable-bond flags")?,
            recs: Vec::new(),
            rec_bond: Vec::new(),
            rec_slot: Vec::new(),
            rec_f: Vec::new(),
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
            backup: Backup::default(),
            last_failure: None,
            step_blocked: false,
            dist: Default::default(),
            lat,
        };
        m.refresh_fit();
        Ok(m)
    }

    /// Where each bond's law record is.
    pub(crate) fn rec_index(&self) -> RecordIndex<'_> {
        rec_index!(self)
    }

    /// Bond b's weight in the fit matrix B (see `fit_flags`).
    pub(crate) fn fit_b_weight(fit_w: &[f64], flags: &[u8], b: usize) -> f64 {
        if flags[b] & crate::strain::FIT_B_ONE != 0 {
            1.0
        } else {
            fit_w[b]
        }
    }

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
    ///
    /// Refused, the model unchanged, when the mass, k_n, k_s or the critical step it gives are
    /// not finite and > 0 (or subnormal).
    pub fn set_material(&mut self, mat: Material, conv: AlphaConvention) -> Result<()> {
        let micro = MicroParams::compute(&mat, &self.lat, conv)?;
        let dt_crit = checked_critical_dt(
            &self.lat,
            &micro,
            &format!(
                "the material (E = {:e} Pa, rho = {:e} kg/m^3) at spacing {:e} m",
                mat.youngs_modulus, mat.density, self.lat.spacing
            ),
        )?;
        self.mat = mat;
        self.conv = conv;
        self.micro = micro;
        self.dt_crit = dt_crit;
        if self.dt > self.dt_crit {
            self.dt = 0.5 * self.dt_crit;
        }
        self.state_changed();
        Ok(())
    }

    /// Override the spring stiffnesses directly (N/m); the critical step follows. As with
    /// `set_material`, a law for the old k_n is refused by fracture steps until replaced.
    /// Refused, the model unchanged, when the critical step they give is not finite and > 0
    /// (or subnormal), as k_n = DBL_MAX gives 0.
    pub fn set_stiffness(&mut self, kn: f64, ks: f64) -> Result<()> {
        check_positive("k_n", kn)?;
        check_finite("k_s", ks)?;
        let micro = MicroParams {
            kn,
            ks,
            ..self.micro
        };
        let dt_crit = checked_critical_dt(
            &self.lat,
            &micro,
            &format!(
                "k_n = {kn:e} N/m, k_s = {ks:e} N/m and mass {:e} kg",
                micro.mass
            ),
        )?;
        self.micro.kn = kn;
        self.micro.ks = ks;
        self.dt_crit = dt_crit;
        if self.dt > self.dt_crit {
            self.dt = 0.5 * self.dt_crit;
        }
        self.state_changed();
        Ok(())
    }

    pub fn shear_model(&self) -> ShearModel {
        self.shear
    }

    pub fn set_shear_model(&mut self, s: ShearModel) {
        self.shear = s;
        self.state_changed();
    }

    pub fn critical_dt(&self) -> f64 {
        self.dt_crit
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Set the time step (s). Refused when not finite, not positive, subnormal, or above the
    /// critical step.
    pub fn set_dt(&mut self, dt: f64) -> Result<()> {
        check_normal_positive("time step", dt)?;
        if dt > self.dt_crit {
            return Err(Error::invalid(format!(
                "time step {dt:.4e} s exceeds the critical time step {:.4e} s of this lattice",
                self.dt_crit
            )));
        }
        self.dt = dt;
        self.state_changed();
        Ok(())
    }

    pub fn set_damping(&mut self, d: Damping) -> Result<()> {
        d.validate()?;
        self.damping = d;
        self.state_changed();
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
            return Err(Error::invalid(format!(
                "thread count {t} is unreasonable (at most 1024; 0 = one per core)"
            )));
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
        self.state_changed();
        Ok(())
    }

    /// External force on particle p (N), held until changed.
    pub fn set_external_force(&mut self, p: usize, f: [f64; 3]) -> Result<()> {
        self.check_particle(p)?;
        for x in f {
            check_finite("external force", x)?;
        }
        self.f_ext[p] = f;
        self.f_ext_zero &= f.iter().all(|x| x.to_bits() == 0);
        self.state_changed();
        Ok(())
    }

    /// Replace all displacements (m); prescribed DOFs keep their prescription.
    pub fn set_displacements(&mut self, u: &[[f64; 3]]) -> Result<()> {
        self.check_len(u.len())?;
        if u.iter().flatten().any(|x| !x.is_finite()) {
            return Err(Error::invalid("displacements must be finite"));
        }
        self.u.copy_from_slice(u);
        self.state_changed();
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
        self.state_changed();
        Ok(())
    }

    fn check_len(&self, n: usize) -> Result<()> {
        if n != self.num_particles() {
            Err(Error::invalid(format!(
                "n = {n} particles given, the lattice has {}",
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
        self.kern.eps_scratch()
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
    /// does; the tests check the results are the same bit for bit.
    #[doc(hidden)]
    pub fn set_fast_paths(&mut self, lanes: bool, avx2: bool, integration: bool) {
        self.kern.set_simd(lanes, avx2);
        self.fast_integration = integration;
    }

    /// Heap bytes held by the model: every array's capacity (the lattice, the state, the
    /// strain fit, the law records, the broken-bond log, the boundary conditions, the kernel's
    /// buffers and the passes' scratch), the sum of `memory_breakdown`. Not counted: the
    /// thread pool's worker stacks (allocated by the operating system for rayon's threads, not
    /// heap this crate holds), the allocator's own overhead, and the few fixed-size fields.
    pub fn memory_bytes(&self) -> usize {
        self.memory_breakdown().iter().map(|x| x.1).sum()
    }

    /// `memory_bytes` array by array: (name, heap bytes held), in a fixed order.
    pub fn memory_breakdown(&self) -> Vec<(&'static str, usize)> {
        fn v<T>(x: &Vec<T>) -> usize {
            x.capacity() * std::mem::size_of::<T>()
        }
        let l = &self.lat;
        let mut out = vec![
            ("lattice.pos", v(&l.pos)),
            ("lattice.bond_i", v(&l.bond_i)),
            ("lattice.bond_j", v(&l.bond_j)),
            ("lattice.bond_n", v(&l.bond_n)),
            ("lattice.bond_len", v(&l.bond_len)),
            ("lattice.adj_start", v(&l.adj_start)),
            ("lattice.adj_bond", v(&l.adj_bond)),
            ("lattice.adj_other", v(&l.adj_other)),
            ("lattice.bond_dir", v(&l.bond_dir)),
            ("lattice.dir_table", l.dir_table.as_ref().map_or(0, v)),
            ("u", v(&self.u)),
            ("v", v(&self.v)),
            ("v_prev", v(&self.v_prev)),
            ("f_ext", v(&self.f_ext)),
            ("fit_w", v(&self.fit_w)),
            ("fit_flags", v(&self.fit_flags)),
            ("fit_frozen", v(&self.fit_frozen)),
            ("fit_inv", v(&self.fit_inv)),
            ("fit_ok", v(&self.fit_ok)),
            ("bond_f", v(&self.bond_f)),
            ("scratch.q", v(&self.scratch.q)),
            ("scratch.m", v(&self.scratch.m)),
            ("scratch.u_new", v(&self.scratch.u_new)),
            ("scratch.paid", v(&self.scratch.paid)),
            ("broken", v(&self.broken)),
            ("breakable", v(&self.breakable)),
            ("recs", v(&self.recs)),
            ("rec_bond", v(&self.rec_bond)),
            ("rec_slot", v(&self.rec_slot)),
            ("rec_f", v(&self.rec_f)),
            ("log", v(&self.log)),
            ("debt", v(&self.debt)),
            ("bc.kind", v(&self.bc.kind)),
            ("bc.u0", v(&self.bc.u0)),
            ("bc.vel", v(&self.bc.vel)),
            ("bc.t0", v(&self.bc.t0)),
        ];
        out.extend(self.kern.breakdown());
        out.push(("rollback backup", self.backup.bytes()));
        out
    }
}
