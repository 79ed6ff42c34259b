//! Explicit central-difference time stepping (Eqs. 9-10): the update of one step over fixed
//! chunks of particles (`Integrate`, with its flat loop `FlatChunk`), the damping of a free
//! DOF, the payback damping of created energy, and the critical time step.

use super::kernel::{ForceBuf, CHUNK};
use super::shared::SharedMut;
use crate::boundary::{Boundary, HELD_AT_ZERO};
use crate::error::{check_finite, Error, Result};
use crate::lattice::Lattice;
use rayon::prelude::*;

/// Optional damping. Both default to zero (undamped, energy-conserving dynamics).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Damping {
    /// Mass-proportional damping coefficient c (1/s): force -c m v.
    pub mass_proportional: f64,
    /// Cundall local damping alpha in [0, 1): force -alpha |F| sign(v), per component.
    pub local: f64,
}

impl Damping {
    pub fn validate(&self) -> Result<()> {
        check_finite("mass-proportional damping", self.mass_proportional)?;
        check_finite("local damping", self.local)?;
        if self.mass_proportional < 0.0 {
            return Err(Error::invalid("mass-proportional damping must be >= 0"));
        }
        if !(0.0..1.0).contains(&self.local) {
            return Err(Error::invalid(format!(
                "local damping must lie in [0, 1), got {}",
                self.local
            )));
        }
        Ok(())
    }
}

/// Critical time step 2 / omega_max with omega_max^2 bounded by a Gershgorin-type bound on the
/// lattice stiffness: omega_max^2 <= max_p 2 sum_{bonds of p} (k_n + |k_s|) / m.
///
/// For normal and two-body shear springs this is a rigorous upper bound (each bond adds a 3x3
/// block of norm <= k_n + |k_s| at both ends). For the multi-body shear spring it is checked
/// against the power-iterated largest eigenvalue of the assembled operator in the tests.
pub fn critical_dt(lat: &Lattice, kn: f64, ks: f64, mass: f64) -> f64 {
    let max_bonds = (0..lat.num_particles())
        .map(|p| lat.adj(p).len())
        .max()
        .unwrap_or(0);
    if max_bonds == 0 {
        return f64::INFINITY;
    }
    let lambda = 2.0 * max_bonds as f64 * (kn + ks.abs()) / mass;
    2.0 / lambda.sqrt()
}

/// Update one free degree of freedom over one step.
/// `f` is the total force on it at t_n, `v` the velocity at t_{n-1/2}; returns v at t_{n+1/2}.
#[inline]
pub fn free_velocity(v: f64, f: f64, inv_mass: f64, dt: f64, damping: &Damping) -> f64 {
    let mut f = f;
    if damping.local > 0.0 && v != 0.0 {
        f -= damping.local * f.abs() * v.signum();
    }
    if damping.mass_proportional > 0.0 {
        let h = 0.5 * damping.mass_proportional * dt;
        ((1.0 - h) * v + dt * f * inv_mass) / (1.0 + h)
    } else {
        v + dt * f * inv_mass
    }
}

/// The energy payback's damping (`Model::set_energy_payback`): where a step reads the
/// particles' debts (J) and writes what each paid (J; each chunk of the integrator writes only
/// its own particles' entries).
pub(crate) struct Payback<'a> {
    pub lat: &'a Lattice,
    pub debt: &'a [f64],
    pub paid: SharedMut<f64>,
}

impl Payback<'_> {
    /// Payback damping force on particle p (N) from the velocities v at t_{n-1/2}: -c m
    /// (v_p - v_nbr), with c such that its power on v_p removes p's debt in this step, at
    /// most c dt = 1/2; zero without debt or where p moves with its neighbours.
    #[inline]
    pub(crate) fn force(&self, p: usize, v: &[[f64; 3]], mass: f64, dt: f64) -> [f64; 3] {
        let d = self.debt[p];
        if d <= 0.0 {
            return [0.0; 3];
        }
        let r = self.lat.adj(p);
        if r.is_empty() {
            return [0.0; 3];
        }
        let mut vm = [0.0; 3];
        for k in r.clone() {
            let o = &v[self.lat.adj_other[k] as usize];
            for a in 0..3 {
                vm[a] += o[a];
            }
        }
        let inv = 1.0 / r.len() as f64;
        let vp = &v[p];
        let rel = [
            vp[0] - vm[0] * inv,
            vp[1] - vm[1] * inv,
            vp[2] - vm[2] * inv,
        ];
        let pw = rel[0] * vp[0] + rel[1] * vp[1] + rel[2] * vp[2];
        // (NaN included: no damping then.)
        if pw.is_nan() || pw <= 0.0 {
            return [0.0; 3];
        }
        let c = (d / (mass * pw * dt)).min(0.5 / dt);
        [-c * mass * rel[0], -c * mass * rel[1], -c * mass * rel[2]]
    }
}

