//! Per-particle, per-axis prescribed displacements. Every other degree of freedom is free
//! (external forces may act on it).

use crate::error::{check_finite, Error, Result};

/// `Boundary::kind` of a DOF whose prescribed displacement is +0.0 at every time (u0 = +0.0,
/// vel = +-0.0): `value_at` is exactly +0.0 for any finite t.
pub const HELD_AT_ZERO: u8 = 2;

/// Prescription of one degree of freedom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Prescribed {
    /// Free: moves under forces.
    Free,
    /// Held at a fixed displacement (m).
    Value(f64),
    /// Moves at a constant velocity (m/s) from its displacement at the time it was prescribed.
    Velocity(f64),
}

/// Prescriptions of all 3N degrees of freedom, flat (particle-major, axis-minor).
#[derive(Clone, Debug)]
pub struct Boundary {
    /// 0 free, 1 prescribed, 2 prescribed and held at +0.0 for good (`HELD_AT_ZERO`): the
    /// integrator's flat loop needs no `u0`, `vel`, `t0` for those, which in a one-layer plate
    /// are a third of all DOFs (every z).
    pub kind: Vec<u8>,
    /// Displacement at time `t0` (m).
    pub u0: Vec<f64>,
    /// Velocity (m/s); 0 for a fixed value.
    pub vel: Vec<f64>,
    pub t0: Vec<f64>,
}

impl Boundary {
    pub fn new(n: usize) -> Self {
        Boundary {
            kind: vec![0; 3 * n],
            u0: vec![0.0; 3 * n],
            vel: vec![0.0; 3 * n],
            t0: vec![0.0; 3 * n],
        }
    }

    /// Set one DOF. `u_now` is the DOF's current displacement (used by `Velocity`), `t` the time.
    pub fn set(
        &mut self,
        p: usize,
        axis: usize,
        what: Prescribed,
        u_now: f64,
        t: f64,
    ) -> Result<()> {
        if axis > 2 {
            return Err(Error::invalid(format!(
                "axis must be 0, 1 or 2, got {axis}"
            )));
        }
        let k = 3 * p + axis;
        if k >= self.kind.len() {
            return Err(Error::invalid(format!(
                "particle index {p} out of range (n = {})",
                self.kind.len() / 3
            )));
        }
        match what {
            Prescribed::Free => {
                self.kind[k] = 0;
                self.vel[k] = 0.0;
            }
            Prescribed::Value(v) => {
                check_finite("prescribed displacement", v)?;
                self.u0[k] = v;
                self.vel[k] = 0.0;
                self.t0[k] = t;
            }
            Prescribed::Velocity(v) => {
                check_finite("prescribed velocity", v)?;
                self.u0[k] = u_now;
                self.vel[k] = v;
                self.t0[k] = t;
            }
        }
        if what != Prescribed::Free {
            // +0.0 + (+-0.0) x (finite) is +0.0: such a DOF stays at +0.0 exactly.
            self.kind[k] = if self.u0[k].to_bits() == 0 && self.vel[k] == 0.0 {
                HELD_AT_ZERO
            } else {
                1
            };
        }
        Ok(())
    }

    #[inline]
    pub fn is_prescribed(&self, k: usize) -> bool {
        self.kind[k] != 0
    }

    /// Prescribed displacement of DOF k at time t.
    #[inline]
    pub fn value_at(&self, k: usize, t: f64) -> f64 {
        self.u0[k] + self.vel[k] * (t - self.t0[k])
    }

    pub fn count(&self) -> usize {
        self.kind.iter().filter(|&&k| k != 0).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only a DOF whose prescription is +0.0 at every time is marked `HELD_AT_ZERO`: the
    /// integrator then writes +0.0 without evaluating `value_at`.
    #[test]
    fn held_at_zero_only_where_the_value_is_plus_zero_for_good() {
        let mut bc = Boundary::new(2);
        let kind = |bc: &mut Boundary, what, u_now| {
            bc.set(1, 2, what, u_now, 3e-6).unwrap();
            bc.kind[5]
        };
        assert_eq!(kind(&mut bc, Prescribed::Value(0.0), 1.0), HELD_AT_ZERO);
        assert_eq!(bc.value_at(5, 7e-6).to_bits(), 0);
        assert_eq!(kind(&mut bc, Prescribed::Value(-0.0), 0.0), 1);
        assert_eq!(kind(&mut bc, Prescribed::Value(1e-9), 0.0), 1);
        assert_eq!(kind(&mut bc, Prescribed::Velocity(0.0), 0.0), HELD_AT_ZERO);
        assert_eq!(kind(&mut bc, Prescribed::Velocity(0.0), 2e-6), 1);
        assert_eq!(kind(&mut bc, Prescribed::Velocity(-1.0), 0.0), 1);
        assert!((bc.value_at(5, 4e-6) + 1e-6).abs() < 1e-18);
        assert_eq!(kind(&mut bc, Prescribed::Free, 0.0), 0);
        assert_eq!(bc.count(), 0);
    }
}
