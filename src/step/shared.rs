//! The one raw-pointer wrapper of the step's parallel passes.

/// A raw pointer into an array that a parallel pass writes slot by slot: each slot is written
/// by exactly one iteration (a bond's record by the pass over that bond, a particle's entry by
/// the chunk that holds it), so no two threads alias, and the pointer may cross threads.
pub(crate) struct SharedMut<T>(pub *mut T);

impl<T> Clone for SharedMut<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for SharedMut<T> {}

// SAFETY: the passes that hold one write disjoint slots (see the type's doc).
unsafe impl<T> Send for SharedMut<T> {}
unsafe impl<T> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    /// The wrapper of `s`'s first element.
    pub fn of(s: &mut [T]) -> Self {
        SharedMut(s.as_mut_ptr())
    }

    /// Slot `i`.
    /// SAFETY: `i` is in bounds, and no other thread touches slot `i` while the result lives.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)] // disjoint slots, see the type's doc
    pub unsafe fn at(&self, i: usize) -> &mut T {
        &mut *self.0.add(i)
    }
}
