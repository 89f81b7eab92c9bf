//! The CPU z-buffer rasteriser: pure Rust, single-threaded per frame, deterministic.

use crate::{
    CameraPose, FAR_PLANE, Frame, Intrinsics, NEAR_PLANE, RenderError, Renderer, Scene, shade_lit,
    sky_color, sun_direction,
};
use glam::{Vec2, Vec3};

const SKY: u32 = u32::MAX;
const GROUND: u32 = u32::MAX - 1;

/// Scanline-free edge-function rasteriser with a z-buffer of planar depth. Depth is interpolated as
/// `1/depth` (affine in screen space), so it is exact for planar triangles up to f32 rounding. Triangles
/// are clipped against the near plane; the ground plane is intersected per pixel. Colour is shaded once
/// per visible pixel (deferred), only when asked for.
#[derive(Debug)]
pub struct CpuRenderer {
    /// How triangles are scanned ([`RasterPath::Fast`] by default). Every path gives the same frame,
    /// bit for bit.
    pub path: RasterPath,
    /// Skip objects whose bounding sphere lies behind everything drawn so far (conservative: the
    /// depth image is the same either way). On by default.
    pub occlusion_culling: bool,
    /// Objects wholly beyond this depth are skipped ([`Renderer::set_depth_limit`]).
    pub depth_limit: f32,
    ids: Vec<u32>,
    cam: Vec<Vec3>,
    /// `cam` projected to the screen.
    screen: Vec<SV>,
    /// Visible objects of this frame: (nearest possible depth, object index).
    order: Vec<(f32, u32)>,
    /// Largest depth in each 16x16 tile, for occlusion culling.
    tile_max: Vec<f32>,
    dirty: Vec<bool>,
    dirty_list: Vec<u32>,
    /// Per-pixel camera-frame rays (forward component 1), cached for one intrinsics.
    rays: Vec<Vec3>,
    rays_for: Option<Intrinsics>,
    /// `rays` turned into the world frame for this frame's pose.
    world_rays: Vec<Vec3>,
}

impl Default for CpuRenderer {
    fn default() -> Self {
        CpuRenderer {
            path: RasterPath::default(),
            occlusion_culling: true,
            depth_limit: f32::INFINITY,
            ids: Vec::new(),
            cam: Vec::new(),
            screen: Vec::new(),
            order: Vec::new(),
            tile_max: Vec::new(),
            dirty: Vec::new(),
            dirty_list: Vec::new(),
            rays: Vec::new(),
            rays_for: None,
            world_rays: Vec::new(),
        }
    }
}

impl CpuRenderer {
    pub fn new() -> Self {
        Self::default()
    }
}

/// How [`CpuRenderer`] scans a triangle's bounding box. Both paths evaluate the same edge functions
/// with the same floating-point operations in the same order for every pixel, so they give the same
/// frame bit for bit (tested on all four worlds); only the speed differs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RasterPath {
    /// One pixel at a time, row by row: the reference.
    Scalar,
    /// Eight rows at a time, one per SIMD lane (AVX2 where the CPU has it, found at run time;
    /// otherwise the same code for the target's baseline vectors).
    #[default]
    Fast,
}

impl RasterPath {
    pub fn name(self) -> &'static str {
        match self {
            RasterPath::Scalar => "scalar",
            RasterPath::Fast => "fast",
        }
    }
}

/// The scan actually run: [`RasterPath`] resolved against the CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scan {
    Scalar,
    Lanes,
    #[cfg(target_arch = "x86_64")]
    LanesAvx2,
}

impl Scan {
    fn resolve(path: RasterPath) -> Scan {
        match path {
            RasterPath::Scalar => Scan::Scalar,
            RasterPath::Fast => {
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") {
                    return Scan::LanesAvx2;
                }
                Scan::Lanes
            }
        }
    }
}