/// The central-difference update of one step (prescribed DOFs follow their path, free DOFs
/// their force), with the work of supports, external forces and damping.
pub(crate) struct Integrate<'a> {
    pub bc: &'a Boundary,
    pub f_ext: &'a [[f64; 3]],
    /// Every entry of `f_ext` is +0.0.
    pub f_ext_zero: bool,
    /// Take the flat loop when undamped and without external forces.
    pub fast: bool,
    /// Its AVX2 build (where the CPU has it; the same arithmetic).
    pub avx2: bool,
    pub mass: f64,
    pub dt: f64,
    pub t: f64,
    pub limit: f64,
    pub damping: Damping,
    /// The energy payback's debts (`Model::set_energy_payback`).
    pub payback: Option<Payback<'a>>,
    /// The chunks this call steps (all of them, but on a distributed lattice: the rank's own,
    /// `crate::dist`); the others' u_new, v_new and paid are left as they are and their work
    /// is zero.
    pub chunks: std::ops::Range<usize>,
}

impl Integrate<'_> {
    /// One step from displacements `u` into `u_new` (so every force reads the old
    /// neighbours) and from velocities `v` into `v_new` (the caller swaps both in, so the old
    /// v becomes v_prev without a copy);
    /// `force(first, len, out)` writes the internal forces of particles first..first + len
    /// (one chunk), component-major, into `out`. Returns per chunk (external work, damping
    /// work, unstable).
    pub fn run<F>(
        &self,
        u: &[[f64; 3]],
        u_new: &mut [[f64; 3]],
        v: &[[f64; 3]],
        v_new: &mut [[f64; 3]],
        force: F,
    ) -> Vec<(f64, f64, f64, bool)>
    where
        F: Fn(usize, usize, &mut ForceBuf) + Sync,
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
        let own = self.chunks.clone();
        u_new
            .par_chunks_mut(CHUNK)
            .zip(v.par_chunks(CHUNK))
            .zip(v_new.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((unc, vc), vnc))| {
                if !own.contains(&c) {
                    return (0.0, 0.0, 0.0, false);
                }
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
                            unsafe { *pb.paid.at(p) = 0.0 };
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
                        unsafe { *pb.paid.at(p) = paid };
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
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // !(d <= limit) is also true for NaN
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

#[cfg(test)]
mod tests {
    use super::{Payback, SharedMut};
    use crate::lattice::Lattice;

    /// The payback force's power on the particle's own velocity removes exactly its debt in
    /// one step (below the cap), it acts against the velocity relative to the neighbours'
    /// mean (none for rigid motion, none without debt), and the cap c dt = 1/2 holds.
    #[test]
    fn payback_force_removes_the_debt_against_the_neighbours_motion() {
        let lat = Lattice::new_box(3, 3, 3, 1e-4).unwrap();
        let n = lat.num_particles();
        let p = 13; // the centre particle: all 18 neighbours
        assert_eq!(lat.adj(p).len(), 18);
        let (mass, dt) = (1.18e-9, 1e-8);
        let mut v = vec![[2.0, -1.0, 0.5]; n];
        let mut debt = vec![0.0; n];
        let mut paid = vec![0.0; n];
        let force = |v: &[[f64; 3]], debt: &[f64], paid: &mut [f64]| {
            let pb = Payback {
                lat: &lat,
                debt,
                paid: SharedMut::of(paid),
            };
            pb.force(p, v, mass, dt)
        };
        // Rigid motion, or no debt: no force.
        debt[p] = 1e-12;
        assert_eq!(force(&v, &debt, &mut paid), [0.0; 3]);
        v[p] = [3.0, -1.0, 0.5];
        debt[p] = 0.0;
        assert_eq!(force(&v, &debt, &mut paid), [0.0; 3]);
        // A small debt: -f . v_p dt is the debt, f opposes v_p - v_nbr (here +x).
        let rel = 1.0; // v_p - v_nbr in x, m/s
        let cap = 0.5 / dt * mass * rel * v[p][0] * dt; // the most one step can pay
        debt[p] = 0.01 * cap;
        let f = force(&v, &debt, &mut paid);
        let power = f[0] * v[p][0] + f[1] * v[p][1] + f[2] * v[p][2];
        assert!(
            (-power * dt - debt[p]).abs() < 1e-12 * debt[p],
            "{power} {}",
            debt[p]
        );
        assert!(f[0] < 0.0 && f[1] == 0.0 && f[2] == 0.0, "{f:?}");
        // A large debt: capped at c dt = 1/2, the force -1/2 m (v_p - v_nbr) / dt.
        debt[p] = 100.0 * cap;
        let f = force(&v, &debt, &mut paid);
        assert!(
            (f[0] + 0.5 * mass * rel / dt).abs() < 1e-12 * (0.5 * mass / dt),
            "{f:?}"
        );
    }
}
