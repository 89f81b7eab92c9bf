//! The primitives rule's guide: where it prefers to fly when the goal lies behind an obstacle.
//!
//! A short memory and a look within the view (the primitives, [`super::primitives`]) only see
//! the obstacle in front; around a block of houses or out of a dead end the drone needs a way
//! that it saw a while ago. So the guide keeps a map of the flight: a 2-D occupancy grid at the
//! route's altitude, of [`CELL_M`] cells, filled from every frame as a laser scan is (each image
//! column's points within [`BAND_M`] of the route's altitude mark their cells occupied, and the
//! cells the column sees through, up to its nearest point that is not the ground, are cleared;
//! counts in log-odds, so that a noisy estimate's stray points fade). Every
//! [`REPLAN_TICKS`] frames, or when the path it follows became blocked, it plans the shortest
//! way to the goal on the grid with A* (8-connected, unknown cells free: the free-space
//! assumption of planning in unknown terrain; the cells within [`CLEAR_M`] of an occupied cell
//! blocked, those within [`SOFT_M`] dearer, so that the way keeps to the middle of a street).
//! The preferred direction is that towards the point of the way [`PURSUIT_M`] ahead (pure
//! pursuit); with no way found (the goal walled in as far as the grid knows) it is the goal's.
//!
//! The guide only says which way is preferred: the primitives still check every path against
//! the depth in 3-D, so that a wrong map can make a detour but never a collision.
//!
//! The grid covers the box of the drone's first position and the goal, [`EXTENT_M`] beyond it
//! on every side; points outside it are ignored. A flight starts with an empty grid
//! ([`Guide::clear`]).

use crate::Motion;

/// The grid's cell edge (m).
pub const CELL_M: f32 = 0.5;

/// How far the grid extends beyond the box of the start and the goal (m).
pub const EXTENT_M: f32 = 30.0;

/// Points farther than this horizontally (m) mark nothing, and columns clear up to it at most.
pub const RANGE_M: f32 = 20.0;

/// Points within this height (m) of the route's altitude mark their cells occupied.
pub const BAND_M: f32 = 0.75;

/// Cells nearer than this (m) to an occupied cell are blocked: about the clearance the
/// primitives keep (the drone's radius and the 1 m margin), and a cell's half-diagonal, so that
/// the way takes no gap the primitives would not fly through.
pub const CLEAR_M: f32 = 1.5;

/// Cells nearer than this (m) to an occupied cell cost up to [`PENALTY`] times more.
pub const SOFT_M: f32 = 3.0;

/// The extra cost of a cell next to an obstacle, as a multiple of its length.
pub const PENALTY: f32 = 3.0;

/// The way ends within this distance of the goal (m; the suites' reach radius).
pub const SLACK_M: f32 = 2.0;

/// Cells within this distance (m) of the drone are never blocked: it may stand near a wall.
pub const START_FREE_M: f32 = 1.5;

/// The pursuit point's distance along the way (m).
pub const PURSUIT_M: f32 = 5.0;

/// The way is planned again at least every this many frames.
pub const REPLAN_TICKS: u32 = 5;

/// A* gives up after expanding this many cells (the goal walled in): the goal's direction.
const MAX_EXPANDED: usize = 120_000;

/// Log-odds: a hit adds [`HIT`], a look through takes [`MISS`], within [`LO`]..=[`HI`]; a cell
/// is occupied above 0.
const HIT: i8 = 3;
const MISS: i8 = 1;
const LO: i8 = -4;
const HI: i8 = 12;