struct Target<'a> {
    w: usize,
    h: usize,
    depth: &'a mut [f32],
    ids: &'a mut [u32],
    /// Tiles written since the occlusion tiles were last refreshed (flag per tile, and their list).
    tiles_w: usize,
    dirty: &'a mut [bool],
    dirty_list: &'a mut Vec<u32>,
    scan: Scan,
}

/// Screen-space vertex: pixel coordinates and inverse planar depth.
#[derive(Clone, Copy, Debug)]
struct SV {
    x: f32,
    y: f32,
    iz: f32,
}

impl Renderer for CpuRenderer {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn set_depth_limit(&mut self, metres: f32) {
        self.depth_limit = metres;
    }

    fn render(
        &mut self,
        scene: &Scene,
        k: &Intrinsics,
        pose: &CameraPose,
        want_rgb: bool,
        out: &mut Frame,
    ) -> Result<(), RenderError> {
        let (w, h) = (k.width, k.height);
        if w == 0 || h == 0 {
            return Err(RenderError {
                renderer: "cpu",
                message: "image size must be non-zero".into(),
            });
        }
        out.width = w;
        out.height = h;
        out.depth.resize(w * h, f32::INFINITY);
        self.ids.resize(w * h, SKY);
        if self.rays_for != Some(*k) {
            self.rays.clear();
            for row in 0..h {
                for col in 0..w {
                    self.rays.push(k.ray(col as f32 + 0.5, row as f32 + 0.5));
                }
            }
            self.rays_for = Some(*k);
        }
        let rot = pose.rotation;
        let inv = rot.inverse();
        let pos = pose.position;

        // Ground plane z = 0: planar depth t where pos.z + t * (R ray).z = 0.
        let down = Vec3::new(rot.x_axis_z(), rot.y_axis_z(), rot.z_axis_z());
        let ground = pos.z > 0.0;
        for ((r, d), id) in self.rays.iter().zip(&mut out.depth).zip(&mut self.ids) {
            let dz = down.dot(*r);
            let t = if ground && dz < 0.0 {
                -pos.z / dz
            } else {
                f32::INFINITY
            };
            (*d, *id) = if t < FAR_PLANE {
                (t, GROUND)
            } else {
                (f32::INFINITY, SKY)
            };
        }

        // Frustum side planes (camera frame), inward normals, through the origin.
        let tl = k.cx / k.fx;
        let tr = (w as f32 - k.cx) / k.fx;
        let tt = k.cy / k.fy;
        let tb = (h as f32 - k.cy) / k.fy;
        let planes = [
            Vec3::new(tl, -1.0, 0.0).normalize(), // left edge (y <= tl x)
            Vec3::new(tr, 1.0, 0.0).normalize(),  // right edge (-y <= tr x)
            Vec3::new(tt, 0.0, -1.0).normalize(), // top edge
            Vec3::new(tb, 0.0, 1.0).normalize(),  // bottom edge
        ];

        // Frustum culling, then front-to-back order for occlusion culling.
        self.order.clear();
        let far = FAR_PLANE.min(self.depth_limit);
        for (i, obj) in scene.objects.iter().enumerate() {
            let c = inv * (obj.center - pos);
            let r = obj.radius;
            if c.x + r < NEAR_PLANE || c.x - r > far {
                continue;
            }
            if planes.iter().any(|n| n.dot(c) < -r) {
                continue;
            }
            self.order.push((c.x - r, i as u32));
        }
        self.order
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
        self.tile_max.clear();
        self.tile_max.resize(tw * th, 0.0);
        for ty in 0..th {
            for tx in 0..tw {
                self.tile_max[ty * tw + tx] = tile_max(&out.depth, w, h, tx, ty);
            }
        }

        self.dirty.clear();
        self.dirty.resize(tw * th, false);
        self.dirty_list.clear();
        let mut target = Target {
            w,
            h,
            depth: &mut out.depth,
            ids: &mut self.ids,
            tiles_w: tw,
            dirty: &mut self.dirty,
            dirty_list: &mut self.dirty_list,
            scan: Scan::resolve(self.path),
        };
        for &(dmin, oi) in &self.order {
            let obj = &scene.objects[oi as usize];
            let c = inv * (obj.center - pos);
            let r = obj.radius;
            // Screen tiles the bounding sphere can cover (only when wholly in front of the camera).
            let tiles = if dmin > NEAR_PLANE && self.occlusion_culling {
                let (xl, xh) = (dmin, c.x + r);
                let ys = [
                    (c.y - r) / xl,
                    (c.y - r) / xh,
                    (c.y + r) / xl,
                    (c.y + r) / xh,
                ];
                let zs = [
                    (c.z - r) / xl,
                    (c.z - r) / xh,
                    (c.z + r) / xl,
                    (c.z + r) / xh,
                ];
                let (ymin, ymax) = min_max(&ys);
                let (zmin, zmax) = min_max(&zs);
                let u0 = k.cx - k.fx * ymax;
                let u1 = k.cx - k.fx * ymin;
                let v0 = k.cy - k.fy * zmax;
                let v1 = k.cy - k.fy * zmin;
                let tx0 = (u0.max(0.0) as usize / TILE).min(tw - 1);
                let tx1 = (u1.clamp(0.0, w as f32 - 1.0) as usize / TILE).min(tw - 1);
                let ty0 = (v0.max(0.0) as usize / TILE).min(th - 1);
                let ty1 = (v1.clamp(0.0, h as f32 - 1.0) as usize / TILE).min(th - 1);
                Some((tx0, tx1, ty0, ty1))
            } else {
                None
            };
            if let Some((tx0, tx1, ty0, ty1)) = tiles {
                let hidden =
                    (ty0..=ty1).all(|ty| (tx0..=tx1).all(|tx| self.tile_max[ty * tw + tx] < dmin));
                if hidden {
                    continue;
                }
            }
            let v0 = obj.first_vertex as usize;
            let vn = obj.vertex_count as usize;
            self.cam.clear();
            self.cam.extend(
                scene.positions[v0..v0 + vn]
                    .iter()
                    .map(|p| inv * (*p - pos)),
            );
            // Each vertex projected once, for the triangles wholly in front of the near plane.
            self.screen.clear();
            self.screen.extend(self.cam.iter().map(|q| project(k, *q)));
            let t0 = obj.first_triangle as usize;
            for ti in t0..t0 + obj.triangle_count as usize {
                let tri = scene.triangles[ti];
                if !obj.two_sided {
                    let a = scene.positions[tri[0] as usize];
                    if scene.normals[ti].dot(a - pos) >= 0.0 {
                        continue;
                    }
                }
                let i = [
                    tri[0] as usize - v0,
                    tri[1] as usize - v0,
                    tri[2] as usize - v0,
                ];
                let p = [self.cam[i[0]], self.cam[i[1]], self.cam[i[2]]];
                if p.iter().all(|q| q.x >= NEAR_PLANE) {
                    let sv = [self.screen[i[0]], self.screen[i[1]], self.screen[i[2]]];
                    raster(&mut target, sv, ti as u32);
                } else {
                    draw_clipped(&mut target, k, p, ti as u32);
                }
            }
            // Refresh the occlusion tiles this object wrote to.
            for &t in target.dirty_list.iter() {
                let t = t as usize;
                self.tile_max[t] = tile_max(target.depth, w, h, t % tw, t / tw);
                target.dirty[t] = false;
            }
            target.dirty_list.clear();
        }

        // World-frame rays of this pose, for the exact depths and the colour; without colour only the
        // triangle pixels need theirs, turned where they are used.
        self.world_rays.clear();
        if want_rgb {
            self.world_rays.extend(self.rays.iter().map(|r| rot * *r));
        }

        // Exact depth of each visible triangle pixel from its plane: the interpolated 1/depth loses
        // precision on large triangles clipped by the near plane. Neighbouring pixels mostly share a
        // triangle, whose plane terms are looked up once per run of pixels (the same floats).
        let mut last = u32::MAX;
        let (mut n, mut num) = (Vec3::ZERO, 0.0f32);
        for i in 0..w * h {
            let id = self.ids[i];
            if id >= GROUND {
                continue;
            }
            if id != last {
                last = id;
                n = scene.normals[id as usize];
                let a = scene.positions[scene.triangles[id as usize][0] as usize];
                num = n.dot(a - pos);
            }
            let ray = if want_rgb {
                self.world_rays[i]
            } else {
                rot * self.rays[i]
            };
            let t = num / n.dot(ray);
            let d = out.depth[i];
            if t.is_finite() && t > 0.0 && (t - d).abs() <= 0.01 * d {
                out.depth[i] = t;
            }
        }

        out.has_rgb = want_rgb;
        if want_rgb {
            out.rgb.resize(w * h * 3, 0);
            let atm = &scene.atmosphere;
            let sun = sun_direction(atm);
            for i in 0..w * h {
                let ray = self.world_rays[i];
                let id = self.ids[i];
                let c = if id == SKY {
                    sky_color(atm, ray)
                } else {
                    let d = out.depth[i];
                    let p = pos + ray * d;
                    let dist = ray.length() * d;
                    if id == GROUND {
                        // On the plane exactly: the pattern's cells must not flicker with rounding.
                        let p = Vec3::new(p.x, p.y, 0.0);
                        shade_lit(atm, sun, &scene.ground, p, Vec3::Z, dist)
                    } else {
                        let mut n = scene.normals[id as usize];
                        if n.dot(ray) > 0.0 {
                            n = -n;
                        }
                        let m = &scene.materials[scene.triangle_material[id as usize] as usize];
                        shade_lit(atm, sun, m, p, n, dist)
                    }
                };
                out.rgb[i * 3..i * 3 + 3].copy_from_slice(&c);
            }
        }
        Ok(())
    }
}

