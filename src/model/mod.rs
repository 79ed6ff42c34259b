//! `Model`: the simulation state of one lattice (displacements, velocities, boundary
//! conditions, time step, fracture state), with its accessors and setters. The rest of
//! `Model` is beside it:
//!   - `forces`: particle strains and internal forces outside a step (kernel or reference);
//!   - `fracture`: the cohesive law, breakable bonds, pre-cracks and the record of breaks;
//!   - `energy`: the energy account and the payback of the energy law bonds create;
//!   - `static_solve`: the static preload by conjugate gradients.
//! One time step, its stages, kernels and integrator are in `crate::step`. The module map and
//! the table of a step's stages are in docs/architecture.md.

mod energy;
mod forces;
mod fracture;
mod static_solve;

pub use crate::fracture::{FitUpdate, FitWeight};
pub(crate) use energy::chunked_sum;
pub use energy::Energies;
pub use static_solve::SolveInfo;

use crate::boundary::{Boundary, Prescribed};
use crate::error::{check_finite, check_positive, Error, Result};
use crate::fracture::{BondRecord, BrokenBond, DamagedShear, LawVariable};
use crate::lattice::Lattice;
use crate::law::CohesiveLaw;
use crate::material::{AlphaConvention, Material, MicroParams};
use crate::springs::ShearModel;
use crate::step::integrate::{critical_dt, Damping};
use crate::step::kernel::Kernel;
use crate::step::reference::Scratch;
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
    /// Particle strains: scratch of the strain fits (`strains_of`). A kernel step keeps its
    /// strains in the kernel and leaves this as it was; every reader refits first.
    pub(crate) eps: Vec<Sym3>,
    /// Per-bond weight in the strain fit (1 intact, 0 out).
    pub(crate) fit_w: Vec<f64>,
    /// Per-bond weight in the fit matrix B (0 for pre-crack cuts; follows fit_w under Refit).
    pub(crate) fit_b: Vec<f64>,
    /// Per-bond frozen relative displacement in the fit (Freeze, FreezeMidstep), oriented i -> j (m).
    pub(crate) fit_frozen: Vec<[f64; 3]>,
    pub(crate) fit_update: FitUpdate,
    pub(crate) fit_inv: Vec<Sym3>,
    pub(crate) fit_ok: Vec<bool>,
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
    /// Per-bond law records (allocated with the law; touched only for breakable bonds).
    pub(crate) recs: Vec<BondRecord>,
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
        self.pool.as_ref().expect("the pool lives until its Pool is dropped")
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
        for x in f {
            check_finite("external force", x)?;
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
}
