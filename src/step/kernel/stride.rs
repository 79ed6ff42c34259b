//! The stride kernels of plain particles (box lattice, neighbours by stride, directions as
//! compile-time constants), generic over the number type: one particle (`f64`) or a lane group
//! (`F4`), the same operations either way.

use super::field::Src;
use super::lane::Lane;
use super::FitClass;
use crate::strain::Sym3;

// ---- compile-time direction algebra --------------------------------------------------------
// Accumulators start at -0.0 (x + -0.0 == x exactly, so the compiler drops the add) and every
// term of a zero direction component is skipped at compile time.

/// 1 / |c|^2 of an integer lattice direction.
#[inline(always)]
const fn inv_len2(x: i32, y: i32, z: i32) -> f64 {
    if x * x + y * y + z * z == 1 {
        1.0
    } else {
        0.5
    }
}

#[inline(always)]
fn c<T: Lane>(x: i32) -> T {
    T::splat(x as f64)
}

#[inline(always)]
fn dot_c<T: Lane, const X: i32, const Y: i32, const Z: i32>(v: &[T; 3]) -> T {
    let mut s = T::splat(-0.0);
    if X != 0 {
        s += c::<T>(X) * v[0];
    }
    if Y != 0 {
        s += c::<T>(Y) * v[1];
    }
    if Z != 0 {
        s += c::<T>(Z) * v[2];
    }
    s
}

/// Row-major 3x3 times c.
#[inline(always)]
fn mat_c<T: Lane, const X: i32, const Y: i32, const Z: i32>(m: &[T; 9]) -> [T; 3] {
    let mut v = [T::splat(-0.0); 3];
    for r in 0..3 {
        if X != 0 {
            v[r] += c::<T>(X) * m[3 * r];
        }
        if Y != 0 {
            v[r] += c::<T>(Y) * m[3 * r + 1];
        }
        if Z != 0 {
            v[r] += c::<T>(Z) * m[3 * r + 2];
        }
    }
    v
}

/// Strain pass term: a += (u_o - u_p) c^T (the factor d is applied once per particle).
#[inline(always)]
fn strain_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(a: &mut [[T; 3]; 3], du: &[T; 3]) {
    for r in 0..3 {
        if X != 0 {
            a[r][0] += c::<T>(X) * du[r];
        }
        if Y != 0 {
            a[r][1] += c::<T>(Y) * du[r];
        }
        if Z != 0 {
            a[r][2] += c::<T>(Z) * du[r];
        }
    }
}