/// The flight's map at its altitude and the way to the goal on it (see the module doc).
#[derive(Clone, Debug, Default)]
pub struct Guide {
    /// The world position of cell (0, 0)'s corner, the grid's size, and its goal.
    origin: [f32; 2],
    w: usize,
    h: usize,
    goal: [f32; 2],
    odds: Vec<i8>,
    /// The frame that last hit / looked through each cell (each counts once a frame).
    hit_at: Vec<u32>,
    miss_at: Vec<u32>,
    frame: u32,
    /// Each column's points of a frame (reused).
    columns: Vec<([f32; 2], [f32; 2], f32)>,
    hits: Vec<usize>,
    /// The distance to the nearest occupied cell (m), at the last planning: exact below
    /// [`SOFT_M`], and [`SOFT_M`] or more where the exact distance is (see [`Guide::distances`]).
    dist: Vec<f32>,
    /// Since the last planning: the cells that became occupied, and whether one stopped being
    /// occupied (or the grid is new), which needs the whole transform again.
    added: Vec<usize>,
    stale: bool,
    /// The rectangle transformed when only cells were added (reused).
    local: Vec<f32>,
    /// Each cell centre's distance to the goal (m), for A* (once a flight).
    to_goal: Vec<f32>,
    /// A*'s cost so far, predecessor and closed set per cell (reused between plannings).
    cost: Vec<f32>,
    from: Vec<usize>,
    closed: Vec<bool>,
    /// The way (world points, from the drone's cell to the goal's) and frames since planned.
    way: Vec<[f32; 2]>,
    since: u32,
    /// The direction of the last [`Guide::direction`].
    last: Option<[f32; 3]>,
}

impl Guide {
    /// Forget the flight (a new one starts).
    pub fn clear(&mut self) {
        self.w = 0;
        self.h = 0;
        self.odds.clear();
        self.hit_at.clear();
        self.miss_at.clear();
        self.dist.clear();
        self.added.clear();
        self.stale = true;
        self.to_goal.clear();
        self.way.clear();
        self.frame = 0;
        self.since = 0;
        self.last = None;
    }

    /// The direction of the last [`Guide::direction`], if it found a way.
    pub fn last(&self) -> Option<[f32; 3]> {
        self.last
    }

    fn cell(&self, p: [f32; 2]) -> Option<usize> {
        let x = (p[0] - self.origin[0]) / CELL_M;
        let y = (p[1] - self.origin[1]) / CELL_M;
        // Not negative (nor NaN): the cast truncates, which is the floor there (and needs no
        // call to `floorf`, as the baseline x86-64 target has no rounding instruction).
        (x >= 0.0 && y >= 0.0 && (x as usize) < self.w && (y as usize) < self.h)
            .then(|| y as usize * self.w + x as usize)
    }

    fn centre(&self, i: usize) -> [f32; 2] {
        [
            self.origin[0] + ((i % self.w) as f32 + 0.5) * CELL_M,
            self.origin[1] + ((i / self.w) as f32 + 0.5) * CELL_M,
        ]
    }

    /// Make the grid for a flight from `position` to `goal` (once a flight; again should the
    /// goal change).
    fn ensure(&mut self, position: [f32; 3], goal: [f32; 3]) {
        if self.w > 0 && self.goal == [goal[0], goal[1]] {
            return;
        }
        self.clear();
        let lo = [
            position[0].min(goal[0]) - EXTENT_M,
            position[1].min(goal[1]) - EXTENT_M,
        ];
        let hi = [
            position[0].max(goal[0]) + EXTENT_M,
            position[1].max(goal[1]) + EXTENT_M,
        ];
        self.origin = lo;
        self.w = ((hi[0] - lo[0]) / CELL_M).ceil() as usize;
        self.h = ((hi[1] - lo[1]) / CELL_M).ceil() as usize;
        self.goal = [goal[0], goal[1]];
        let n = self.w * self.h;
        self.odds = vec![0; n];
        self.hit_at = vec![0; n];
        self.miss_at = vec![0; n];
        self.dist = vec![f32::INFINITY; n];
        self.to_goal = (0..n)
            .map(|i| {
                let c = self.centre(i);
                (c[0] - goal[0]).hypot(c[1] - goal[1])
            })
            .collect();
    }

