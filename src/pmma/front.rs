//! The crack front: the crack grown from the pre-crack, followed through the broken bonds
//! (`CrackFront`), its length along its own path, and its branches.

use super::{front_speed, TipSample};

/// The tips of the longest branches on the main crack's left (above, for a crack running in
/// +x) and right (below) at time t (`PmmaResult::branch_tips`; `CrackFront`), with the crack's
/// tip (largest x).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BranchSample {
    pub t: f64,
    pub tip: f64,
    pub above: Option<BranchTip>,
    pub below: Option<BranchTip>,
}

/// The longest branch on one side of the main crack at the end of a run (`CrackFront`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BranchRun {
    /// Length (m) along its path beyond its junction with the main crack; 0 without a branch.
    pub length: f64,
    /// Its tip at the end (m); NaN without a branch.
    pub x: f64,
    pub y: f64,
    /// x (m) of its junction; NaN without a branch.
    pub from_x: f64,
    /// The main crack's length (m) along its path beyond the junction; NaN without a branch.
    pub main_beyond: f64,
    /// Its speed (m/s) along its own path: its advance without the link-ups over the time from
    /// its first to its last join (`CrackFront::branch_runs`); NaN with fewer than 3 join
    /// times, when it grew only by link-ups, and in an unstable or runaway run.
    pub speed: f64,
}

impl BranchRun {
    /// No branch on that side.
    pub const NONE: BranchRun = BranchRun {
        length: 0.0,
        x: f64::NAN,
        y: f64::NAN,
        from_x: f64::NAN,
        main_beyond: f64::NAN,
        speed: f64::NAN,
    };
}

/// The crack grown from the pre-crack: broken-bond midpoints (projected on the x-y plane, in
/// cells of d/2) joined when within 1.5 d of each other, flood-filled from the pre-crack. Its tip
/// is the largest x it reaches; bonds that break away from it (ahead of the tip, at a loaded
/// corner) do not move the tip until the crack joins them.
///
/// It also keeps each joined cell's distance from the pre-crack along the crack (the shortest
/// path through joined cells, set when the cell joins), so a branch that runs at an angle is
/// measured along its own path: `path` is the largest such distance. For a straight crack on
/// the centre plane it is tip - crack length.
///
/// Branches: the shortest paths form a tree rooted at the pre-crack. The main crack is the
/// path to the cell farthest along the crack (`path`); every other joined cell is on a branch
/// that leaves the main crack (or the pre-crack) at the cell where its path meets it, the
/// junction, and its length is its distance along its path beyond the junction. Joined cells
/// within 1.5 d of the main crack's cells are on the main crack (its width: bonds beside its
/// line break too), so a branch's junction is the last cell of its path on that width. A branch is
/// on the main crack's left (above, for a crack running in +x) or right (below), by the side
/// its first cell takes from the main crack's direction at the junction (at the main cell the
/// junction lies beside, towards the main crack's cell 4 cells on; +x on the pre-crack behind
/// the main crack's start). `branches` keeps the longest on each side. Damage beside the crack
/// is on its width or makes short branches, and a single crack that leaves the crack plane is
/// the main crack, not a branch.
pub(super) struct CrackFront {
    x0: f64,
    y0: f64,
    h: f64,
    nx: usize,
    ny: usize,
    /// 0 empty, 1 broken but not joined, 2 joined to the crack.
    cell: Vec<u8>,
    /// Distance (m) along the crack from the pre-crack of each joined cell (0 on the
    /// pre-crack, infinite where not joined).
    dist: Vec<f64>,
    pub(super) tip: f64,
    pub(super) path: f64,
    /// Each joined cell's predecessor on its shortest path (`NONE` on the pre-crack).
    prev: Vec<u32>,
    /// The joined cells beyond the pre-crack, each after its predecessor.
    pub(super) joined: Vec<u32>,
    /// When each cell joined (s), and the time stamped on the cells joined from now on.
    joined_t: Vec<f64>,
    pub(super) now: f64,
    /// Scratch of `branches`: the main crack's cells (marked with the call's stamp), each
    /// cell's junction and side.
    stamp: u32,
    main: Vec<u32>,
    /// The main crack's next cell (valid where `main` holds the stamp).
    ahead: Vec<u32>,
    /// Cells on the main crack's width (marked with the stamp), and the main cell each is on.
    near: Vec<u32>,
    anchor: Vec<u32>,
    junction: Vec<u32>,
    side: Vec<u8>,
}

