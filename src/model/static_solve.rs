//! The static preload of a `Model`: static equilibrium of the linear lattice by
//! Jacobi-preconditioned conjugate gradients, matrix-free through `internal_forces_of`.

use super::{chunked_sum, Model};
use crate::error::{check_positive, Error, Result};
use crate::springs::ShearModel;

/// Result of a static solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveInfo {
    pub iterations: usize,
    /// Euclidean norm of the out-of-balance force on the free DOFs (N).
    pub residual: f64,
    /// The same relative to the norm of the internal forces at the solution.
    pub relative_residual: f64,
}

/// Err(Numerical) when the residual or the force scale is NaN or Inf: the forces of the
/// current displacements, prescriptions or external forces overflow, and no comparison with
/// the tolerance means anything (NaN would end the iteration as if converged).
fn check_finite_residual(res: f64, fscale: f64, iters: usize) -> Result<()> {
    if res.is_finite() && fscale.is_finite() {
        Ok(())
    } else {
        Err(Error::numerical(format!(
            "static solve: the residual is not finite after {iters} iterations (|r| = {res:e} N, \
             force scale {fscale:e} N): the displacements, prescribed values or external forces \
             give non-finite forces"
        )))
    }
}

impl Model {
    /// Static equilibrium of the linear lattice under the current prescriptions and external
    /// forces: preconditioned conjugate gradients (Jacobi), matrix-free, on the free DOFs, from the
    /// current displacements as the initial guess, until |residual| <= tol x (|internal force| +
    /// |external force|). Broken bonds count as open (no contact). Velocities are set to the
    /// prescribed ones (zero elsewhere). Err(Numerical) when it does not converge in `max_iter`, or when the residual is NaN or Inf
    /// (the model keeps its displacements then, but for the prescribed DOFs set to their values).
    /// The conjugate-gradient method needs a symmetric stiffness: the default energy-consistent
    /// multi-body and the two-body springs have one; the literal multi-body form does not, and is
    /// refused.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // !(pkp > 0) refuses NaN too
    pub fn static_solve(&mut self, tol: f64, max_iter: usize) -> Result<SolveInfo> {
        check_positive("tolerance", tol)?;
        if self.shear == ShearModel::MultiBodyLiteral {
            return Err(Error::state(
                "static solve needs a symmetric stiffness; the literal multi-body spring has none (use MultiBody)",
            ));
        }
        // The solve sets the displacements and velocities: a step refused after a failure is
        // allowed again.
        self.state_changed();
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
        // In the model's pool (not rayon's global one, whose threads a lattice cannot join).
        let pool = std::sync::Arc::clone(&self.pool);
        let dot = |a: &[[f64; 3]], b: &[[f64; 3]]| {
            pool.install(|| {
                chunked_sum(a.len(), |k| {
                    a[k][0] * b[k][0] + a[k][1] * b[k][1] + a[k][2] * b[k][2]
                })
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
        let scale0 = residual(self, &x, &mut fbuf, &mut r);
        let mut fscale = scale0.max(1e-300);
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
        check_finite_residual(res, scale0, iters)?;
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
                let scale = residual(self, &x, &mut fbuf, &mut r);
                res = dot(&r, &r).sqrt();
                check_finite_residual(res, scale, iters)?;
                fscale = scale.max(1e-300);
                precond(&r, &mut z);
                rz = dot(&r, &z);
            }
            check_finite_residual(res, fscale, iters)?;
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
}