    /// Add a frame (metric depth `image` seen with `m`) to the map of a flight to `goal`.
    pub(crate) fn insert(
        &mut self,
        image: &[f32],
        width: usize,
        height: usize,
        m: &Motion,
        goal: [f32; 3],
    ) {
        self.ensure(m.position, goal);
        self.frame += 1;
        let frame = self.frame;
        let [f, cx, cy] = m.pinhole;
        let r = m.rotation;
        let (lo, hi) = (m.hold_altitude - BAND_M, m.hold_altitude + BAND_M);
        let pos = [m.position[0], m.position[1]];
        self.columns.clear();
        self.hits.clear();
        for x in (0..width).step_by(2) {
            let a = -(x as f32 + 0.5 - cx) / f;
            let dir = [r[0][0] + a * r[1][0], r[0][1] + a * r[1][1]];
            let n = dir[0].hypot(dir[1]);
            if n < 1e-3 {
                continue;
            }
            let dir = [dir[0] / n, dir[1] / n];
            let mut clear = RANGE_M;
            for y in (0..height).step_by(2) {
                let d = image[y * width + x];
                if d.is_nan() {
                    // A pixel the method could not read: nothing seen through it.
                    clear = 0.0;
                    continue;
                }
                if !(d > 0.0 && d.is_finite()) {
                    continue;
                }
                let b = -(y as f32 + 0.5 - cy) / f;
                let w: [f32; 3] = std::array::from_fn(|k| {
                    m.position[k] + d * (r[0][k] + a * r[1][k] + b * r[2][k])
                });
                if w[2] < lo {
                    // The ground, or low things the route flies over: no obstacle, and the
                    // column sees farther above them.
                    continue;
                }
                let horiz = (w[0] - pos[0]).hypot(w[1] - pos[1]);
                clear = clear.min(horiz);
                if w[2] <= hi
                    && horiz < RANGE_M
                    && let Some(c) = self.cell([w[0], w[1]])
                    && self.hit_at[c] != frame
                {
                    self.hit_at[c] = frame;
                    self.hits.push(c);
                }
            }
            self.columns.push((pos, dir, clear));
        }
        // Looked through first, then the hits (a cell both hit and seen through is hit).
        for k in 0..self.columns.len() {
            let (p, dir, clear) = self.columns[k];
            let step = 0.5 * CELL_M;
            let n = ((clear - CELL_M) / step).max(0.0) as usize;
            for i in 0..n {
                let s = i as f32 * step;
                if let Some(c) = self.cell([p[0] + dir[0] * s, p[1] + dir[1] * s])
                    && self.hit_at[c] != frame
                    && self.miss_at[c] != frame
                {
                    self.miss_at[c] = frame;
                    self.set_odds(c, (self.odds[c] - MISS).max(LO));
                }
            }
        }
        for k in 0..self.hits.len() {
            let c = self.hits[k];
            self.set_odds(c, (self.odds[c] + HIT).min(HI));
        }
        self.since += 1;
    }

    /// Set cell `c`'s log-odds, noting for [`Guide::distances`] whether it became occupied or
    /// stopped being so.
    fn set_odds(&mut self, c: usize, odds: i8) {
        let was = self.odds[c];
        self.odds[c] = odds;
        if was <= 0 && odds > 0 {
            self.added.push(c);
        }
        self.stale |= was > 0 && odds <= 0;
    }

    /// The preferred unit direction (horizontal) from `m`'s position: towards the pursuit point
    /// of the way to the goal, planned again when due (see the module doc); `None` when no way
    /// is known (no frame yet, or the goal walled in).
    pub(crate) fn direction(&mut self, m: &Motion) -> Option<[f32; 3]> {
        if self.w == 0 {
            return None;
        }
        let pos = [m.position[0], m.position[1]];
        if self.since >= REPLAN_TICKS || self.way.is_empty() || self.way_blocked(pos) {
            self.plan(pos);
            self.since = 0;
        }
        self.last = self.pursue(pos);
        self.last
    }

    /// Whether the way ahead (its first [`PURSUIT_M`] * 2) crosses a cell now occupied, or the
    /// drone strayed from it.
    fn way_blocked(&self, pos: [f32; 2]) -> bool {
        let near = self
            .way
            .iter()
            .map(|q| (q[0] - pos[0]).hypot(q[1] - pos[1]))
            .fold(f32::INFINITY, f32::min);
        if near > 2.0 {
            return true;
        }
        let mut run = 0.0;
        let mut prev = pos;
        for q in &self.way {
            run += (q[0] - prev[0]).hypot(q[1] - prev[1]);
            prev = *q;
            if run > 2.0 * PURSUIT_M {
                break;
            }
            if self.cell(*q).is_some_and(|c| self.odds[c] > 0) {
                return true;
            }
        }
        false
    }

