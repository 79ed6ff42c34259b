//! Where the kernels read and write per-particle fields: the model's particle-major arrays,
//! the kernel's component-major copies (four particles' component in one load), and raw
//! outputs written at disjoint particles by the parallel chunks.

use super::lane::{F4, LANES};
use crate::step::shared::SharedMut;

// ---- component-major storage ------------------------------------------------------------------

/// Bytes in which the L1 cache repeats its sets (64 sets of 64-byte lines).
const SET_SPAN: usize = 4096;
/// Spare entries per component, to place its start anywhere in a `SET_SPAN`.
const SLACK: usize = SET_SPAN / 8;

/// N per-particle components, component-major, in one buffer, the start of component c
/// placed `line0 + 2 c` cache lines into a 4 KiB span. The stride kernels read each
/// component at up to nine rows of neighbours at once; when every array starts at the same
/// offset in 4 KiB, and the layer stride of the lattice is a multiple of 4 KiB (320 x 160
/// particles a layer: 100 pages), those rows of every component fall in the same L1 sets,
/// more lines than the cache has ways, and the step slows down (docs/performance.md). Skewed
/// starts spread them over the sets. Only addresses move: the values, and so every result,
/// are the same.
pub(super) struct Comps<const N: usize> {
    buf: Vec<f64>,
    start: [usize; N],
    n: usize,
    /// The first component's cache line in the 4 KiB span (distinct per field).
    line0: usize,
}

impl<const N: usize> Comps<N> {
    pub(super) const fn new(line0: usize) -> Self {
        Comps {
            buf: Vec::new(),
            start: [0; N],
            n: 0,
            line0,
        }
    }

    /// n entries per component (zero where new).
    pub(super) fn resize(&mut self, n: usize) {
        if n == self.n && !self.buf.is_empty() {
            return;
        }
        let old: Vec<Vec<f64>> = (0..N).map(|c| self.comp(c).to_vec()).collect();
        self.buf = vec![0.0; N * (n + SLACK)];
        let addr = self.buf.as_ptr() as usize;
        for (c, old) in old.iter().enumerate() {
            let region = c * (n + SLACK);
            let want = ((self.line0 + 2 * c) * 64) % SET_SPAN;
            let at = (addr + 8 * region) % SET_SPAN;
            // Vec<f64> is 8-byte aligned, so the gap is whole entries, fewer than SLACK.
            self.start[c] = region + ((want + SET_SPAN - at) % SET_SPAN) / 8;
            let keep = old.len().min(n);
            self.buf[self.start[c]..self.start[c] + keep].copy_from_slice(&old[..keep]);
        }
        self.n = n;
    }

    /// The buffer seen as `len` particle-major rows (its first N x len values), for a user
    /// that holds it between the kernel's passes (`Kernel::eps_scratch`).
    pub(super) fn rows(&self) -> &[[f64; N]] {
        assert!(self.buf.len() >= N * self.n);
        // SAFETY: [f64; N] has the alignment of f64, and the buffer holds N x n values.
        unsafe { std::slice::from_raw_parts(self.buf.as_ptr() as *const [f64; N], self.n) }
    }

    /// `rows`, mutable.
    pub(super) fn rows_mut(&mut self) -> &mut [[f64; N]] {
        assert!(self.buf.len() >= N * self.n);
        // SAFETY: as `rows`; the borrow of self is exclusive.
        unsafe { std::slice::from_raw_parts_mut(self.buf.as_mut_ptr() as *mut [f64; N], self.n) }
    }

    /// Entries per component.
    pub(super) fn len(&self) -> usize {
        self.n
    }

    /// Component c.
    pub(super) fn comp(&self, c: usize) -> &[f64] {
        if self.buf.is_empty() {
            return &[];
        }
        &self.buf[self.start[c]..self.start[c] + self.n]
    }

    /// Bytes held.
    pub(super) fn bytes(&self) -> usize {
        self.buf.capacity() * 8
    }
}

impl<const N: usize> Default for Comps<N> {
    fn default() -> Self {
        Comps::new(0)
    }
}