/// Side of the square occlusion tiles (px).
const TILE: usize = 16;

fn tile_max(depth: &[f32], w: usize, h: usize, tx: usize, ty: usize) -> f32 {
    let (x0, x1) = (tx * TILE, ((tx + 1) * TILE).min(w));
    let mut m: f32 = 0.0;
    if x1 - x0 == TILE {
        // Lane-wise maxima of whole tile rows, then across the lanes: the same maximum (depths are
        // never NaN; a NaN would be skipped here as `f32::max` skips it), but vectorised.
        let mut acc = [0.0f32; TILE];
        for y in ty * TILE..((ty + 1) * TILE).min(h) {
            let row = &depth[y * w + x0..y * w + x1];
            for (a, &d) in acc.iter_mut().zip(row) {
                *a = if d > *a { d } else { *a };
            }
        }
        for a in acc {
            m = m.max(a);
        }
        return m;
    }
    for y in ty * TILE..((ty + 1) * TILE).min(h) {
        for d in &depth[y * w + x0..y * w + x1] {
            m = m.max(*d);
        }
    }
    m
}

fn min_max(v: &[f32; 4]) -> (f32, f32) {
    v.iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        })
}

trait QuatZ {
    fn x_axis_z(&self) -> f32;
    fn y_axis_z(&self) -> f32;
    fn z_axis_z(&self) -> f32;
}

