//! A seeded perturbation of the preloaded plate (`PmmaConfig::perturbation`).

use crate::error::{Error, Result};
use crate::model::Model;

/// A seeded perturbation of the preloaded plate's displacements, to measure how far a run's
/// result depends on its initial state. Runs with every bond breakable at 0.16 mm are chaotic
/// (docs/validation.md): one run is one draw, and an ensemble of seeds
/// gives its mean and scatter at one time step. Each displacement component of every particle
/// off the loaded rows moves by `amplitude` times a number drawn uniformly from [-1, 1) by a
/// hash of (seed, particle, axis), so a seed gives the same plate at any thread count; z is
/// left alone in a one-layer plate (held in its plane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    /// Any value; two seeds give independent draws.
    pub seed: u64,
    /// Largest displacement added (m): finite, at least 0 and at most 1 % of the spacing (a
    /// perturbation, not a new state; 1e-9 of the spacing is plenty to change a chaotic run).
    pub amplitude: f64,
}

impl Perturbation {
    /// The number in [-1, 1) for one (particle, axis): SplitMix64 of the seed and the index,
    /// a stateless hash so that draws need no order.
    fn draw(&self, particle: usize, axis: usize) -> f64 {
        let mut z = self.seed.wrapping_add(
            0x9E37_79B9_7F4A_7C15u64.wrapping_mul(3 * particle as u64 + axis as u64 + 1),
        );
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // The top 53 bits as a fraction in [0, 1), mapped to [-1, 1).
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    pub(super) fn check(&self, spacing: f64) -> Result<()> {
        if !(self.amplitude.is_finite()
            && self.amplitude >= 0.0
            && self.amplitude <= 0.01 * spacing)
        {
            return Err(Error::invalid(format!(
                "perturbation amplitude must lie in [0, 0.01 spacing] = [0, {} m], got {}",
                0.01 * spacing,
                self.amplitude
            )));
        }
        Ok(())
    }

    /// Add the perturbation to `m`'s displacements, leaving the particles of the loaded rows
    /// (`loaded`) as they are.
    pub(super) fn apply(&self, m: &mut Model, loaded: &[bool], layers: usize) -> Result<()> {
        let axes = if layers > 1 { 3 } else { 2 };
        let mut u = m.displacements().to_vec();
        for (p, up) in u.iter_mut().enumerate() {
            if loaded[p] {
                continue;
            }
            for (a, ua) in up.iter_mut().enumerate().take(axes) {
                *ua += self.amplitude * self.draw(p, a);
            }
        }
        m.set_displacements(&u)
    }
}

#[cfg(test)]
mod tests {
    use super::Perturbation;
    use crate::law::LawKind;
    use crate::pmma::{build, PmmaConfig};

    /// The draws are uniform on [-1, 1) (mean, variance 1/3, range), independent between
    /// seeds and axes; `apply` moves every free particle by at most the amplitude and leaves
    /// the loaded rows and, in one layer, z alone; `check` keeps it a perturbation.
    #[test]
    fn the_perturbation_is_uniform_bounded_and_spares_the_loaded_rows() {
        let p = Perturbation {
            seed: 7,
            amplitude: 1e-13,
        };
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|i| p.draw(i, 1)).collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| v * v).sum::<f64>() / n as f64 - mean * mean;
        assert!(x.iter().all(|v| (-1.0..1.0).contains(v)));
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0 / 3.0).abs() < 0.01, "variance {var}");
        let q = Perturbation { seed: 8, ..p };
        let corr = |f: &dyn Fn(usize) -> f64| (0..n).map(|i| x[i] * f(i)).sum::<f64>() / n as f64;
        assert!(corr(&|i| q.draw(i, 1)).abs() < 0.01, "seeds 7 and 8");
        assert!(corr(&|i| p.draw(i, 0)).abs() < 0.01, "axes 0 and 1");

        let mut cfg = PmmaConfig::paper(LawKind::RdF, 1e-4);
        (cfg.length, cfg.height, cfg.crack_length, cfg.layers) = (2e-3, 1e-3, 0.5e-3, 1);
        let (mut m, _) = build(&cfg).unwrap();
        let before = m.displacements().to_vec();
        let mut loaded = vec![false; m.num_particles()];
        for q in m.lattice().face(1, true) {
            loaded[q] = true;
        }
        p.apply(&mut m, &loaded, 1).unwrap();
        let mut largest: f64 = 0.0;
        for (k, (a, b)) in before.iter().zip(m.displacements()).enumerate() {
            if loaded[k] {
                assert_eq!(a, b, "loaded particle {k}");
                continue;
            }
            assert_eq!(a[2], b[2], "z of particle {k} in one layer");
            for ax in 0..2 {
                let du = (b[ax] - a[ax]).abs();
                assert!(
                    du <= 1e-13 * (1.0 + 1e-9) && du > 0.0,
                    "particle {k} axis {ax}: {du}"
                );
                largest = largest.max(du);
            }
        }
        assert!(largest > 0.9e-13, "{largest}");

        for bad in [-1e-13, f64::NAN, 1.01e-6] {
            cfg.perturbation = Some(Perturbation {
                seed: 1,
                amplitude: bad,
            });
            let e = build(&cfg).err().expect("refused");
            assert!(e.to_string().contains("perturbation amplitude"), "{e}");
        }
        cfg.perturbation = Some(Perturbation {
            seed: 1,
            amplitude: 1e-6,
        });
        assert!(build(&cfg).is_ok(), "1 % of the spacing is allowed");
    }
}
