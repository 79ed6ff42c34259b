//! The number type of the stride kernels: one particle (`f64`) or four consecutive particles
//! (`F4`, one lane each). Both run the same generic code, so each lane performs exactly the
//! scalar operations in the scalar order (no fused multiply-add, no reassociation): a particle's
//! result does not depend on which of the two computed it, and the step stays bit-identical
//! for any thread count and against the scalar kernel.

use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// Arithmetic of the stride kernels.
pub(crate) trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
{
    fn splat(x: f64) -> Self;
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
}

/// Four particles, one per lane (compiled to one AVX register, or two SSE2 ones).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct F4(pub [f64; 4]);

/// Particles a lane group covers.
pub(crate) const LANES: usize = 4;

impl F4 {
    /// s[q..q + 4]. SAFETY: q + 4 <= s.len().
    #[inline(always)]
    pub unsafe fn load(s: &[f64], q: usize) -> F4 {
        debug_assert!(q + LANES <= s.len());
        let p = s.as_ptr().add(q);
        F4([*p, *p.add(1), *p.add(2), *p.add(3)])
    }
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                let (a, b) = (self.0, o.0);
                F4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        let a = self.0;
        F4([-a[0], -a[1], -a[2], -a[3]])
    }
}

impl AddAssign for F4 {
    #[inline(always)]
    fn add_assign(&mut self, o: F4) {
        *self = *self + o;
    }
}

impl SubAssign for F4 {
    #[inline(always)]
    fn sub_assign(&mut self, o: F4) {
        *self = *self - o;
    }
}

impl Lane for F4 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        F4([x; 4])
    }
}