    /// The pursuit point's direction: the way's point nearest the drone, then [`PURSUIT_M`]
    /// along it (its end if shorter).
    fn pursue(&self, pos: [f32; 2]) -> Option<[f32; 3]> {
        let start = (0..self.way.len()).min_by(|&i, &j| {
            let d = |k: usize| (self.way[k][0] - pos[0]).hypot(self.way[k][1] - pos[1]);
            d(i).total_cmp(&d(j)).then(i.cmp(&j))
        })?;
        let mut run = 0.0;
        let mut target = self.way[start];
        for k in start + 1..self.way.len() {
            let (a, b) = (self.way[k - 1], self.way[k]);
            run += (b[0] - a[0]).hypot(b[1] - a[1]);
            target = b;
            if run >= PURSUIT_M {
                break;
            }
        }
        let d = [target[0] - pos[0], target[1] - pos[1]];
        let n = d[0].hypot(d[1]);
        if n < 1e-3 {
            // At the way's end: straight at the goal.
            let g = [self.goal[0] - pos[0], self.goal[1] - pos[1]];
            let ng = g[0].hypot(g[1]);
            return (ng > 1e-3).then(|| [g[0] / ng, g[1] / ng, 0.0]);
        }
        Some([d[0] / n, d[1] / n, 0.0])
    }

    /// The distance of every cell to the nearest occupied one (m; a two-pass chamfer transform,
    /// 1 and sqrt 2 cells), as far as planning reads it: below [`SOFT_M`] exactly (to the bit)
    /// the whole grid's transform, elsewhere [`SOFT_M`] or more.
    ///
    /// The whole grid is transformed only when a cell stopped being occupied since the last
    /// planning (or the grid is new). When cells were only added, the transform is run over the
    /// rectangle of the added cells grown by [`GROW`] cells, and its distances lower the old
    /// ones. A transform's value is the least of its paths' sums (each summed in path order,
    /// and addition is monotone); every path of the rectangle is one of the whole grid's, and a
    /// path that leaves the rectangle from a cell in the added ones' box is longer than
    /// [`SOFT_M`]: so below [`SOFT_M`] both give the same least sum, and the old distances keep
    /// the paths from the old cells.
    fn distances(&mut self) {
        let (w, h) = (self.w, self.h);
        if self.stale {
            for (d, &o) in self.dist.iter_mut().zip(&self.odds) {
                *d = if o > 0 { 0.0 } else { f32::INFINITY };
            }
            chamfer(&mut self.dist, w, h);
        } else if !self.added.is_empty() {
            let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
            for &c in &self.added {
                let (x, y) = (c % w, c / w);
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
            let (x0, y0) = (x0.saturating_sub(GROW), y0.saturating_sub(GROW));
            let (x1, y1) = ((x1 + GROW).min(w - 1), (y1 + GROW).min(h - 1));
            let (rw, rh) = (x1 - x0 + 1, y1 - y0 + 1);
            self.local.clear();
            for y in y0..=y1 {
                let row = &self.odds[y * w + x0..=y * w + x1];
                self.local
                    .extend(row.iter().map(|&o| if o > 0 { 0.0 } else { f32::INFINITY }));
            }
            chamfer(&mut self.local, rw, rh);
            for y in 0..rh {
                let row = &mut self.dist[(y0 + y) * w + x0..=(y0 + y) * w + x1];
                for (d, &l) in row.iter_mut().zip(&self.local[y * rw..(y + 1) * rw]) {
                    *d = lesser(*d, l);
                }
            }
        }
        self.stale = false;
        self.added.clear();
    }

    /// Plan the way from `pos` to the goal (A*, see the module doc); an empty way when none.
    fn plan(&mut self, pos: [f32; 2]) {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        self.way.clear();
        let Some(start) = self.cell(pos) else {
            return;
        };
        self.distances();
        let goal = self.goal;
        let to_goal = |p: [f32; 2]| (p[0] - goal[0]).hypot(p[1] - goal[1]);
        let n = self.w * self.h;
        let cell_to_goal = std::mem::take(&mut self.to_goal);
        let (mut cost, mut from, mut closed) = (
            std::mem::take(&mut self.cost),
            std::mem::take(&mut self.from),
            std::mem::take(&mut self.closed),
        );
        cost.clear();
        cost.resize(n, f32::INFINITY);
        from.clear();
        from.resize(n, usize::MAX);
        closed.clear();
        closed.resize(n, false);
        let mut heap = BinaryHeap::new();
        // Costs are positive: their bits order as they do.
        let key = |f: f32| f.max(0.0).to_bits();
        cost[start] = 0.0;
        heap.push(Reverse((key((to_goal(pos) - SLACK_M).max(0.0)), start)));
        let (w, h) = (self.w as isize, self.h as isize);
        let mut expanded = 0;
        let mut end = None;
        while let Some(Reverse((_, i))) = heap.pop() {
            if closed[i] {
                continue;
            }
            closed[i] = true;
            if cell_to_goal[i] <= SLACK_M {
                end = Some(i);
                break;
            }
            expanded += 1;
            if expanded > MAX_EXPANDED {
                break;
            }
            let (x, y) = ((i % self.w) as isize, (i / self.w) as isize);
            for (dx, dy) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w || ny >= h {
                    continue;
                }
                let j = ny as usize * self.w + nx as usize;
                if closed[j] {
                    continue;
                }
                let q = self.centre(j);
                let d = self.dist[j];
                if d < CLEAR_M
                    && cell_to_goal[j] > SLACK_M
                    && (q[0] - pos[0]).hypot(q[1] - pos[1]) > START_FREE_M
                {
                    continue;
                }
                let len = if dx != 0 && dy != 0 {
                    CELL_M * std::f32::consts::SQRT_2
                } else {
                    CELL_M
                };
                let soft = ((SOFT_M - d) / SOFT_M).clamp(0.0, 1.0);
                let g = cost[i] + len * (1.0 + PENALTY * soft);
                if g < cost[j] {
                    cost[j] = g;
                    from[j] = i;
                    heap.push(Reverse((key(g + (cell_to_goal[j] - SLACK_M).max(0.0)), j)));
                }
            }
        }
        if let Some(mut i) = end {
            let mut way = vec![self.centre(i)];
            while from[i] != usize::MAX {
                i = from[i];
                way.push(self.centre(i));
            }
            way.reverse();
            self.way = way;
        }
        (self.cost, self.from, self.closed) = (cost, from, closed);
        self.to_goal = cell_to_goal;
    }
}

