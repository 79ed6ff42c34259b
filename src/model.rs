//! The simulation state of one lattice: displacements, velocities, boundary conditions and
//! the time step. Each step runs three passes over flat arrays:
//!   1. per particle: least-squares strain (multi-body shear only);
//!   2. per bond: the bond force, written to the bond's own slot;
//!   3. per particle: gather the forces of its bonds in a fixed order, then integrate.
//! No pass writes to another element's slot, so results are bit-identical for any number of
//! threads, and no atomics are needed.

use crate::boundary::{Boundary, Prescribed};
use crate::error::{check_finite, check_positive, Error, Result};
use crate::integrator::{critical_dt, free_velocity, Damping};
use crate::lattice::Lattice;
use crate::material::{AlphaConvention, Material, MicroParams};
use crate::springs::{bond_force, kinematics, BondKinematics, ShearModel};
use crate::strain::{self, Sym3};
use rayon::prelude::*;
use std::sync::Arc;

/// Particles per chunk of a reduction: fixed, so sums do not depend on the thread count.
const CHUNK: usize = 4096;

/// A particle whose displacement grows by more than this fraction of the spacing in one step
/// marks the run unstable (a stable explicit run moves particles far less per step).
pub const UNSTABLE_STEP_FRACTION: f64 = 0.1;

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
    pub(crate) eps: Vec<Sym3>,
    /// Per-bond weight in the strain fit (1 intact, 0 out).
    pub(crate) fit_w: Vec<f64>,
    fit_inv: Vec<Sym3>,
    fit_ok: Vec<bool>,
    bond_f: Vec<[f64; 3]>,
    scratch: Scratch,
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
        .map_err(|e| Error::invalid(format!("cannot build a thread pool of {threads} threads: {e}")))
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
            eps: vec![[0.0; 6]; n],
            fit_w: vec![1.0; nb],
            fit_inv: vec![[0.0; 6]; n],
            fit_ok: vec![false; n],
            bond_f: vec![[0.0; 3]; nb],
            scratch: Scratch::default(),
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
    /// time step exceeds the new critical one it is lowered to 0.5 x critical.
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

    /// Override the spring stiffnesses directly (N/m); the critical step follows.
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
        let t = if threads == 0 { std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1) } else { threads };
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
            Err(Error::invalid(format!("particle index {p} out of range (n = {})", self.num_particles())))
        } else {
            Ok(())
        }
    }

    /// Prescribe (or free) one DOF of particle p. A `Value` also moves the particle there now.
    pub fn prescribe(&mut self, p: usize, axis: usize, what: Prescribed) -> Result<()> {
        self.check_particle(p)?;
        if axis > 2 {
            return Err(Error::invalid(format!("axis must be 0, 1 or 2, got {axis}")));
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
            Err(Error::invalid(format!("expected {} particles, got {n}", self.num_particles())))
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
        let (lat, w, inv, ok) = (&self.lat, &self.fit_w, &mut self.fit_inv, &mut self.fit_ok);
        self.pool.install(|| strain::fit_inverses(lat, w, inv, ok));
    }

    fn update_strain_of_u(&mut self) {
        let (lat, w, inv, ok, u, eps) = (&self.lat, &self.fit_w, &self.fit_inv, &self.fit_ok, &self.u, &mut self.eps);
        self.pool.install(|| strain::particle_strains(lat, w, inv, ok, u, eps));
    }

    /// Internal force on every particle for displacements `u` (linear elastic springs).
    /// Uses `eps` and `bond_f` as scratch.
    fn internal_forces_of(&mut self, u: &[[f64; 3]], out: &mut [[f64; 3]]) {
        let Model { lat, fit_w, fit_inv, fit_ok, eps, bond_f, micro, shear, pool, scratch, .. } = self;
        let (kn, ks, shear) = (micro.kn, micro.ks, *shear);
        pool.install(|| {
            if shear != ShearModel::TwoBody {
                strain::particle_strains(lat, fit_w, fit_inv, fit_ok, u, eps);
            }
            bond_pass(lat, shear, ks, u, eps, fit_w, fit_inv, scratch, bond_f, |_, k| (kn * k.un, 1.0));
            out.par_iter_mut().enumerate().with_min_len(512).for_each(|(p, f)| {
                *f = gather(lat, bond_f, p);
            });
        });
    }

    /// Advance `n` steps. Returns Err(Numerical) and stops, with the state finite, as soon as a
    /// particle moves more than `UNSTABLE_STEP_FRACTION` of the spacing in a step or any value
    /// turns non-finite (the offending step is not applied).
    pub fn step(&mut self, n: u64) -> Result<()> {
        for _ in 0..n {
            self.step_once()?;
        }
        Ok(())
    }

    fn step_once(&mut self) -> Result<()> {
        let Model { lat, fit_w, fit_inv, fit_ok, eps, bond_f, micro, shear, pool, u, v, v_prev, f_ext, bc, dt, time, damping, scratch, .. } =
            self;
        let (kn, ks, shear, mass, dt, t) = (micro.kn, micro.ks, *shear, micro.mass, *dt, *time);
        let limit = UNSTABLE_STEP_FRACTION * lat.spacing;
        let damping = *damping;
        let partial: Vec<(f64, f64, bool)> = pool.install(|| {
            if shear != ShearModel::TwoBody {
                strain::particle_strains(lat, fit_w, fit_inv, fit_ok, u, eps);
            }
            bond_pass(lat, shear, ks, u, eps, fit_w, fit_inv, scratch, bond_f, |_, k| (kn * k.un, 1.0));
            // Check first, apply after: an unstable step must not leave non-finite state.
            u.par_chunks_mut(CHUNK)
                .zip(v.par_chunks_mut(CHUNK))
                .zip(v_prev.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, ((uc, vc), vpc))| {
                    let mut w_ext = 0.0;
                    let mut w_damp = 0.0;
                    let mut bad = false;
                    for k in 0..uc.len() {
                        let p = c * CHUNK + k;
                        let fi = gather(lat, bond_f, p);
                        let fe = f_ext[p];
                        for a in 0..3 {
                            let dof = 3 * p + a;
                            let v_old = vc[k][a];
                            let (u_new, v_new) = if bc.is_prescribed(dof) {
                                let un = bc.value_at(dof, t + dt);
                                let vn = (un - uc[k][a]) / dt;
                                // Reaction of the support: what keeps this DOF on its path.
                                let reaction = mass * (vn - v_old) / dt - fi[a];
                                w_ext += reaction * 0.5 * dt * (vn + v_old);
                                (un, vn)
                            } else {
                                let ftot = fi[a] + fe[a];
                                let vn = free_velocity(v_old, ftot, 1.0 / mass, dt, &damping);
                                let vmid = 0.5 * (vn + v_old);
                                w_ext += fe[a] * dt * vmid;
                                w_damp += (ftot - mass * (vn - v_old) / dt) * dt * vmid;
                                (uc[k][a] + dt * vn, vn)
                            };
                            if !(u_new.is_finite() && v_new.is_finite()) || (u_new - uc[k][a]).abs() > limit {
                                bad = true;
                            }
                            vpc[k][a] = v_old;
                            vc[k][a] = v_new;
                            uc[k][a] = u_new;
                        }
                    }
                    (w_ext, w_damp, bad)
                })
                .collect()
        });
        let mut bad = false;
        for (we, wd, b) in partial {
            self.work_ext += we;
            self.work_damp += wd;
            bad |= b;
        }
        self.time += self.dt;
        self.steps += 1;
        if bad {
            // Roll back to the last finite state so the caller never sees NaN.
            for p in 0..self.u.len() {
                for a in 0..3 {
                    let un = self.u[p][a] - self.dt * self.v[p][a];
                    self.u[p][a] = if un.is_finite() { un } else { 0.0 };
                    self.v[p][a] = self.v_prev[p][a];
                }
            }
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
        let un: Vec<[f64; 3]> = self
            .u
            .par_iter()
            .zip(self.v.par_iter())
            .map(|(u, v)| [u[0] - dt * v[0], u[1] - dt * v[1], u[2] - dt * v[2]])
            .collect();
        let elastic = self.elastic_energy_of(&un);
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
        }
    }

    /// Elastic energy of the springs at the current displacements (J).
    pub fn elastic_energy(&mut self) -> f64 {
        let u = self.u.clone();
        self.elastic_energy_of(&u)
    }

    fn elastic_energy_of(&mut self, u: &[[f64; 3]]) -> f64 {
        let Model { lat, fit_w, fit_inv, fit_ok, eps, micro, shear, pool, .. } = self;
        let (kn, ks, shear) = (micro.kn, micro.ks, *shear);
        pool.install(|| {
            if shear != ShearModel::TwoBody {
                strain::particle_strains(lat, fit_w, fit_inv, fit_ok, u, eps);
            }
            chunked_sum(lat.num_bonds(), |b| {
                let k = bond_kin(lat, shear, u, eps, b);
                0.5 * kn * k.un * k.un + 0.5 * ks * (k.us[0] * k.us[0] + k.us[1] * k.us[1] + k.us[2] * k.us[2])
            })
        })
    }

    // ---- static preload -------------------------------------------------------------------

    /// Static equilibrium of the linear lattice under the current prescriptions and external
    /// forces: preconditioned conjugate gradients (Jacobi), matrix-free, on the free DOFs, until
    /// |residual| <= tol x |internal force|. Velocities are zeroed. Err(Numerical) when it does
    /// not converge in `max_iter`.
    pub fn static_solve(&mut self, tol: f64, max_iter: usize) -> Result<SolveInfo> {
        check_positive("tolerance", tol)?;
        let n = self.num_particles();
        let t = self.time;
        for k in 0..3 * n {
            if self.bc.is_prescribed(k) {
                self.u[k / 3][k % 3] = self.bc.value_at(k, t);
            }
        }
        let free: Vec<f64> = (0..3 * n).map(|k| if self.bc.is_prescribed(k) { 0.0 } else { 1.0 }).collect();
        // Jacobi preconditioner from the normal springs (always positive).
        let mut diag = vec![0.0f64; 3 * n];
        let kn = self.micro.kn;
        for b in 0..self.num_bonds() {
            let nrm = self.lat.bond_n[b];
            for a in 0..3 {
                let d = kn * nrm[a] * nrm[a];
                diag[3 * self.lat.bond_i[b] as usize + a] += d;
                diag[3 * self.lat.bond_j[b] as usize + a] += d;
            }
        }
        let minv: Vec<f64> = diag.iter().zip(&free).map(|(d, f)| if *d > 0.0 { f / d } else { 0.0 }).collect();
        let flat = |v: &[[f64; 3]]| -> Vec<f64> { v.iter().flatten().copied().collect() };
        let mut fbuf = vec![[0.0; 3]; n];
        // Residual r = F_int(u) + f_ext on free DOFs.
        let u0 = self.u.clone();
        self.internal_forces_of(&u0, &mut fbuf);
        let fext = flat(&self.f_ext);
        let mut r: Vec<f64> = flat(&fbuf).iter().zip(&fext).zip(&free).map(|((f, e), m)| (f + e) * m).collect();
        let dotf = |a: &[f64], b: &[f64]| -> f64 { chunked_sum(a.len(), |k| a[k] * b[k]) };
        let mut z: Vec<f64> = r.iter().zip(&minv).map(|(r, m)| r * m).collect();
        let mut p = z.clone();
        let mut rz = dotf(&r, &z);
        let mut x = flat(&self.u);
        let mut pv = vec![[0.0; 3]; n];
        let mut kp = vec![[0.0; 3]; n];
        let mut iters = 0;
        let mut res = dotf(&r, &r).sqrt();
        let scale = |m: &mut Model, x: &[f64], fbuf: &mut Vec<[f64; 3]>| -> f64 {
            let xv: Vec<[f64; 3]> = x.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
            m.internal_forces_of(&xv, fbuf);
            flat(fbuf).iter().map(|f| f * f).sum::<f64>().sqrt() + fext.iter().map(|f| f * f).sum::<f64>().sqrt()
        };
        let mut fscale = scale(self, &x, &mut fbuf).max(1e-300);
        while res > tol * fscale {
            if iters >= max_iter {
                return Err(Error::numerical(format!(
                    "static solve did not converge in {max_iter} iterations (relative residual {:.3e} > {tol:.1e})",
                    res / fscale
                )));
            }
            for k in 0..3 * n {
                pv[k / 3][k % 3] = p[k];
            }
            self.internal_forces_of(&pv, &mut kp);
            // K p = -F_int(p) on free DOFs.
            let kpf: Vec<f64> = flat(&kp).iter().zip(&free).map(|(f, m)| -f * m).collect();
            let pkp = dotf(&p, &kpf);
            if !(pkp > 0.0) {
                return Err(Error::numerical(format!(
                    "static solve: the stiffness is not positive definite on the free DOFs (p.Kp = {pkp:.3e}); \
                     is the model constrained against rigid motion?"
                )));
            }
            let a = rz / pkp;
            for k in 0..3 * n {
                x[k] += a * p[k];
                r[k] -= a * kpf[k];
            }
            z = r.iter().zip(&minv).map(|(r, m)| r * m).collect();
            let rz_new = dotf(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            for k in 0..3 * n {
                p[k] = z[k] + beta * p[k];
            }
            iters += 1;
            res = dotf(&r, &r).sqrt();
            if iters % 50 == 0 || res <= tol * fscale {
                // Refresh the scale and the true residual (guards against drift in r).
                fscale = scale(self, &x, &mut fbuf).max(1e-300);
                let fr: Vec<f64> = flat(&fbuf).iter().zip(&fext).zip(&free).map(|((f, e), m)| (f + e) * m).collect();
                r = fr;
                res = dotf(&r, &r).sqrt();
            }
        }
        for k in 0..3 * n {
            self.u[k / 3][k % 3] = x[k];
        }
        for p in 0..n {
            for a in 0..3 {
                let dof = 3 * p + a;
                let vel = if self.bc.is_prescribed(dof) { self.bc.vel[dof] } else { 0.0 };
                self.v[p][a] = vel;
                self.v_prev[p][a] = vel;
            }
        }
        Ok(SolveInfo { iterations: iters, residual: res, relative_residual: res / fscale })
    }

    /// Force of every bond on its first particle `bond_i` (N; the force on `bond_j` is its
    /// negative) at the current displacements.
    pub fn bond_forces(&mut self) -> Vec<[f64; 3]> {
        let u = self.u.clone();
        let mut out = vec![[0.0; 3]; u.len()];
        self.internal_forces_of(&u, &mut out);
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

#[inline]
fn bond_kin(lat: &Lattice, shear: ShearModel, u: &[[f64; 3]], eps: &[Sym3], b: usize) -> BondKinematics {
    let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
    kinematics(shear, &lat.bond_n[b], lat.bond_len[b], &u[i], &u[j], &eps[i], &eps[j])
}

/// Scratch arrays of the force passes.
#[derive(Default)]
pub(crate) struct Scratch {
    /// Bond shear force vector s k_s u_s (N), pass 2.
    pub q: Vec<[f64; 3]>,
    /// M_p = T_p B_p^-1 (row-major 3x3) of the energy-consistent multi-body spring, pass 3.
    pub m: Vec<[f64; 9]>,
}

/// Passes 2-4: the force on each bond's first particle into `out`.
/// `normal(b, kin)` returns the bond's normal force (N, > 0 in tension) and shear scale.
#[allow(clippy::too_many_arguments)]
pub(crate) fn bond_pass<N>(
    lat: &Lattice,
    shear: ShearModel,
    ks: f64,
    u: &[[f64; 3]],
    eps: &[Sym3],
    fit_w: &[f64],
    fit_inv: &[Sym3],
    scratch: &mut Scratch,
    out: &mut [[f64; 3]],
    normal: N,
) where
    N: Fn(usize, &BondKinematics) -> (f64, f64) + Sync,
{
    if shear != ShearModel::MultiBody {
        out.par_iter_mut().enumerate().with_min_len(2048).for_each(|(b, f)| {
            let k = bond_kin(lat, shear, u, eps, b);
            let (fnorm, sc) = normal(b, &k);
            *f = bond_force(&lat.bond_n[b], &k, fnorm, ks, sc);
        });
        return;
    }
    let nb = lat.num_bonds();
    let n = lat.num_particles();
    scratch.q.resize(nb, [0.0; 3]);
    scratch.m.resize(n, [0.0; 9]);
    // Pass 2: normal force now (kept in out), shear force vector in q.
    out.par_iter_mut().zip(scratch.q.par_iter_mut()).enumerate().with_min_len(2048).for_each(|(b, (f, q))| {
        let k = bond_kin(lat, shear, u, eps, b);
        let (fnorm, sc) = normal(b, &k);
        let nrm = &lat.bond_n[b];
        *f = [fnorm * nrm[0], fnorm * nrm[1], fnorm * nrm[2]];
        let s = ks * sc;
        *q = [s * k.us[0], s * k.us[1], s * k.us[2]];
    });
    // Pass 3: T_p = 1/2 sum w sym(q_b dx_b^T) over p's fitted bonds, M_p = T_p B_p^-1.
    let q = &scratch.q;
    scratch.m.par_iter_mut().enumerate().with_min_len(512).for_each(|(p, m)| {
        let mut t = [0.0f64; 6];
        for k in lat.adj(p) {
            let b = lat.adj_bond[k] as usize;
            // dx orientation cancels in q dx^T (q flips with n), so no sign is needed.
            let w = 0.5 * fit_w[b] * lat.bond_len[b];
            if w == 0.0 {
                continue;
            }
            let (qb, nb_) = (&q[b], &lat.bond_n[b]);
            t[0] += w * qb[0] * nb_[0];
            t[1] += w * qb[1] * nb_[1];
            t[2] += w * qb[2] * nb_[2];
            t[3] += w * 0.5 * (qb[1] * nb_[2] + qb[2] * nb_[1]);
            t[4] += w * 0.5 * (qb[0] * nb_[2] + qb[2] * nb_[0]);
            t[5] += w * 0.5 * (qb[0] * nb_[1] + qb[1] * nb_[0]);
        }
        let bi = &fit_inv[p];
        let tm = [[t[0], t[5], t[4]], [t[5], t[1], t[3]], [t[4], t[3], t[2]]];
        let bm = [[bi[0], bi[5], bi[4]], [bi[5], bi[1], bi[3]], [bi[4], bi[3], bi[2]]];
        for r in 0..3 {
            for c in 0..3 {
                m[3 * r + c] = tm[r][0] * bm[0][c] + tm[r][1] * bm[1][c] + tm[r][2] * bm[2][c];
            }
        }
    });
    // Pass 4: shear part of the bond force, w (M_i + M_j) dx_b (w: the bond's fit weight).
    let m = &scratch.m;
    out.par_iter_mut().enumerate().with_min_len(2048).for_each(|(b, f)| {
        let w = fit_w[b];
        if w == 0.0 {
            return;
        }
        let (mi, mj) = (&m[lat.bond_i[b] as usize], &m[lat.bond_j[b] as usize]);
        let l = lat.bond_len[b] * w;
        let nb_ = &lat.bond_n[b];
        for r in 0..3 {
            f[r] += l * ((mi[3 * r] + mj[3 * r]) * nb_[0] + (mi[3 * r + 1] + mj[3 * r + 1]) * nb_[1] + (mi[3 * r + 2] + mj[3 * r + 2]) * nb_[2]);
        }
    });
}

/// Pass 3 gather: total bond force on particle p, summed in the adjacency's fixed order.
#[inline]
fn gather(lat: &Lattice, bond_f: &[[f64; 3]], p: usize) -> [f64; 3] {
    let mut f = [0.0; 3];
    for k in lat.adj(p) {
        let s = lat.adj_sign[k];
        let fb = &bond_f[lat.adj_bond[k] as usize];
        f[0] += s * fb[0];
        f[1] += s * fb[1];
        f[2] += s * fb[2];
    }
    f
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