/// Shear-stress pass term: t += S_c(es) = sym(h' c^T), h' = P_c (es c) the part of es c normal
/// to c, es = eps_p + eps_o (the factor k_s d^2 / 4 is applied once per particle). In closed
/// form, so the exact cancellations of P_c cost nothing: for an axis c = +-e_a,
/// S = eps_ab / 2 on the off-diagonals ab (b != a); for a face diagonal c = s_a e_a + s_b e_b
/// (third axis g, r = s_a s_b), S_aa = -S_bb = (eps_aa - eps_bb) / 2,
/// S_ag = (eps_ga + r eps_gb) / 2, S_bg = r S_ag, and 0 elsewhere. S_c = S_-c.
#[inline(always)]
fn stress_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(t: &mut [T; 6], es: &[T; 6]) {
    // Sym3 index of the diagonal of axis a and of the off-diagonal of axes (a, b).
    const fn diag(a: usize) -> usize {
        a
    }
    const fn off(a: usize, b: usize) -> usize {
        // [xx, yy, zz, yz, xz, xy]
        3 + (3 - a - b)
    }
    let half = T::splat(0.5);
    let cc = [X, Y, Z];
    let nz = (X != 0) as usize + (Y != 0) as usize + (Z != 0) as usize;
    if nz == 1 {
        let a = if X != 0 {
            0
        } else if Y != 0 {
            1
        } else {
            2
        };
        for b in 0..3 {
            if b != a {
                t[off(a, b)] += half * es[off(a, b)];
            }
        }
    } else {
        let g = if X == 0 {
            0
        } else if Y == 0 {
            1
        } else {
            2
        };
        let (a, b) = match g {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let r = T::splat((cc[a] * cc[b]) as f64);
        let delta = half * (es[diag(a)] - es[diag(b)]);
        t[diag(a)] += delta;
        t[diag(b)] -= delta;
        let sag = half * (es[off(g, a)] + r * es[off(g, b)]);
        t[off(a, g)] += sag;
        t[off(b, g)] += r * sag;
    }
}

/// Force pass term of a single neighbour: the multi-body part gm += M_o c (times d later),
/// and the direction sum cs += c of the M_p term (a pair's c and -c cancel).
#[inline(always)]
fn force_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(
    gm: &mut [T; 3],
    cs: &mut [i32; 3],
    mo: &[T; 9],
) {
    let v = mat_c::<T, X, Y, Z>(mo);
    for r in 0..3 {
        gm[r] += v[r];
    }
    cs[0] += X;
    cs[1] += Y;
    cs[2] += Z;
}

/// Normal force term gn += (du . c) c / |c|^2 (times k_n in the force pass), summed in the
/// strain pass from the same neighbours.
#[inline(always)]
fn normal_dir<T: Lane, const X: i32, const Y: i32, const Z: i32>(gn: &mut [T; 3], du: &[T; 3]) {
    let s = dot_c::<T, X, Y, Z>(du) * T::splat(inv_len2(X, Y, Z));
    if X != 0 {
        gn[0] += c::<T>(X) * s;
    }
    if Y != 0 {
        gn[1] += c::<T>(Y) * s;
    }
    if Z != 0 {
        gn[2] += c::<T>(Z) * s;
    }
}

/// Force pass term of an opposite pair p + c, p - c: M_+ c - M_- c.
#[inline(always)]
fn force_pair<T: Lane, const X: i32, const Y: i32, const Z: i32>(
    gm: &mut [T; 3],
    ma: &[T; 9],
    mb: &[T; 9],
) {
    let (va, vb) = (mat_c::<T, X, Y, Z>(ma), mat_c::<T, X, Y, Z>(mb));
    for r in 0..3 {
        gm[r] += va[r] - vb[r];
    }
}

/// Calls `$m!(k, x, y, z)` for the 9 forward directions c = dir(k); dir(k + 9) = -c.
macro_rules! each_pair {
    ($m:ident) => {
        $m!(0, 1, 0, 0);
        $m!(1, 0, 1, 0);
        $m!(2, 0, 0, 1);
        $m!(3, 1, 1, 0);
        $m!(4, -1, 1, 0);
        $m!(5, 1, 0, 1);
        $m!(6, -1, 0, 1);
        $m!(7, 0, 1, 1);
        $m!(8, 0, -1, 1);
    };
}

/// The full 3x3 of a symmetric [xx, yy, zz, yz, xz, xy].
#[inline(always)]
fn sym_full<T: Lane>(s: &[T; 6]) -> [[T; 3]; 3] {
    [[s[0], s[5], s[4]], [s[5], s[1], s[3]], [s[4], s[3], s[2]]]
}

/// a s for a 3x3 `a` and a symmetric `s` (as `strain::times_sym`, term for term).
#[inline(always)]
fn times_sym<T: Lane>(a: &[[T; 3]; 3], s: &Sym3) -> [[T; 3]; 3] {
    // Written out rather than `s.map(T::splat)`: whether `array::map` is inlined into the
    // chunk loops depends on how the crate is split into codegen units, and the step is
    // slower where it is not (docs/performance.md).
    let b = sym_full(&[
        T::splat(s[0]),
        T::splat(s[1]),
        T::splat(s[2]),
        T::splat(s[3]),
        T::splat(s[4]),
        T::splat(s[5]),
    ]);
    let mut g = [[T::splat(0.0); 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            g[r][c] = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
        }
    }
    g
}

/// Symmetric part of a 3x3 (as `strain::sym_part`).
#[inline(always)]
fn sym_part<T: Lane>(g: &[[T; 3]; 3]) -> [T; 6] {
    let half = T::splat(0.5);
    [
        g[0][0],
        g[1][1],
        g[2][2],
        half * (g[1][2] + g[2][1]),
        half * (g[0][2] + g[2][0]),
        half * (g[0][1] + g[1][0]),
    ]
}

/// M = T B^-1 (row-major) for symmetric T and B^-1.
#[inline(always)]
pub(super) fn m_of<T: Lane>(t: &[T; 6], bi: &Sym3) -> [T; 9] {
    let m = times_sym(&sym_full(t), bi);
    [
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    ]
}

#[inline(always)]
pub(super) fn sub<T: Lane>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn add6<T: Lane>(a: &[T; 6], b: &[T; 6]) -> [T; 6] {
    [
        a[0] + b[0],
        a[1] + b[1],
        a[2] + b[2],
        a[3] + b[3],
        a[4] + b[4],
        a[5] + b[5],
    ]
}

// ---- plain particles (box lattice, stride neighbours) ---------------------------------------

/// Pair k of particle p: whether p + c and p - c exist (c = dir(k)), and their indices (only
/// meaningful where they exist). SAFETY of the reads at these indices: a plain particle's
/// flags come from `Kernel::rebuild`, which sets direction bit k only when p + stride[k] lies
/// inside the box; lanes of a group share their flags, so each lane's neighbour exists too.
#[inline(always)]
fn pair<const CHECK: bool>(
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    k: usize,
) -> (bool, bool, usize, usize) {
    (
        !CHECK || mask & (1 << k) != 0,
        !CHECK || mask & (1 << (k + 9)) != 0,
        (p as isize).wrapping_add(stride[k]) as usize,
        (p as isize).wrapping_add(stride[k + 9]) as usize,
    )
}

// Opposite neighbours p + c and p - c are taken together where both exist: the pair's terms
// share one evaluation of the direction algebra (u_p cancels from the strain, the shear
// operator is even in c, the multi-body term odd), which halves the work in the bulk.
// Each pass has two instances: CHECK = false for a particle with all 18 neighbours (no
// neighbour tests), true otherwise; the kernel picks one by the mask (`plain!`).

/// The strain of a plain particle (or lane group) with neighbour mask `mask`, and the sum
/// over its bonds of (du . c) c / |c|^2 (the normal force over k_n, formed as the force pass
/// used to: the same du, the same order).
#[inline(always)]
pub(super) unsafe fn strain<T: Lane, S: Src<T, 3>, const CHECK: bool>(
    u: &S,
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    d: f64,
    class: &FitClass,
) -> ([T; 6], [T; 3]) {
    let up = u.get(p);
    let mut a = [[T::splat(0.0); 3]; 3];
    let mut gn = [T::splat(0.0); 3];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                let (ua, ub) = (u.get(op), u.get(om));
                strain_dir::<T, { $x }, { $y }, { $z }>(&mut a, &sub(&ua, &ub));
                // The normal force: (u_+ - u_p) + (u_- - u_p), projected on c.
                let du = [
                    (ua[0] - up[0]) + (ub[0] - up[0]),
                    (ua[1] - up[1]) + (ub[1] - up[1]),
                    (ua[2] - up[2]) + (ub[2] - up[2]),
                ];
                normal_dir::<T, { $x }, { $y }, { $z }>(&mut gn, &du);
            } else if plus {
                let du = sub(&u.get(op), &up);
                strain_dir::<T, { $x }, { $y }, { $z }>(&mut a, &du);
                normal_dir::<T, { $x }, { $y }, { $z }>(&mut gn, &du);
            } else if minus {
                let uo = u.get(om);
                strain_dir::<T, { $x }, { $y }, { $z }>(&mut a, &sub(&up, &uo));
                normal_dir::<T, { -$x }, { -$y }, { -$z }>(&mut gn, &sub(&uo, &up));
            }
        };
    }
    each_pair!(term);
    if class.iso != 0.0 {
        let s = T::splat(d * class.iso);
        let half = T::splat(0.5);
        let e = [
            s * a[0][0],
            s * a[1][1],
            s * a[2][2],
            half * s * (a[1][2] + a[2][1]),
            half * s * (a[0][2] + a[2][0]),
            half * s * (a[0][1] + a[1][0]),
        ];
        return (e, gn);
    }
    for row in a.iter_mut() {
        for x in row.iter_mut() {
            *x = *x * T::splat(d);
        }
    }
    (sym_part(&times_sym(&a, &class.inv)), gn)
}

