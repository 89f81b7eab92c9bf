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
    /// The distance to the nearest occupied cell (m), at the last planning.
    dist: Vec<f32>,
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
        let x = ((p[0] - self.origin[0]) / CELL_M).floor();
        let y = ((p[1] - self.origin[1]) / CELL_M).floor();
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
            let n = ((clear - CELL_M) / step).floor().max(0.0) as usize;
            for i in 0..n {
                let s = i as f32 * step;
                if let Some(c) = self.cell([p[0] + dir[0] * s, p[1] + dir[1] * s])
                    && self.hit_at[c] != frame
                    && self.miss_at[c] != frame
                {
                    self.miss_at[c] = frame;
                    self.odds[c] = (self.odds[c] - MISS).max(LO);
                }
            }
        }
        for k in 0..self.hits.len() {
            let c = self.hits[k];
            self.odds[c] = (self.odds[c] + HIT).min(HI);
        }
        self.since += 1;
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
    /// 1 and sqrt 2 cells).
    fn distances(&mut self) {
        let (w, h) = (self.w, self.h);
        let (a, b) = (CELL_M, CELL_M * std::f32::consts::SQRT_2);
        for (d, &o) in self.dist.iter_mut().zip(&self.odds) {
            *d = if o > 0 { 0.0 } else { f32::INFINITY };
        }
        let dist = &mut self.dist;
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
            let c = self.centre(i);
            if to_goal(c) <= SLACK_M {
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
                let near_start = (q[0] - pos[0]).hypot(q[1] - pos[1]) <= START_FREE_M;
                let d = self.dist[j];
                if d < CLEAR_M && !near_start && to_goal(q) > SLACK_M {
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
                    heap.push(Reverse((key(g + (to_goal(q) - SLACK_M).max(0.0)), j)));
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
    }
}