impl QuatZ for glam::Quat {
    // World z component of each rotated camera axis: (R e_i).z.
    fn x_axis_z(&self) -> f32 {
        (*self * Vec3::X).z
    }
    fn y_axis_z(&self) -> f32 {
        (*self * Vec3::Y).z
    }
    fn z_axis_z(&self) -> f32 {
        (*self * Vec3::Z).z
    }
}

/// Screen position and inverse depth of a camera-frame point in front of the camera.
#[inline(always)]
fn project(k: &Intrinsics, q: Vec3) -> SV {
    SV {
        x: k.cx - k.fx * q.y / q.x,
        y: k.cy - k.fy * q.z / q.x,
        iz: 1.0 / q.x,
    }
}

/// Clip a camera-frame triangle against the near plane and rasterise the pieces.
fn draw_clipped(t: &mut Target, k: &Intrinsics, p: [Vec3; 3], id: u32) {
    let inside = [
        p[0].x >= NEAR_PLANE,
        p[1].x >= NEAR_PLANE,
        p[2].x >= NEAR_PLANE,
    ];
    let n_in = inside.iter().filter(|b| **b).count();
    if n_in == 0 {
        return;
    }
    let proj = |q: Vec3| project(k, q);
    if n_in == 3 {
        raster(t, [proj(p[0]), proj(p[1]), proj(p[2])], id);
        return;
    }
    // Sutherland-Hodgman against x = NEAR_PLANE.
    let mut poly: [Vec3; 4] = [Vec3::ZERO; 4];
    let mut n = 0;
    for i in 0..3 {
        let a = p[i];
        let b = p[(i + 1) % 3];
        let (ia, ib) = (inside[i], inside[(i + 1) % 3]);
        if ia {
            poly[n] = a;
            n += 1;
        }
        if ia != ib {
            let s = (NEAR_PLANE - a.x) / (b.x - a.x);
            poly[n] = a + (b - a) * s;
            poly[n].x = NEAR_PLANE;
            n += 1;
        }
    }
    let sv: Vec<SV> = poly[..n].iter().map(|q| proj(*q)).collect();
    for i in 1..n - 1 {
        raster(t, [sv[0], sv[i], sv[i + 1]], id);
    }
}