/// T_p of a plain particle (or lane group) with neighbour mask `mask`.
#[inline(always)]
pub(super) unsafe fn stress<T: Lane, S: Src<T, 6>, const CHECK: bool>(
    eps: &S,
    p: usize,
    mask: u32,
    stride: &[isize; 18],
) -> [T; 6] {
    let ep = eps.get(p);
    let ep2 = add6(&ep, &ep);
    let mut t = [T::splat(0.0); 6];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                let es = add6(&ep2, &add6(&eps.get(op), &eps.get(om)));
                stress_dir::<T, { $x }, { $y }, { $z }>(&mut t, &es);
            } else if plus {
                stress_dir::<T, { $x }, { $y }, { $z }>(&mut t, &add6(&ep, &eps.get(op)));
            } else if minus {
                stress_dir::<T, { $x }, { $y }, { $z }>(&mut t, &add6(&ep, &eps.get(om)));
            }
        };
    }
    each_pair!(term);
    t
}

/// M_p of a plain particle from its T_p (without the factor k_s d^2 / 4, which is `scale`).
#[inline(always)]
pub(super) fn plain_m<T: Lane>(t: &[T; 6], scale: f64, class: &FitClass) -> [T; 9] {
    if class.iso != 0.0 {
        // M = T B^-1 = iso T.
        let s = T::splat(scale * class.iso);
        [
            s * t[0],
            s * t[5],
            s * t[4],
            s * t[5],
            s * t[1],
            s * t[3],
            s * t[4],
            s * t[3],
            s * t[2],
        ]
    } else {
        // Written out rather than with `array::map` (see `times_sym`).
        let sc = T::splat(scale);
        let t = [
            t[0] * sc,
            t[1] * sc,
            t[2] * sc,
            t[3] * sc,
            t[4] * sc,
            t[5] * sc,
        ];
        m_of(&t, &class.inv)
    }
}