/// The tip of a branch (`CrackFront::branches`): where it is and how far it has run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BranchTip {
    /// Position (m) of the tip on the x-y plane.
    pub x: f64,
    pub y: f64,
    /// Length (m) of the branch along its path beyond its junction with the main crack.
    pub length: f64,
    /// The junction (m): where the branch leaves the main crack or the pre-crack.
    pub from_x: f64,
    pub from_y: f64,
    /// The main crack's length (m) along its path beyond the junction.
    pub main_beyond: f64,
}

/// The longest branch on each side of the main crack, as cells: (tip, junction).
type BranchCells = [Option<(usize, usize)>; 2];

impl CrackFront {
    /// Cells within this many cells (1.5 d) are joined.
    const REACH: i64 = 3;
    const NONE: u32 = u32::MAX;
    /// Cells of the main crack ahead of a junction that give its direction there.
    const DIRECTION_CELLS: usize = 4;

    pub(super) fn new(lo: [f64; 3], hi: [f64; 3], d: f64, y_mid: f64, crack: f64) -> Self {
        let h = 0.5 * d;
        let nx = ((hi[0] - lo[0]) / h).round() as usize + 1;
        let ny = ((hi[1] - lo[1]) / h).round() as usize + 1;
        let mut f = CrackFront {
            x0: lo[0],
            y0: lo[1],
            h,
            nx,
            ny,
            cell: vec![0; nx * ny],
            dist: vec![f64::INFINITY; nx * ny],
            tip: crack,
            path: 0.0,
            prev: vec![Self::NONE; nx * ny],
            joined: Vec::new(),
            joined_t: vec![0.0; nx * ny],
            now: 0.0,
            stamp: 0,
            main: vec![0; nx * ny],
            ahead: vec![Self::NONE; nx * ny],
            near: vec![0; nx * ny],
            anchor: vec![Self::NONE; nx * ny],
            junction: vec![Self::NONE; nx * ny],
            side: vec![0; nx * ny],
        };
        // The pre-crack: the crack plane from the left edge to its tip.
        let iy = f.iy(y_mid);
        for ix in 0..nx {
            if lo[0] + ix as f64 * h <= crack {
                f.cell[iy * nx + ix] = 2;
                f.dist[iy * nx + ix] = 0.0;
            }
        }
        f
    }

    /// Distance (m) between cells a and b.
    fn span(&self, a: usize, b: usize) -> f64 {
        let dx = (a % self.nx) as f64 - (b % self.nx) as f64;
        let dy = (a / self.nx) as f64 - (b / self.nx) as f64;
        self.h * (dx * dx + dy * dy).sqrt()
    }

    fn ix(&self, x: f64) -> usize {
        (((x - self.x0) / self.h).round().max(0.0) as usize).min(self.nx - 1)
    }
    fn iy(&self, y: f64) -> usize {
        (((y - self.y0) / self.h).round().max(0.0) as usize).min(self.ny - 1)
    }

    /// Record a broken bond at (x, y); returns the tip.
    pub(super) fn add(&mut self, x: f64, y: f64) -> f64 {
        let (ix, iy) = (self.ix(x), self.iy(y));
        let k = iy * self.nx + ix;
        if self.cell[k] != 0 {
            return self.tip;
        }
        self.cell[k] = 1;
        let joined = self.around(ix, iy).any(|j| self.cell[j] == 2);
        if joined {
            // Join this cell and everything broken it reaches.
            // The cells joined now, in the order reached (the list is its own work queue).
            let mut cluster = vec![k];
            self.cell[k] = 2;
            let mut next_cell = 0;
            while next_cell < cluster.len() {
                let c = cluster[next_cell];
                next_cell += 1;
                let (cx, cy) = (c % self.nx, c / self.nx);
                self.tip = self.tip.max(self.x0 + cx as f64 * self.h);
                let next: Vec<usize> = self.around(cx, cy).filter(|&j| self.cell[j] == 1).collect();
                for j in next {
                    self.cell[j] = 2;
                    cluster.push(j);
                }
            }
            self.measure_paths(&cluster);
        }
        self.tip
    }

