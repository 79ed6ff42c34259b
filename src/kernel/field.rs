//! Where the kernels read and write per-particle fields: the model's particle-major arrays,
//! the kernel's component-major copies (four particles' component in one load), and raw
//! outputs written at disjoint particles by the parallel chunks.

use super::lane::{F4, LANES};

// ---- where the stride kernels read from ------------------------------------------------------

/// A per-particle field the stride kernels read, as `T` (one particle or a lane group).
pub(super) trait Src<T, const N: usize> {
    /// The field at particle q (lanes: q..q + LANES). SAFETY: in bounds.
    unsafe fn get(&self, q: usize) -> [T; N];
}

/// Particle-major storage (the model's own arrays).
#[derive(Clone, Copy)]
pub(super) struct Aos<'a, const N: usize>(pub(super) &'a [[f64; N]]);

impl<const N: usize> Src<f64, N> for Aos<'_, N> {
    #[inline(always)]
    unsafe fn get(&self, q: usize) -> [f64; N] {
        debug_assert!(q < self.0.len());
        *self.0.get_unchecked(q)
    }
}

/// Component-major storage (the kernel's copies), one slice per component.
#[derive(Clone, Copy)]
pub(super) struct Soa<'a, const N: usize>([&'a [f64]; N]);

impl<const N: usize> Src<f64, N> for Soa<'_, N> {
    #[inline(always)]
    unsafe fn get(&self, q: usize) -> [f64; N] {
        std::array::from_fn(|c| {
            debug_assert!(q < self.0[c].len());
            *self.0[c].get_unchecked(q)
        })
    }
}

impl<const N: usize> Src<F4, N> for Soa<'_, N> {
    #[inline(always)]
    unsafe fn get(&self, q: usize) -> [F4; N] {
        std::array::from_fn(|c| F4::load(self.0[c], q))
    }
}

impl<'a, const N: usize> Soa<'a, N> {
    pub(super) fn of(v: &'a [Vec<f64>; N]) -> Self {
        Soa(std::array::from_fn(|c| &v[c][..]))
    }
    /// The field at particle q, checked.
    #[inline(always)]
    pub(super) fn at(&self, q: usize) -> [f64; N] {
        std::array::from_fn(|c| self.0[c][q])
    }
}

/// A per-particle field as the scattered readers (law pass, generic paths) see it: the
/// particle-major copy where the kernel keeps one, else the component-major one.
#[derive(Clone, Copy)]
pub(super) enum Field<'a, const N: usize> {
    Aos(&'a [[f64; N]]),
    Soa(Soa<'a, N>),
}

impl<const N: usize> Field<'_, N> {
    #[inline(always)]
    pub(super) fn at(&self, q: usize) -> [f64; N] {
        match self {
            Field::Aos(a) => a[q],
            Field::Soa(s) => s.at(q),
        }
    }
}

/// Raw particle-major output, written at disjoint particle indices by the parallel chunks
/// (written only by the chunk functions built for a step that keeps the copy).
#[derive(Clone, Copy)]
pub(super) struct AosOut<const N: usize>(pub(super) *mut [f64; N], pub(super) usize);
unsafe impl<const N: usize> Send for AosOut<N> {}
unsafe impl<const N: usize> Sync for AosOut<N> {}

impl<const N: usize> AosOut<N> {
    pub(super) fn of(v: &mut [[f64; N]]) -> Self {
        AosOut(v.as_mut_ptr(), v.len())
    }
    /// SAFETY: q < len, and no other thread writes particle q.
    #[inline(always)]
    pub(super) unsafe fn put(&self, q: usize, x: &[f64; N]) {
        debug_assert!(q < self.1);
        *self.0.add(q) = *x;
    }
    /// SAFETY: q + LANES <= len, and no other thread writes these particles.
    #[inline(always)]
    pub(super) unsafe fn put4(&self, q: usize, x: &[F4; N]) {
        debug_assert!(q + LANES <= self.1);
        // Through memory, so that the compiler does not vectorise the computation along
        // these particle-major stores instead of along the lanes.
        let x = std::hint::black_box(*x);
        for l in 0..LANES {
            *self.0.add(q + l) = std::array::from_fn(|c| x[c].0[l]);
        }
    }
}

/// Raw component-major output, written at disjoint particle indices by the parallel chunks.
#[derive(Clone, Copy)]
pub(super) struct SoaOut<const N: usize>(pub(super) [*mut f64; N], pub(super) usize);
unsafe impl<const N: usize> Send for SoaOut<N> {}
unsafe impl<const N: usize> Sync for SoaOut<N> {}

impl<const N: usize> SoaOut<N> {
    pub(super) fn of(v: &mut [Vec<f64>; N]) -> Self {
        let len = v[0].len();
        assert!(v.iter().all(|x| x.len() == len));
        SoaOut(std::array::from_fn(|c| v[c].as_mut_ptr()), len)
    }
    /// SAFETY: q < len, and no other thread writes particle q.
    #[inline(always)]
    pub(super) unsafe fn put(&self, q: usize, x: &[f64; N]) {
        debug_assert!(q < self.1);
        for (p, x) in self.0.iter().zip(x) {
            *p.add(q) = *x;
        }
    }
    /// SAFETY: q + LANES <= len, and no other thread writes these particles.
    #[inline(always)]
    pub(super) unsafe fn put4(&self, q: usize, x: &[F4; N]) {
        debug_assert!(q + LANES <= self.1);
        for (p, x) in self.0.iter().zip(x) {
            for l in 0..LANES {
                *p.add(q + l) = x.0[l];
            }
        }
    }
}

/// Where a pass writes a per-particle result: the component-major copy always, and the
/// particle-major one too in the chunk functions built for it (`AOS`).
#[derive(Clone, Copy)]
pub(super) struct Out<const N: usize> {
    pub(super) soa: SoaOut<N>,
    pub(super) aos: AosOut<N>,
}

impl<const N: usize> Out<N> {
    /// SAFETY: as `SoaOut::put` (and `AosOut::put` with AOS).
    #[inline(always)]
    pub(super) unsafe fn put<const AOS: bool>(&self, q: usize, x: &[f64; N]) {
        self.soa.put(q, x);
        if AOS {
            self.aos.put(q, x);
        }
    }
    /// SAFETY: as `SoaOut::put4` (and `AosOut::put4` with AOS).
    #[inline(always)]
    pub(super) unsafe fn put4<const AOS: bool>(&self, q: usize, x: &[F4; N]) {
        self.soa.put4(q, x);
        if AOS {
            self.aos.put4(q, x);
        }
    }
}