fn edge(a: Vec2, b: Vec2, p: Vec2) -> f32 {
    (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)
}

fn raster(t: &mut Target, v: [SV; 3], id: u32) {
    let a = Vec2::new(v[0].x, v[0].y);
    let b = Vec2::new(v[1].x, v[1].y);
    let c = Vec2::new(v[2].x, v[2].y);
    let area = edge(a, b, c);
    if area == 0.0 || !area.is_finite() {
        return;
    }
    let minx = a.x.min(b.x).min(c.x);
    let maxx = a.x.max(b.x).max(c.x);
    let miny = a.y.min(b.y).min(c.y);
    let maxy = a.y.max(b.y).max(c.y);
    // Pixel centres inside the box: col + 0.5 in [minx, maxx].
    let c0 = ((minx - 0.5).ceil().max(0.0)) as usize;
    let c1 = ((maxx - 0.5).floor().min(t.w as f32 - 1.0)) as isize;
    let r0 = ((miny - 0.5).ceil().max(0.0)) as usize;
    let r1 = ((maxy - 0.5).floor().min(t.h as f32 - 1.0)) as isize;
    if c1 < c0 as isize || r1 < r0 as isize {
        return;
    }
    let (c1, r1) = (c1 as usize, r1 as usize);
    let inv_area = 1.0 / area;
    // Edge functions are affine: e(p) = e(p0) + dx * (x - x0) + dy * (y - y0).
    let p0 = Vec2::new(c0 as f32 + 0.5, r0 as f32 + 0.5);
    let s = Setup {
        c0,
        c1,
        r0,
        r1,
        inv_area,
        e_dx: [b.y - c.y, c.y - a.y, a.y - b.y],
        e_dy: [c.x - b.x, a.x - c.x, b.x - a.x],
        row_e: [edge(b, c, p0), edge(c, a, p0), edge(a, b, p0)],
        iz: [v[0].iz, v[1].iz, v[2].iz],
    };
    match t.scan {
        Scan::Scalar => scan_scalar(t, &s, id),
        Scan::Lanes => scan_lanes(t, &s, id),
        // SAFETY: `Scan::LanesAvx2` is chosen only when the CPU reports AVX2.
        #[cfg(target_arch = "x86_64")]
        Scan::LanesAvx2 => unsafe { scan_lanes_avx2(t, &s, id) },
    }
}

/// A triangle's scan: its pixel box, edge functions at the first pixel centre and their steps.
struct Setup {
    c0: usize,
    c1: usize,
    r0: usize,
    r1: usize,
    inv_area: f32,
    e_dx: [f32; 3],
    e_dy: [f32; 3],
    row_e: [f32; 3],
    /// Inverse depth at the three vertices.
    iz: [f32; 3],
}

