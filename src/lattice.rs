//! Lattice geometry: reference positions, bonds and the per-particle bond adjacency.
//!
//! Storage is struct-of-arrays: one flat array per quantity in particle (or bond) order,
//! xyz interleaved inside a vector quantity so a bond reads each partner with one load.
//! Box lattices order particles x fastest, then y, then z; bonds are generated particle by
//! particle (bond i < j), so a bond sweep walks memory nearly sequentially.

use crate::error::{check_memory, check_positive, try_filled, try_vec, Error, Result};

/// Bonds of an nx x ny x nz SC-18 box: for each forward offset, the particles it fits.
pub fn box_bonds(nx: usize, ny: usize, nz: usize) -> usize {
    SC18_FORWARD
        .iter()
        .map(|o| {
            let fit = |n: usize, k: i64| n.saturating_sub(k.unsigned_abs() as usize);
            fit(nx, o[0]) * fit(ny, o[1]) * fit(nz, o[2])
        })
        .sum()
}

/// Bytes a lattice of `n` particles and `nb` bonds holds at the peak of its construction
/// (`cap` the capacity of the bond lists while they are built): positions, bonds, normals,
/// lengths, adjacency and direction codes.
fn lattice_bytes(n: usize, cap: usize, nb: usize) -> u128 {
    let (n, cap, nb) = (n as u128, cap as u128, nb as u128);
    // pos 24 n, adj_start and its fill 8 n; bond_i, bond_j 8 cap; bond_n 24, bond_len 8,
    // adj_bond, adj_other 2 x 8, bond_dir 1 a bond.
    32 * n + 8 * cap + 49 * nb
}

/// Refuse a spacing at which a box `along` particles long has coordinates or squared bond
/// lengths outside the normal doubles (the geometry would be Inf, NaN or 0).
fn check_geometry_scale(along: usize, d: f64) -> Result<()> {
    let extent = along as f64 * d;
    let l2 = 2.0 * d * d;
    if extent.is_finite() && l2.is_finite() && (d * d).is_normal() {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "spacing {d:e} m is out of range: the box extent ({along} x d = {extent:e} m) and the \
             squared bond lengths (2 d^2 = {l2:e} m^2) must be finite normal doubles (d from \
             about 1.5e-154 to 1.3e154 m)"
        )))
    }
}

/// Forward half of the 18 simple-cubic neighbour offsets (the other 9 are their negatives):
/// 3 axial bonds at d and 6 face diagonals at sqrt(2) d. Each has j > i in x-fastest order.
pub const SC18_FORWARD: [[i64; 3]; 9] = [
    [1, 0, 0],
    [0, 1, 0],
    [0, 0, 1],
    [1, 1, 0],
    [-1, 1, 0],
    [1, 0, 1],
    [-1, 0, 1],
    [0, 1, 1],
    [0, -1, 1],
];

/// Which components of each forward direction's normal are nonzero (bit 0 x, 1 y, 2 z).
const SC18_PATTERN: [u8; 9] = [1, 2, 4, 3, 3, 5, 5, 6, 6];

/// Runs `$f::<X, Y, Z>(args)`, X, Y, Z telling whether bond `$b`'s normal has an x, y, z
/// component, so that the terms of its zero components vanish at compile time (box lattices:
/// an axial bond has one nonzero component, a face diagonal two). A zero product dropped from
/// a sum leaves the sum exactly as it was, x + (+-0) = x, but for the sign of an exact zero:
/// the results are the same numbers.
macro_rules! by_normal_pattern {
    ($lat:expr, $b:expr, $f:ident($($a:expr),* $(,)?)) => {
        match $lat.normal_pattern($b) {
            1 => $f::<true, false, false>($($a),*),
            2 => $f::<false, true, false>($($a),*),
            4 => $f::<false, false, true>($($a),*),
            3 => $f::<true, true, false>($($a),*),
            5 => $f::<true, false, true>($($a),*),
            6 => $f::<false, true, true>($($a),*),
            _ => $f::<true, true, true>($($a),*),
        }
    };
}
pub(crate) use by_normal_pattern;