/// How many cells [`Guide::distances`] grows the added cells' box by: a path that leaves it is
/// longer than [`SOFT_M`] by a cell at least.
const GROW: usize = (SOFT_M / CELL_M) as usize + 1;

/// The lesser of two distances. No NaN arises in the transform (sums of finite steps and
/// infinity), so a comparison stands in for `f32::min` and its NaN handling.
fn lesser(x: f32, y: f32) -> f32 {
    if y < x { y } else { x }
}

/// The two-pass chamfer transform (steps of [`CELL_M`] and its sqrt 2 multiple) of the `w` x
/// `h` grid `d`, in place: 0 at the occupied cells and infinity elsewhere on entry. Each row takes
/// the row before's candidates (independent of one another), then runs its own chain along the
/// row: the same sums and the same least of them as cell by cell.
fn chamfer(d: &mut [f32], w: usize, h: usize) {
    let (a, b) = (CELL_M, CELL_M * std::f32::consts::SQRT_2);
    let from_row = |d: &mut [f32], row: usize, other: usize| {
        for x in 0..w {
            let o = other + x;
            let mut v = lesser(d[row + x], d[o] + a);
            if x > 0 {
                v = lesser(v, d[o - 1] + b);
            }
            if x + 1 < w {
                v = lesser(v, d[o + 1] + b);
            }
            d[row + x] = v;
        }
    };
    for y in 0..h {
        let row = y * w;
        if y > 0 {
            from_row(d, row, row - w);
        }
        let mut prev = d[row];
        for v in &mut d[row + 1..row + w] {
            prev = lesser(*v, prev + a);
            *v = prev;
        }
    }
    for y in (0..h).rev() {
        let row = y * w;
        if y + 1 < h {
            from_row(d, row, row + w);
        }
        let mut prev = d[row + w - 1];
        for v in d[row..row + w - 1].iter_mut().rev() {
            prev = lesser(*v, prev + a);
            *v = prev;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The transform as it was written first: the whole grid, cell by cell, with `f32::min`.
    fn reference(odds: &[i8], w: usize, h: usize) -> Vec<f32> {
        let (a, b) = (CELL_M, CELL_M * std::f32::consts::SQRT_2);
        let mut dist: Vec<f32> = odds
            .iter()
            .map(|&o| if o > 0 { 0.0 } else { f32::INFINITY })
            .collect();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut v = dist[i];
                if x > 0 {
                    v = v.min(dist[i - 1] + a);
                }
                if y > 0 {
                    v = v.min(dist[i - w] + a);
                    if x > 0 {
                        v = v.min(dist[i - w - 1] + b);
                    }
                    if x + 1 < w {
                        v = v.min(dist[i - w + 1] + b);
                    }
                }
                dist[i] = v;
            }
        }
        for y in (0..h).rev() {
            for x in (0..w).rev() {
                let i = y * w + x;
                let mut v = dist[i];
                if x + 1 < w {
                    v = v.min(dist[i + 1] + a);
                }
                if y + 1 < h {
                    v = v.min(dist[i + w] + a);
                    if x + 1 < w {
                        v = v.min(dist[i + w + 1] + b);
                    }
                    if x > 0 {
                        v = v.min(dist[i + w - 1] + b);
                    }
                }
                dist[i] = v;
            }
        }
        dist
    }

    /// A small deterministic generator (the test needs no crate for it).
    struct Lcg(u64);
    impl Lcg {
        fn below(&mut self, n: usize) -> usize {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((self.0 >> 33) as usize) % n
        }
    }

    #[test]
    fn the_kept_transform_is_the_whole_grids_to_the_bit_below_the_soft_distance() {
        let mut g = Guide::default();
        g.ensure([0.0, 0.0, 3.0], [20.0, 7.0, 3.0]);
        let (w, h) = (g.w, g.h);
        let mut rng = Lcg(7);
        let mut wholes = 0;
        for round in 0..300 {
            // Mostly a few cells hit (a frame's new obstacle), now and then some cleared.
            for _ in 0..1 + rng.below(12) {
                let (x, y) = (rng.below(w), rng.below(h));
                // Clusters, as walls are: a run of cells along a row or a column.
                for k in 0..1 + rng.below(6) {
                    let c = if round % 2 == 0 {
                        y * w + (x + k).min(w - 1)
                    } else {
                        (y + k).min(h - 1) * w + x
                    };
                    g.set_odds(c, (g.odds[c] + HIT).min(HI));
                }
            }
            if rng.below(6) == 0 {
                for _ in 0..1 + rng.below(20) {
                    let c = rng.below(w * h);
                    g.set_odds(c, (g.odds[c] - 4 * MISS).max(LO));
                }
            }
            wholes += usize::from(g.stale);
            g.distances();
            let want = reference(&g.odds, w, h);
            for (i, (&got, &want)) in g.dist.iter().zip(&want).enumerate() {
                if want < SOFT_M {
                    assert_eq!(got.to_bits(), want.to_bits(), "round {round}, cell {i}");
                } else {
                    assert!(got >= SOFT_M, "round {round}, cell {i}: {got} for {want}");
                }
            }
        }
        // Both ways were taken: the whole grid, and the rectangles.
        assert!(wholes > 10 && wholes < 200, "{wholes} whole transforms");
    }

    #[test]
    fn an_obstacles_distances_are_the_chamfer_steps() {
        let mut g = Guide::default();
        g.ensure([0.0, 0.0, 3.0], [10.0, 0.0, 3.0]);
        g.distances();
        let c = 40 * g.w + 50;
        g.set_odds(c, HIT);
        g.distances();
        let sqrt2 = std::f32::consts::SQRT_2;
        assert_eq!(g.dist[c], 0.0);
        assert_eq!(g.dist[c + 1], CELL_M);
        assert_eq!(g.dist[c - 2 * g.w], 2.0 * CELL_M);
        assert_eq!(g.dist[c + g.w + 1], CELL_M * sqrt2);
        assert_eq!(g.dist[c + g.w + 2], CELL_M + CELL_M * sqrt2);
        // Cleared again: nothing is near any more.
        g.set_odds(c, 0);
        g.distances();
        assert!(g.dist.iter().all(|d| d.is_infinite()));
    }
}