/// The internal force of a plain particle (or lane group) with neighbour mask `mask`, from
/// the normal sum `g` of the strain pass and the neighbours' M.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) unsafe fn force<T: Lane, G: Src<T, 3>, M: Src<T, 9>, const CHECK: bool>(
    g: &G,
    m: &M,
    p: usize,
    mask: u32,
    stride: &[isize; 18],
    kn: f64,
    d: f64,
) -> [T; 3] {
    // The normal part, summed by the strain pass.
    let gn = g.get(p);
    let mut gm = [T::splat(0.0); 3];
    let mut cs = [0i32; 3];
    macro_rules! term {
        ($k:expr, $x:expr, $y:expr, $z:expr) => {
            let (plus, minus, op, om) = pair::<CHECK>(p, mask, stride, $k);
            if plus && minus {
                // M_+ c + M_- (-c).
                force_pair::<T, { $x }, { $y }, { $z }>(&mut gm, &m.get(op), &m.get(om));
            } else if plus {
                force_dir::<T, { $x }, { $y }, { $z }>(&mut gm, &mut cs, &m.get(op));
            } else if minus {
                force_dir::<T, { -$x }, { -$y }, { -$z }>(&mut gm, &mut cs, &m.get(om));
            }
        };
    }
    each_pair!(term);
    let mut f = [T::splat(0.0); 3];
    let own_m = if CHECK { Some(m.get(p)) } else { None };
    for r in 0..3 {
        // sum over bonds of M_p c, zero for a particle with all 18 neighbours.
        let own = match &own_m {
            Some(mp) => {
                mp[3 * r] * c::<T>(cs[0])
                    + mp[3 * r + 1] * c::<T>(cs[1])
                    + mp[3 * r + 2] * c::<T>(cs[2])
            }
            None => T::splat(0.0),
        };
        f[r] = T::splat(kn) * gn[r] + T::splat(d) * (gm[r] + own);
    }
    f
}