/// Immutable lattice geometry.
#[derive(Clone, Debug)]
pub struct Lattice {
    /// Particle spacing d (m): particle diameter, mass rho d^3.
    pub spacing: f64,
    /// Reference positions (m).
    pub pos: Vec<[f64; 3]>,
    /// Box dimensions (nx, ny, nz) when built as a box, else None.
    pub dims: Option<[usize; 3]>,
    /// First and second particle of each bond (i < j).
    pub bond_i: Vec<u32>,
    pub bond_j: Vec<u32>,
    /// Reference unit normal from i to j.
    pub bond_n: Vec<[f64; 3]>,
    /// Reference bond length (m).
    pub bond_len: Vec<f64>,
    /// CSR adjacency: bonds of particle p are `adj[adj_start[p]..adj_start[p+1]]`,
    /// in increasing bond index (a fixed order, so every gather sums identically).
    pub adj_start: Vec<u32>,
    pub adj_bond: Vec<u32>,
    /// The other particle of that bond. Bonds run from i to j with i < j, so p is the bond's
    /// i (force on p is +f_b) exactly when the other particle's index is above p's: no sign
    /// array is stored.
    pub adj_other: Vec<u32>,
    /// Box lattices: each bond's direction code into `dir_table` (the hot loops then read one
    /// byte per bond instead of a normal and a length). Entry k of the table is the normal and
    /// length of `SC18_FORWARD[k]`; the adjacency path relies on its zero components (see
    /// `by_normal_pattern`), so the two must not be edited apart.
    pub bond_dir: Vec<u8>,
    pub dir_table: Option<Vec<([f64; 3], f64)>>,
}

impl Lattice {
    /// Simple cubic nx x ny x nz box, spacing d, first particle at the origin, 18 neighbours.
    ///
    /// Refused (InvalidArgument) when a dimension is 0, the box has 2^31 particles or more, or
    /// the spacing is so large or small that the coordinates or the squared bond lengths 2 d^2
    /// leave the normal doubles; OutOfMemory, before anything is allocated, when the lattice
    /// and the state of a `Model` on it need more memory than is available.
    pub fn new_box(nx: usize, ny: usize, nz: usize, d: f64) -> Result<Self> {
        check_positive("spacing", d)?;
        if nx == 0 || ny == 0 || nz == 0 {
            return Err(Error::invalid(format!(
                "box dimensions must be >= 1, got {nx} x {ny} x {nz}"
            )));
        }
        let n = nx
            .checked_mul(ny)
            .and_then(|v| v.checked_mul(nz))
            .filter(|&v| v < u32::MAX as usize / 2)
            .ok_or_else(|| {
                Error::invalid(format!("box {nx} x {ny} x {nz} has too many particles"))
            })?;
        check_geometry_scale(nx.max(ny).max(nz), d)?;
        let nb = box_bonds(nx, ny, nz);
        check_memory(
            &format!("a {nx} x {ny} x {nz} box lattice ({n} particles, {nb} bonds) and its model"),
            lattice_bytes(n, 9 * n, nb) + crate::model::state_bytes(n, nb),
        )?;
        let mut pos = try_vec(n, "the particle positions")?;
        for iz in 0..nz {
            for iy in 0..ny {
                for ix in 0..nx {
                    pos.push([ix as f64 * d, iy as f64 * d, iz as f64 * d]);
                }
            }
        }
        let mut bi = try_vec(9 * n, "the bonds' first particles")?;
        let mut bj = try_vec(9 * n, "the bonds' second particles")?;
        // Each bond's direction code, the index of its offset in SC18_FORWARD.
        let mut dirs = try_vec(nb, "the bond directions")?;
        let (sx, sy, sz) = (nx as i64, ny as i64, nz as i64);
        for iz in 0..sz {
            for iy in 0..sy {
                for ix in 0..sx {
                    let p = ix + sx * (iy + sy * iz);
                    for (k, o) in SC18_FORWARD.iter().enumerate() {
                        let (jx, jy, jz) = (ix + o[0], iy + o[1], iz + o[2]);
                        if jx < 0 || jy < 0 || jz < 0 || jx >= sx || jy >= sy || jz >= sz {
                            continue;
                        }
                        bi.push(p as u32);
                        bj.push((jx + sx * (jy + sy * jz)) as u32);
                        dirs.push(k as u8);
                    }
                }
            }
        }
        let mut lat = Self::from_bonds(d, pos, Some([nx, ny, nz]), bi, bj)?;
        // Direction table: the 9 forward offsets (every bond points forward, i < j).
        let table: Vec<([f64; 3], f64)> = SC18_FORWARD
            .iter()
            .map(|o| {
                let v = [o[0] as f64 * d, o[1] as f64 * d, o[2] as f64 * d];
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                ([v[0] / l, v[1] / l, v[2] / l], l)
            })
            .collect();
        for (b, &k) in dirs.iter().enumerate() {
            // The table's normal and length are those of the arrays (same arithmetic).
            lat.bond_n[b] = table[k as usize].0;
            lat.bond_len[b] = table[k as usize].1;
        }
        lat.bond_dir = dirs;
        lat.dir_table = Some(table);
        Ok(lat)
    }

