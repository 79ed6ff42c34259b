//! Explicit central-difference time stepping (Eqs. 9-10), damping, and the critical time step.

use crate::error::{check_finite, Error, Result};
use crate::lattice::Lattice;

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
/// particles' debts (J) and writes what each paid (J).
pub(crate) struct Payback<'a> {
    pub lat: &'a Lattice,
    pub debt: &'a [f64],
    pub paid: PaidPtr,
}

#[derive(Clone, Copy)]
pub(crate) struct PaidPtr(pub *mut f64);
// SAFETY: each chunk of the integrator writes only its own particles' entries.
unsafe impl Send for PaidPtr {}
unsafe impl Sync for PaidPtr {}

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

#[cfg(test)]
mod tests {
    use super::{PaidPtr, Payback};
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
                paid: PaidPtr(paid.as_mut_ptr()),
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