    /// Distances along the crack of the cells just joined, from the crack they joined: the
    /// shortest paths through joined cells (relaxed until they no longer change; the cells
    /// joined before keep theirs).
    fn measure_paths(&mut self, cluster: &[usize]) {
        loop {
            let mut changed = false;
            for &c in cluster {
                let (cx, cy) = (c % self.nx, c / self.nx);
                // The first of equal distances wins (`around` visits in a fixed order).
                let mut best = (f64::INFINITY, Self::NONE);
                for j in self.around(cx, cy) {
                    if self.cell[j] == 2 && j != c {
                        let dj = self.dist[j] + self.span(c, j);
                        if dj < best.0 {
                            best = (dj, j as u32);
                        }
                    }
                }
                if best.0 < self.dist[c] {
                    (self.dist[c], self.prev[c]) = best;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for &c in cluster {
            self.path = self.path.max(self.dist[c]);
            self.joined_t[c] = self.now;
        }
        // Each after its predecessor: one nearer the pre-crack joined before, or now.
        let mut order = cluster.to_vec();
        order.sort_by(|&a, &b| self.dist[a].total_cmp(&self.dist[b]).then(a.cmp(&b)));
        self.joined.extend(order.iter().map(|&c| c as u32));
    }

    /// Position (m) of cell c.
    fn at(&self, c: usize) -> (f64, f64) {
        (
            self.x0 + (c % self.nx) as f64 * self.h,
            self.y0 + (c / self.nx) as f64 * self.h,
        )
    }

    /// The longest branch on the main crack's left (0, above) and right (1, below): its tip
    /// cell and junction (see the type's doc). O(joined cells).
    fn branch_cells(&mut self) -> BranchCells {
        // The main crack: the path to the cell farthest along the crack (the first of equals).
        let mut far: Option<usize> = None;
        for &c in &self.joined {
            let c = c as usize;
            if far.is_none_or(|f| self.dist[c] > self.dist[f]) {
                far = Some(c);
            }
        }
        let Some(far) = far else {
            return [None; 2];
        };
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.main.fill(0);
            self.near.fill(0);
            self.stamp = 1;
        }
        // Marked from the tip back to the pre-crack cell it starts from (included).
        let mut c = far;
        self.ahead[c] = Self::NONE;
        let mut main_cells = Vec::new();
        loop {
            self.main[c] = self.stamp;
            main_cells.push(c);
            let p = self.prev[c];
            if p == Self::NONE {
                break;
            }
            self.ahead[p as usize] = c as u32;
            c = p as usize;
        }
        // The main crack's width: joined cells within reach (1.5 d) of it are on it (a crack
        // through a lattice breaks bonds whose midpoints lie beside its line), each anchored
        // to the first main cell that reaches it.
        for &m in &main_cells {
            let (mx, my) = (m % self.nx, m / self.nx);
            for j in self.around(mx, my).collect::<Vec<_>>() {
                if self.cell[j] == 2 && self.near[j] != self.stamp {
                    self.near[j] = self.stamp;
                    self.anchor[j] = m as u32;
                }
            }
        }
        for &m in &main_cells {
            self.anchor[m] = m as u32;
        }
        let mut best: BranchCells = [None; 2];
        for k in 0..self.joined.len() {
            let c = self.joined[k] as usize;
            if self.near[c] == self.stamp {
                continue;
            }
            let p = self.prev[c] as usize;
            // The junction is the predecessor where it is on the main crack or the pre-crack.
            if self.near[p] == self.stamp {
                self.junction[c] = p as u32;
                self.side[c] = self.side_from(self.anchor[p] as usize, c);
            } else if self.prev[p] == Self::NONE {
                self.junction[c] = p as u32;
                self.side[c] = self.side_from(p, c);
            } else {
                self.junction[c] = self.junction[p];
                self.side[c] = self.side[p];
            }
            let j = self.junction[c] as usize;
            let s = self.side[c] as usize;
            let len = self.dist[c] - self.dist[j];
            if best[s].is_none_or(|(b, bj)| len > self.dist[b] - self.dist[bj]) {
                best[s] = Some((c, j));
            }
        }
        best
    }

    /// The side (0 left, 1 right) cell c takes from the main crack at its junction j: the sign
    /// of the cross product of the main crack's direction there (towards its cell
    /// `DIRECTION_CELLS` on, or +x on the pre-crack behind its start) with c - j.
    fn side_from(&self, j: usize, c: usize) -> u8 {
        let mut b = j;
        if self.main[j] == self.stamp {
            for _ in 0..Self::DIRECTION_CELLS {
                if self.ahead[b] == Self::NONE {
                    break;
                }
                b = self.ahead[b] as usize;
            }
        }
        let cell = |k: usize| ((k % self.nx) as f64, (k / self.nx) as f64);
        let ((bx, by), (jx, jy), (cx, cy)) = (cell(b), cell(j), cell(c));
        let (dx, dy) = if b == j {
            (1.0, 0.0)
        } else {
            (bx - jx, by - jy)
        };
        if dx * (cy - jy) - dy * (cx - jx) > 0.0 {
            0
        } else {
            1
        }
    }

    /// The branch from junction j to tip c.
    fn tip_of(&self, c: usize, j: usize) -> BranchTip {
        let ((x, y), (from_x, from_y)) = (self.at(c), self.at(j));
        BranchTip {
            x,
            y,
            length: self.dist[c] - self.dist[j],
            from_x,
            from_y,
            main_beyond: self.path - self.dist[j],
        }
    }

    /// The longest branch on each side of the main crack now, and its tip.
    pub(super) fn branches(&mut self) -> [Option<BranchTip>; 2] {
        self.branch_cells()
            .map(|b| b.map(|(c, j)| self.tip_of(c, j)))
    }

    /// The longest branch on each side at the end: `branches`, and each one's speed along its
    /// own path, `front_speed` of its history: its cells beyond the junction, traced back from
    /// its tip, give its length at each time a cell of it joined; its advance without the
    /// link-ups (single advances over 5 d, where it joins damage that broke ahead of it) over
    /// the time from its first to its last join. NaN with fewer than 3 join times, or when
    /// every advance was a link-up.
    pub(super) fn branch_runs(&mut self) -> [BranchRun; 2] {
        self.branch_cells().map(|cells| {
            let Some((tip, j)) = cells else {
                return BranchRun::NONE;
            };
            let b = self.tip_of(tip, j);
            // Outwards along the path a cell joined no earlier than its predecessor; one
            // sample a join time, the branch's length then.
            let mut along: Vec<TipSample> = Vec::new();
            let mut c = tip;
            while c != j {
                match along.last_mut() {
                    Some(s) if s.t == self.joined_t[c] => {}
                    _ => along.push(TipSample {
                        t: self.joined_t[c],
                        tip: self.dist[c] - self.dist[j],
                    }),
                }
                c = self.prev[c] as usize;
            }
            along.reverse();
            BranchRun {
                length: b.length,
                x: b.x,
                y: b.y,
                from_x: b.from_x,
                main_beyond: b.main_beyond,
                speed: front_speed(&along, 0.0, f64::INFINITY, 10.0 * self.h).unwrap_or(f64::NAN),
            }
        })
    }

    fn around(&self, ix: usize, iy: usize) -> impl Iterator<Item = usize> + '_ {
        let r = Self::REACH;
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        (-r..=r).flat_map(move |dy| {
            (-r..=r).filter_map(move |dx| {
                let (x, y) = (ix as i64 + dx, iy as i64 + dy);
                (x >= 0 && x < nx && y >= 0 && y < ny).then_some((y * nx + x) as usize)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::CrackFront;

    #[test]
    fn crack_front_follows_only_the_crack_joined_to_the_precrack() {
        let d = 1e-4;
        let (lo, hi) = ([0.0; 3], [31.9e-3, 15.9e-3, 0.0]);
        let y = 7.95e-3;
        let mut f = CrackFront::new(lo, hi, d, y, 4e-3);
        // A bond breaking far ahead (a loaded corner) does not move the tip.
        assert_eq!(f.add(31.5e-3, 15.8e-3), 4e-3);
        // One 1.5 d gap is bridged, a 2 d gap is not.
        assert!((f.add(4.15e-3, y) - 4.15e-3).abs() < 1e-9);
        assert!((f.add(4.3e-3, y + 0.05e-3) - 4.3e-3).abs() < 1e-9);
        assert!((f.add(4.55e-3, y) - 4.3e-3).abs() < 1e-9);
        // The gap closes: the waiting piece joins and the tip jumps to it.
        assert!((f.add(4.45e-3, y) - 4.55e-3).abs() < 1e-9);
        // A branch leaving the plane is followed.
        let mut t = 0.0;
        for k in 1..=10 {
            t = f.add(4.55e-3 + k as f64 * 0.1e-3, y + k as f64 * 0.1e-3);
        }
        assert!((t - 5.55e-3).abs() < 1e-9);
    }

    #[test]
    fn crack_front_measures_a_branch_along_its_own_path() {
        let d = 1e-4;
        let (lo, hi) = ([0.0; 3], [31.9e-3, 15.9e-3, 0.0]);
        let y = 8e-3;
        let mut f = CrackFront::new(lo, hi, d, y, 4e-3);
        // Straight on the centre plane: the path is the advance in x.
        for k in 1..=20 {
            f.add(4e-3 + k as f64 * d, y);
        }
        assert!((f.tip - 6e-3).abs() < 1e-9 && (f.path - 2e-3).abs() < 1e-9);
        // A branch at 45 degrees from x = 5 mm: 1.41 mm along it is 1 mm in x.
        let n = 10;
        for k in 1..=n {
            let s = k as f64 * d;
            f.add(5e-3 + s, y + s);
        }
        let along = 1e-3 + n as f64 * d * 2f64.sqrt();
        assert!((f.path - along).abs() < 1e-9, "{} against {along}", f.path);
        assert!((f.tip - 6e-3).abs() < 1e-9);
        // A piece that broke ahead of the crack counts once the crack reaches it, from the
        // end where it joins.
        for k in 0..10 {
            f.add(7e-3 + k as f64 * d, y);
        }
        assert!((f.path - along).abs() < 1e-9);
        for k in 1..=9 {
            f.add(6e-3 + k as f64 * d, y);
        }
        assert!((f.path - 3.9e-3).abs() < 1e-9, "{}", f.path);
        assert!((f.tip - 7.9e-3).abs() < 1e-9);
    }

    #[test]
    fn crack_front_keeps_the_longest_branch_on_each_side_of_the_main_crack() {
        let d = 1e-4;
        let (lo, hi) = ([0.0; 3], [31.9e-3, 15.9e-3, 0.0]);
        let y = 8e-3;
        let step = d * 2f64.sqrt();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        let mut f = CrackFront::new(lo, hi, d, y, 4e-3);
        assert_eq!(f.branches(), [None, None]);
        // A straight crack on the plane with damage beside it (not near its end, where a cell
        // off the line would be farther along than the tip and the main crack would end
        // there): 1.5 d off is on the crack's width, 2 d off a branch of d / 2 from it.
        for k in 1..=20 {
            let x = 4e-3 + k as f64 * d;
            f.add(x, y);
            if k % 2 == 1 && k < 15 {
                f.add(x, y - 1.5 * d);
                f.add(x, y + 1.5 * d);
                f.add(x, y + 2.0 * d);
            }
        }
        let [side_up, side_down] = f.branches();
        let side_up = side_up.unwrap();
        assert!(close(side_up.length, 0.5 * d), "{side_up:?}");
        assert!(close(side_up.y - side_up.from_y, 0.5 * d), "{side_up:?}");
        assert_eq!(side_down, None);
        // The crack turns 45 degrees up at x = 6 mm: still the main crack, not a branch.
        for k in 1..=10 {
            let s = k as f64 * d;
            f.add(6e-3 + s, y + s);
        }
        assert!(close(f.path, 2e-3 + 10.0 * step));
        let [a, b] = f.branches();
        let a = a.unwrap();
        assert_eq!((a.x, a.y, a.length), (side_up.x, side_up.y, side_up.length));
        assert_eq!(b, None);
        // A branch down from x = 5 mm, 10 diagonal cells on the main crack's right: the
        // first is on the crack's width, so it runs 9 cells from there.
        for k in 1..=10 {
            let s = k as f64 * d;
            f.add(5e-3 + s, y - s);
        }
        let down = f.branches()[1].unwrap();
        assert!(close(down.length, 9.0 * step), "{down:?}");
        assert!(
            close(down.from_x, 5.1e-3) && close(down.from_y, y - d),
            "{down:?}"
        );
        assert!(close(down.x, 6e-3) && close(down.y, y - 1e-3), "{down:?}");
        assert!(close(down.main_beyond, f.path - 1e-3 - step), "{down:?}");
        // A shorter one up from x = 5.5 mm is the longest on the left.
        for k in 1..=4 {
            let s = k as f64 * d;
            f.add(5.5e-3 + s, y + s);
        }
        let up = f.branches()[0].unwrap();
        assert!(
            close(up.length, 3.0 * step) && close(up.from_x, 5.6e-3),
            "{up:?}"
        );
        // The branch down grows past the main crack's length: it becomes the main crack, and
        // the old one beyond x = 5.2 mm (straight on, then up) is now the branch on its left.
        for k in 11..=30 {
            let s = k as f64 * d;
            f.add(5e-3 + s, y - s);
        }
        assert!(close(f.path, 1e-3 + 30.0 * step));
        let [up, down] = f.branches();
        let up = up.unwrap();
        assert!(close(up.length, 0.8e-3 + 10.0 * step), "{up:?}");
        assert!(close(up.from_x, 5.2e-3) && close(up.x, 7e-3) && close(up.y, y + 1e-3));
        assert!(down.is_none_or(|b| b.length < 2.0 * d), "{down:?}");
        // Speeds along a branch's own path: one diagonal cell a microsecond, then a piece that
        // broke ahead joins at 20 us in one go: a link-up, left out of the advance (as
        // `v_front` leaves link-ups out), while its time still counts.
        let mut g = CrackFront::new(lo, hi, d, y, 4e-3);
        for k in 1..=40 {
            g.add(4e-3 + k as f64 * d, y);
        }
        for k in 1..=10 {
            let s = k as f64 * d;
            g.now = k as f64 * 1e-6;
            g.add(5e-3 + s, y + s);
        }
        let [up, down] = g.branch_runs();
        assert!(
            close(up.length, 9.0 * step) && close(up.from_x, 5.1e-3),
            "{up:?}"
        );
        assert!((up.speed - step / 1e-6).abs() < 1e-9 * up.speed, "{up:?}");
        assert!(close(up.main_beyond, 3e-3 - step));
        assert!(down.length == 0.0 && down.speed.is_nan() && down.x.is_nan());
        for k in 12..=20 {
            let s = k as f64 * d;
            g.add(5e-3 + s, y + s);
        }
        g.now = 20e-6;
        g.add(5e-3 + 11.0 * d, y + 11.0 * d);
        let up = g.branch_runs()[0];
        assert!(close(up.length, 19.0 * step), "{up:?}");
        assert!(
            (up.speed - 8.0 * step / 18e-6).abs() < 1e-9 * up.speed,
            "{up:?}"
        );
    }
}

// The crack front is part of a PMMA run's checkpoint (`super::run`), every field in order.
crate::model::checkpoint::persist_struct!(CrackFront {
    x0,
    y0,
    h,
    nx,
    ny,
    cell,
    dist,
    tip,
    path,
    prev,
    joined,
    joined_t,
    now,
    stamp,
    main,
    ahead,
    near,
    anchor,
    junction,
    side
});