/// Depth-test pixel `(row, col)` at depth `d` and write it.
#[inline(always)]
fn plot(t: &mut Target, row: usize, col: usize, d: f32, id: u32) {
    let i = row * t.w + col;
    if d < t.depth[i] && (NEAR_PLANE * 0.999..=FAR_PLANE).contains(&d) {
        t.depth[i] = d;
        t.ids[i] = id;
        let tile = (row / TILE) * t.tiles_w + col / TILE;
        if !t.dirty[tile] {
            t.dirty[tile] = true;
            t.dirty_list.push(tile as u32);
        }
    }
}

/// The reference scan: row by row, each row's edge values stepped along by additions.
fn scan_scalar(t: &mut Target, s: &Setup, id: u32) {
    let mut row_e = s.row_e;
    for row in s.r0..=s.r1 {
        let mut e = row_e;
        for col in s.c0..=s.c1 {
            let w0 = e[0] * s.inv_area;
            let w1 = e[1] * s.inv_area;
            let w2 = e[2] * s.inv_area;
            if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                let iz = w0 * s.iz[0] + w1 * s.iz[1] + w2 * s.iz[2];
                plot(t, row, col, 1.0 / iz, id);
            }
            e[0] += s.e_dx[0];
            e[1] += s.e_dx[1];
            e[2] += s.e_dx[2];
        }
        row_e[0] += s.e_dy[0];
        row_e[1] += s.e_dy[1];
        row_e[2] += s.e_dy[2];
    }
}

/// Rows scanned together, one per lane.
const LANES: usize = 8;

/// [`scan_scalar`] with [`LANES`] rows side by side: lane `j` holds row `r + j`'s edge values, which
/// start from the same chain of row steps and take the same column steps, so every pixel sees the
/// very floats the scalar scan computes. The per-lane loops are written for the compiler to vectorise.
// Lane-indexed loops are the point: each is one vector operation.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn scan_lanes(t: &mut Target, s: &Setup, id: u32) {
    let mut row_e = s.row_e;
    let mut row = s.r0;
    while row <= s.r1 {
        let n = (s.r1 + 1 - row).min(LANES);
        let mut e = [[0.0f32; LANES]; 3];
        for j in 0..LANES {
            for k in 0..3 {
                e[k][j] = row_e[k];
                row_e[k] += s.e_dy[k];
            }
        }
        // Lanes past the box's last row never pass.
        let mut live = [0.0f32; LANES];
        for (j, l) in live.iter_mut().enumerate() {
            *l = if j < n { 0.0 } else { f32::NAN };
        }
        for col in s.c0..=s.c1 {
            let mut inside = [false; LANES];
            let mut w = [[0.0f32; LANES]; 3];
            for j in 0..LANES {
                w[0][j] = e[0][j] * s.inv_area;
                w[1][j] = e[1][j] * s.inv_area;
                w[2][j] = e[2][j] * s.inv_area;
                inside[j] = w[0][j] >= live[j] && w[1][j] >= 0.0 && w[2][j] >= 0.0;
            }
            if inside.iter().any(|&b| b) {
                let mut d = [0.0f32; LANES];
                for j in 0..LANES {
                    d[j] = 1.0 / (w[0][j] * s.iz[0] + w[1][j] * s.iz[1] + w[2][j] * s.iz[2]);
                }
                for j in 0..n {
                    if inside[j] {
                        plot(t, row + j, col, d[j], id);
                    }
                }
            }
            for k in 0..3 {
                for j in 0..LANES {
                    e[k][j] += s.e_dx[k];
                }
            }
        }
        row += LANES;
    }
}

/// [`scan_lanes`] compiled for AVX2 (eight `f32` lanes). No fused multiply-add is formed (Rust does
/// not contract), so the results are the portable path's.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scan_lanes_avx2(t: &mut Target, s: &Setup, id: u32) {
    scan_lanes(t, s, id)
}