impl<const N: usize> Clone for Comps<N> {
    /// A copy with its own skewed starts (a moved buffer would lose them).
    fn clone(&self) -> Self {
        let mut c = Comps::new(self.line0);
        c.resize(self.n);
        for (k, &s) in self.start.iter().enumerate() {
            let at = c.start[k];
            c.buf[at..at + c.n].copy_from_slice(&self.buf[s..s + self.n]);
        }
        c
    }
}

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
    pub(super) fn of(v: &'a Comps<N>) -> Self {
        Soa(std::array::from_fn(|c| v.comp(c)))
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
pub(super) struct AosOut<const N: usize>(pub(super) SharedMut<[f64; N]>, pub(super) usize);

impl<const N: usize> AosOut<N> {
    pub(super) fn of(v: &mut [[f64; N]]) -> Self {
        AosOut(SharedMut::of(v), v.len())
    }
    /// SAFETY: q < len, and no other thread writes particle q.
    #[inline(always)]
    pub(super) unsafe fn put(&self, q: usize, x: &[f64; N]) {
        debug_assert!(q < self.1);
        *self.0 .0.add(q) = *x;
    }
    /// SAFETY: q + LANES <= len, and no other thread writes these particles.
    #[inline(always)]
    pub(super) unsafe fn put4(&self, q: usize, x: &[F4; N]) {
        debug_assert!(q + LANES <= self.1);
        // Through memory, so that the compiler does not vectorise the computation along
        // these particle-major stores instead of along the lanes.
        let x = std::hint::black_box(*x);
        for l in 0..LANES {
            *self.0 .0.add(q + l) = std::array::from_fn(|c| x[c].0[l]);
        }
    }
}

/// Raw component-major output, written at disjoint particle indices by the parallel chunks.
#[derive(Clone, Copy)]
pub(super) struct SoaOut<const N: usize>(pub(super) [SharedMut<f64>; N], pub(super) usize);

impl<const N: usize> SoaOut<N> {
    pub(super) fn of(v: &mut Comps<N>) -> Self {
        let (n, start) = (v.n, v.start);
        let base = v.buf.as_mut_ptr();
        // SAFETY: each component's n entries lie inside the buffer (`Comps::resize`).
        SoaOut(
            std::array::from_fn(|c| SharedMut(unsafe { base.add(start[c]) })),
            n,
        )
    }
    /// SAFETY: q < len, and no other thread writes particle q.
    #[inline(always)]
    pub(super) unsafe fn put(&self, q: usize, x: &[f64; N]) {
        debug_assert!(q < self.1);
        for (p, x) in self.0.iter().zip(x) {
            *p.0.add(q) = *x;
        }
    }
    /// SAFETY: q + LANES <= len, and no other thread writes these particles.
    #[inline(always)]
    pub(super) unsafe fn put4(&self, q: usize, x: &[F4; N]) {
        debug_assert!(q + LANES <= self.1);
        for (p, x) in self.0.iter().zip(x) {
            for l in 0..LANES {
                *p.0.add(q + l) = x.0[l];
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comps_start_each_component_on_its_own_cache_line_and_keep_values() {
        let mut f: Comps<9> = Comps::new(32);
        f.resize(51_200);
        let lines: Vec<usize> = (0..9)
            .map(|c| (f.comp(c).as_ptr() as usize % SET_SPAN) / 64)
            .collect();
        assert_eq!(lines, [32, 34, 36, 38, 40, 42, 44, 46, 48]);
        assert!((0..9).all(|c| (f.comp(c).as_ptr() as usize).is_multiple_of(64)));
        let out = SoaOut::of(&mut f);
        for c in 0..9 {
            // SAFETY: in bounds, one thread.
            unsafe { *out.0[c].0.add(51_199) = c as f64 + 0.5 };
        }
        let g = f.clone();
        f.resize(60_000);
        for c in 0..9 {
            assert_eq!(g.comp(c)[51_199], c as f64 + 0.5);
            assert_eq!(f.comp(c)[51_199], c as f64 + 0.5);
            assert_eq!(f.comp(c)[59_999], 0.0);
            assert_eq!((g.comp(c).as_ptr() as usize % SET_SPAN) / 64, 32 + 2 * c);
        }
        assert_eq!((f.len(), g.len()), (60_000, 51_200));
    }
}