    /// Lattice from host-given points: a bond joins every pair closer than `radius`
    /// (default 1.5 x spacing: the 18 simple-cubic neighbours). Cell list, O(N).
    pub fn from_points(points: &[[f64; 3]], spacing: f64, radius: Option<f64>) -> Result<Self> {
        check_positive("spacing", spacing)?;
        let r = radius.unwrap_or(1.5 * spacing);
        check_positive("radius", r)?;
        if points.is_empty() {
            return Err(Error::invalid("no points given"));
        }
        if !(r / spacing).is_finite() || !(r * r).is_normal() || !(spacing * spacing).is_normal() {
            return Err(Error::invalid(format!(
                "spacing {spacing:e} m and bond radius {r:e} m: their squares must be normal \
                 doubles (about 1.5e-154 to 1.3e154 m)"
            )));
        }
        if points.len() >= u32::MAX as usize / 2 {
            return Err(Error::invalid("too many points"));
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for (k, p) in points.iter().enumerate() {
            for a in 0..3 {
                if !p[a].is_finite() {
                    return Err(Error::invalid(format!(
                        "point {k} has a non-finite coordinate"
                    )));
                }
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        // The cell grid, counted in floating point so that no extent overflows an integer:
        // refused before anything is allocated when it would hold more than 64 cells a point.
        let max_cells = 64 * points.len() + 64;
        let mut nc = [0usize; 3];
        let mut cells = 1.0f64;
        for a in 0..3 {
            let ext = hi[a] - lo[a];
            let along = (ext / r).floor() + 1.0;
            cells *= along;
            if cells > max_cells as f64 {
                return Err(Error::invalid(format!(
                    "points too sparse for the bond radius: they span {:e} m along {} with a \
                     bond radius of {r:e} m, a cell grid of {:e} cells or more for {} points \
                     (at most {max_cells})",
                    ext,
                    ["x", "y", "z"][a],
                    cells,
                    points.len()
                )));
            }
            nc[a] = along as usize;
        }
        let ncell = nc[0] * nc[1] * nc[2];
        check_memory(
            &format!("a lattice of {} points and its model", points.len()),
            16 * ncell as u128
                + lattice_bytes(points.len(), 9 * points.len(), 9 * points.len())
                + crate::model::state_bytes(points.len(), 9 * points.len()),
        )?;
        let cell_of = |p: &[f64; 3]| -> [usize; 3] {
            let mut c = [0usize; 3];
            for a in 0..3 {
                c[a] = (((p[a] - lo[a]) / r) as usize).min(nc[a] - 1);
            }
            c
        };
        // Counting sort of particles into cells.
        let mut start = vec![0u32; ncell + 1];
        let cid: Vec<usize> = points
            .iter()
            .map(|p| {
                let c = cell_of(p);
                c[0] + nc[0] * (c[1] + nc[1] * c[2])
            })
            .collect();
        for &c in &cid {
            start[c + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; points.len()];
        for (k, &c) in cid.iter().enumerate() {
            members[fill[c] as usize] = k as u32;
            fill[c] += 1;
        }
        let r2 = r * r;
        let tiny = 1e-12 * spacing * spacing;
        let mut bi = Vec::new();
        let mut bj = Vec::new();
        let mut partners: Vec<u32> = Vec::new();
        for (i, p) in points.iter().enumerate() {
            let c = cell_of(p);
            partners.clear();
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                        if (0..3).any(|a| q[a] < 0 || q[a] >= nc[a] as i64) {
                            continue;
                        }
                        let cc = q[0] as usize + nc[0] * (q[1] as usize + nc[1] * q[2] as usize);
                        for &j in &members[start[cc] as usize..start[cc + 1] as usize] {
                            if (j as usize) <= i {
                                continue;
                            }
                            let pj = &points[j as usize];
                            let d2 = (0..3).map(|a| (pj[a] - p[a]).powi(2)).sum::<f64>();
                            if d2 < tiny {
                                return Err(Error::invalid(format!("points {i} and {j} coincide")));
                            }
                            if d2 <= r2 {
                                partners.push(j);
                            }
                        }
                    }
                }
            }
            partners.sort_unstable();
            if bi.try_reserve(partners.len()).is_err() || bj.try_reserve(partners.len()).is_err() {
                return Err(Error::out_of_memory(format!(
                    "cannot allocate the bonds of {} points (more than {} bonds)",
                    points.len(),
                    bi.len()
                )));
            }
            for &j in &partners {
                bi.push(i as u32);
                bj.push(j);
            }
        }
        let mut pos = try_vec(points.len(), "the particle positions")?;
        pos.extend_from_slice(points);
        Self::from_bonds(spacing, pos, None, bi, bj)
    }

    fn from_bonds(
        spacing: f64,
        pos: Vec<[f64; 3]>,
        dims: Option<[usize; 3]>,
        bi: Vec<u32>,
        bj: Vec<u32>,
    ) -> Result<Self> {
        let nb = bi.len();
        let mut bond_n = try_vec(nb, "the bond normals")?;
        let mut bond_len = try_vec(nb, "the bond lengths")?;
        for b in 0..nb {
            let (pi, pj) = (pos[bi[b] as usize], pos[bj[b] as usize]);
            let dx = [pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]];
            let l = (dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]).sqrt();
            bond_n.push([dx[0] / l, dx[1] / l, dx[2] / l]);
            bond_len.push(l);
        }
        let (adj_start, adj_bond, adj_other) = adjacency(pos.len(), &bi, &bj)?;
        Ok(Lattice {
            spacing,
            pos,
            dims,
            bond_i: bi,
            bond_j: bj,
            bond_n,
            bond_len,
            adj_start,
            adj_bond,
            adj_other,
            bond_dir: Vec::new(),
            dir_table: None,
        })
    }

    /// Unit normal and length of bond b.
    #[inline(always)]
    pub fn geom(&self, b: usize) -> (&[f64; 3], f64) {
        match &self.dir_table {
            Some(t) => {
                let e = &t[self.bond_dir[b] as usize];
                (&e.0, e.1)
            }
            None => (&self.bond_n[b], self.bond_len[b]),
        }
    }

    /// Bits of the nonzero components of bond b's normal (bit 0 x, 1 y, 2 z; 7 off box
    /// lattices), for `by_normal_pattern`.
    #[inline(always)]
    pub(crate) fn normal_pattern(&self, b: usize) -> u8 {
        if self.dir_table.is_some() {
            SC18_PATTERN[self.bond_dir[b] as usize]
        } else {
            7
        }
    }

    /// +1 when p is the first particle of the bond behind adjacency entry k (bonds run i < j).
    #[inline(always)]
    pub fn sign(&self, p: usize, k: usize) -> f64 {
        if (self.adj_other[k] as usize) > p {
            1.0
        } else {
            -1.0
        }
    }

    pub fn num_particles(&self) -> usize {
        self.pos.len()
    }

    pub fn num_bonds(&self) -> usize {
        self.bond_i.len()
    }

    /// Range of particle p's entries in the adjacency arrays.
    #[inline]
    pub fn adj(&self, p: usize) -> std::ops::Range<usize> {
        self.adj_start[p] as usize..self.adj_start[p + 1] as usize
    }

    /// Sum of squared bond lengths (m^2), the numerator of Eq. 3.
    pub fn sum_len_sq(&self) -> f64 {
        self.bond_len.iter().map(|l| l * l).sum()
    }

    /// Bounding box of the reference positions (min, max).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.pos {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        (lo, hi)
    }

    /// Particles whose coordinate on `axis` (0 = x, 1 = y, 2 = z) lies within a quarter spacing
    /// of the lattice's minimum (`upper = false`) or maximum (`upper = true`): a box face.
    pub fn face(&self, axis: usize, upper: bool) -> Vec<usize> {
        assert!(axis < 3);
        let (lo, hi) = self.bounds();
        let target = if upper { hi[axis] } else { lo[axis] };
        let tol = 0.25 * self.spacing;
        (0..self.pos.len())
            .filter(|&p| (self.pos[p][axis] - target).abs() <= tol)
            .collect()
    }

    /// Particles inside the axis-aligned box [lo, hi] (inclusive).
    pub fn inside(&self, lo: [f64; 3], hi: [f64; 3]) -> Vec<usize> {
        (0..self.pos.len())
            .filter(|&p| (0..3).all(|a| self.pos[p][a] >= lo[a] && self.pos[p][a] <= hi[a]))
            .collect()
    }
}

/// The CSR adjacency of `n` particles and the bonds `bi[b]`-`bj[b]`: (start, bond, other).
/// Bonds are visited in increasing index, so each particle's list comes out sorted by bond
/// (the fixed order every gather sums in).
pub(crate) fn adjacency(
    n: usize,
    bi: &[u32],
    bj: &[u32],
) -> Result<(Vec<u32>, Vec<u32>, Vec<u32>)> {
    let nb = bi.len();
    let mut adj_start = try_filled(0u32, n + 1, "the adjacency index")?;
    for b in 0..nb {
        adj_start[bi[b] as usize + 1] += 1;
        adj_start[bj[b] as usize + 1] += 1;
    }
    for p in 0..n {
        adj_start[p + 1] += adj_start[p];
    }
    let m = 2 * nb;
    let mut adj_bond = try_filled(0u32, m, "the adjacency bonds")?;
    let mut adj_other = try_filled(0u32, m, "the adjacency partners")?;
    let mut fill: Vec<u32> = adj_start[..n].to_vec();
    // Bonds visited in increasing index: each particle's list comes out sorted by bond.
    for b in 0..nb {
        let (i, j) = (bi[b] as usize, bj[b] as usize);
        let k = fill[i] as usize;
        adj_bond[k] = b as u32;
        adj_other[k] = j as u32;
        fill[i] += 1;
        let k = fill[j] as usize;
        adj_bond[k] = b as u32;
        adj_other[k] = i as u32;
        fill[j] += 1;
    }
    Ok((adj_start, adj_bond, adj_other))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_counts_match_the_paper_block() {
        let l = Lattice::new_box(320, 160, 10, 1e-4).unwrap();
        assert_eq!(l.num_particles(), 512_000);
        assert_eq!(l.num_bonds(), 4_328_980);
    }

    #[test]
    fn points_give_the_same_bonds_as_the_box() {
        let b = Lattice::new_box(5, 4, 3, 1e-3).unwrap();
        let p = Lattice::from_points(&b.pos, 1e-3, None).unwrap();
        assert_eq!(b.num_bonds(), p.num_bonds());
        let pairs = |l: &Lattice| {
            let mut v: Vec<(u32, u32)> = l
                .bond_i
                .iter()
                .zip(&l.bond_j)
                .map(|(a, c)| (*a, *c))
                .collect();
            v.sort();
            v
        };
        assert_eq!(pairs(&b), pairs(&p));
        // Interior particle has all 18 neighbours.
        // x + nx (y + ny z) at (2, 1, 1) of the 5 x 4 box.
        #[allow(clippy::identity_op)]
        let centre = 2 + 5 * (1 + 4 * 1);
        assert_eq!(b.adj(centre).len(), 18);
    }
}
