//! Pictures: contact sheets of chosen ticks and top-down maps of a world with flown paths.

use crate::colormap::depth_to_rgb;
use crate::plot::{PALETTE, ensure_font};
use crate::{RecordError, write_png_rgb};
use plotters::prelude::*;
use simrun_camera::Frame;
use simrun_planner::SectionRect;
use simrun_world::{Kind, Shape, World};
use std::path::Path;

/// Copies of what one tick saw, for a row of a [`contact_sheet`].
#[derive(Clone, Debug, PartialEq)]
pub struct SheetTick {
    /// Simulation time (s).
    pub time: f64,
    pub width: usize,
    pub height: usize,
    /// RGB8 row-major; `None` when the tick rendered no colour.
    pub rgb: Option<Vec<u8>>,
    /// Ground-truth planar depth (m, `inf` = sky).
    pub depth: Vec<f32>,
    /// The method's estimate (larger = farther; metres or relative 0-255).
    pub estimate: Vec<f32>,
    /// Optical flow as a colour wheel (RGB8), when the method uses flow.
    pub flow_rgb: Option<Vec<u8>>,
    /// The planner's chosen section.
    pub section: SectionRect,
    /// Extra text for the row (e.g. the decision's score); may be empty.
    pub label: String,
}

impl SheetTick {
    /// Copy a tick's frame, estimate and decision.
    pub fn capture(
        time: f64,
        frame: &Frame,
        estimate: &[f32],
        flow_rgb: Option<&[u8]>,
        section: SectionRect,
        label: impl Into<String>,
    ) -> Self {
        SheetTick {
            time,
            width: frame.width,
            height: frame.height,
            rgb: frame.has_rgb.then(|| frame.rgb.clone()),
            depth: frame.depth.clone(),
            estimate: estimate.to_vec(),
            flow_rgb: flow_rgb.map(|f| f.to_vec()),
            section,
            label: label.into(),
        }
    }
}

/// Column titles of a contact sheet.
pub const SHEET_COLUMNS: [&str; 5] = ["RGB", "depth", "estimate", "flow", "chosen section"];
const GAP: usize = 4;
const HEADER: usize = 24;

/// Pixel size of a contact sheet for `rows` ticks of `width` x `height` frames.
pub fn contact_sheet_size(width: usize, height: usize, rows: usize) -> (usize, usize) {
    let s = sheet_scale(width);
    (
        5 * width * s + 6 * GAP,
        HEADER + rows * (height * s + GAP) + GAP,
    )
}

/// Integer upscale so small frames still leave room for labels.
fn sheet_scale(width: usize) -> usize {
    if width >= 160 {
        1
    } else {
        160_usize.div_ceil(width.max(1)).min(8)
    }
}

/// Write a PNG with one row per tick: RGB | depth | estimate | flow | RGB with the chosen section drawn
/// (depth and estimate coloured like the recordings: turbo on `log2(1 + d) / 8`, near red, far blue,
/// sky black). Missing RGB or flow shows as a grey tile. All ticks must have the same frame size.
pub fn contact_sheet(path: &Path, ticks: &[SheetTick]) -> Result<(), RecordError> {
    let Some(first) = ticks.first() else {
        return Err(RecordError::invalid(path, "no ticks for the contact sheet"));
    };
    let (w, h) = (first.width, first.height);
    let n = w * h;
    if n == 0 {
        return Err(RecordError::invalid(path, "empty frame"));
    }
    for (i, t) in ticks.iter().enumerate() {
        let ok = t.width == w
            && t.height == h
            && t.depth.len() == n
            && t.estimate.len() == n
            && t.rgb.as_ref().is_none_or(|v| v.len() == 3 * n)
            && t.flow_rgb.as_ref().is_none_or(|v| v.len() == 3 * n);
        if !ok {
            return Err(RecordError::invalid(
                path,
                format!("tick {i}: images do not match the first tick's {w}x{h} frame"),
            ));
        }
    }
    let s = sheet_scale(w);
    let (tw, th) = (w * s, h * s);
    let (sw, sh) = contact_sheet_size(w, h, ticks.len());
    let mut buf = vec![255u8; sw * sh * 3];
    let mut colour = Vec::new();
    let tile_x = |c: usize| GAP + c * (tw + GAP);
    let tile_y = |r: usize| HEADER + r * (th + GAP);
    for (r, t) in ticks.iter().enumerate() {
        let y = tile_y(r);
        match &t.rgb {
            Some(rgb) => {
                blit(&mut buf, sw, tile_x(0), y, rgb, w, h, s);
                blit(&mut buf, sw, tile_x(4), y, rgb, w, h, s);
            }
            None => {
                grey(&mut buf, sw, tile_x(0), y, tw, th);
                // The section over the depth image when there is no colour.
                depth_to_rgb(&t.depth, &mut colour);
                blit(&mut buf, sw, tile_x(4), y, &colour, w, h, s);
            }
        }
        depth_to_rgb(&t.depth, &mut colour);
        blit(&mut buf, sw, tile_x(1), y, &colour, w, h, s);
        depth_to_rgb(&t.estimate, &mut colour);
        blit(&mut buf, sw, tile_x(2), y, &colour, w, h, s);
        match &t.flow_rgb {
            Some(f) => blit(&mut buf, sw, tile_x(3), y, f, w, h, s),
            None => grey(&mut buf, sw, tile_x(3), y, tw, th),
        }
    }
    ensure_font();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (sw as u32, sh as u32)).into_drawing_area();
        let font = ("sans-serif", 15).into_font().color(&BLACK);
        for (c, title) in SHEET_COLUMNS.iter().enumerate() {
            root.draw(&Text::new(*title, (tile_x(c) as i32 + 4, 4), font.clone()))
                .map_err(|e| RecordError::draw(path, e))?;
        }
        let small = ("sans-serif", 13).into_font().color(&WHITE);
        for (r, t) in ticks.iter().enumerate() {
            let (x, y) = (tile_x(4) as i32, tile_y(r) as i32);
            let sec = t.section;
            let rect = [
                (x + (sec.x0 * s) as i32, y + (sec.y0 * s) as i32),
                (x + (sec.x1 * s) as i32 - 1, y + (sec.y1 * s) as i32 - 1),
            ];
            root.draw(&Rectangle::new(rect, RGBColor(255, 40, 40).stroke_width(2)))
                .map_err(|e| RecordError::draw(path, e))?;
            let cx = x + ((sec.x0 + sec.x1) * s / 2) as i32;
            let cy = y + ((sec.y0 + sec.y1) * s / 2) as i32;
            root.draw(&Circle::new((cx, cy), 3, RGBColor(255, 40, 40).filled()))
                .map_err(|e| RecordError::draw(path, e))?;
            let label = format!("t = {:.2} s {}", t.time, t.label);
            let (x0, y0) = (tile_x(0) as i32, tile_y(r) as i32);
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + tw as i32 - 1, y0 + 17)],
                BLACK.mix(0.55).filled(),
            ))
            .map_err(|e| RecordError::draw(path, e))?;
            root.draw(&Text::new(label, (x0 + 3, y0 + 2), small.clone()))
                .map_err(|e| RecordError::draw(path, e))?;
            for (c, missing) in [(0, t.rgb.is_none()), (3, t.flow_rgb.is_none())] {
                if missing {
                    let text = if c == 0 { "no RGB" } else { "no flow" };
                    let p = (tile_x(c) as i32 + 6, tile_y(r) as i32 + th as i32 / 2);
                    root.draw(&Text::new(text, p, ("sans-serif", 15).into_font()))
                        .map_err(|e| RecordError::draw(path, e))?;
                }
            }
        }
        root.present().map_err(|e| RecordError::draw(path, e))?;
    }
    write_png_rgb(path, sw, sh, &buf)
}

/// Copy an RGB8 `w` x `h` image into `dst` (row stride `dw` pixels) at `(x, y)`, scaled by `s`.
#[allow(clippy::too_many_arguments)]
fn blit(dst: &mut [u8], dw: usize, x: usize, y: usize, src: &[u8], w: usize, h: usize, s: usize) {
    for row in 0..h * s {
        let sr = row / s;
        let d0 = ((y + row) * dw + x) * 3;
        if s == 1 {
            dst[d0..d0 + 3 * w].copy_from_slice(&src[sr * w * 3..(sr + 1) * w * 3]);
        } else {
            for col in 0..w * s {
                let si = (sr * w + col / s) * 3;
                dst[d0 + col * 3..d0 + col * 3 + 3].copy_from_slice(&src[si..si + 3]);
            }
        }
    }
}

fn grey(dst: &mut [u8], dw: usize, x: usize, y: usize, w: usize, h: usize) {
    for row in 0..h {
        let d0 = ((y + row) * dw + x) * 3;
        dst[d0..d0 + 3 * w].fill(200);
    }
}

/// One flight on a [`top_down_map`] (world `x`, `y` in metres).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct MapPath {
    pub points: Vec<[f32; 2]>,
    pub start: [f32; 2],
    pub goal: [f32; 2],
    /// Where the flight collided, if it did.
    pub collision: Option<[f32; 2]>,
}

/// Fill colour of an obstacle kind on the map.
pub fn kind_colour(kind: Kind) -> [u8; 3] {
    match kind {
        Kind::Ground => [196, 186, 150],
        Kind::Road => [120, 120, 125],
        Kind::Water => [110, 160, 220],
        Kind::Building => [150, 105, 85],
        Kind::House => [190, 120, 80],
        Kind::Roof => [160, 70, 60],
        Kind::Tree => [60, 140, 60],
        Kind::Trunk => [110, 80, 50],
        Kind::Pole => [60, 60, 70],
        Kind::Lamp => [230, 200, 60],
        Kind::Car => [200, 50, 160],
        Kind::Rock => [130, 125, 115],
        Kind::Wall => [170, 160, 150],
        Kind::Fence => [150, 120, 90],
        Kind::Block => [100, 110, 170],
        Kind::Mesh => [120, 90, 160],
    }
}

/// Pixel side of the map area (the square flight region plus a margin).
pub const MAP_SIDE: usize = 1000;
const MAP_TOP: usize = 36;
const MAP_BOTTOM: usize = 34;

/// Pixel size of a [`top_down_map`] PNG.
pub fn top_down_map_size() -> (usize, usize) {
    (MAP_SIDE, MAP_TOP + MAP_SIDE + MAP_BOTTOM)
}

fn convex_hull(mut p: Vec<(f32, f32)>) -> Vec<(f32, f32)> {
    p.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: (f32, f32), a: (f32, f32), b: (f32, f32)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f32, f32)> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let it: Box<dyn Iterator<Item = &(f32, f32)>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in it {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Write a top-down PNG of `world` (obstacle footprints filled by kind colour, taller ones on top;
/// ground-level flat ones such as roads, water and slabs lighter) with each flight's path as a line, its
/// start (green dot), goal (blue ring) and collision (red cross), the flight region's outline and a
/// scale bar.
pub fn top_down_map(path: &Path, world: &World, flights: &[MapPath]) -> Result<(), RecordError> {
    let mut ext = world.half_extent.max(1.0);
    for f in flights {
        for p in f
            .points
            .iter()
            .chain([&f.start, &f.goal])
            .chain(f.collision.iter())
        {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(RecordError::invalid(path, "a flight point is not finite"));
            }
            ext = ext.max(p[0].abs()).max(p[1].abs());
        }
    }
    let ext = ext * 1.04;
    let scale = MAP_SIDE as f32 / (2.0 * ext);
    let to_px = |x: f32, y: f32| -> (i32, i32) {
        (
            ((x + ext) * scale).round() as i32,
            ((ext - y) * scale).round() as i32,
        )
    };
    let (w, h) = top_down_map_size();
    let mut buf = vec![255u8; w * h * 3];
    ensure_font();
    let draw_err = |e: DrawingAreaErrorKind<_>| RecordError::draw(path, e);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        // The map itself, clipped to its square; title, legend and scale bar go on `root`.
        let map = root
            .clone()
            .shrink((0, MAP_TOP as u32), (MAP_SIDE as u32, MAP_SIDE as u32));
        let lighten = |c: [u8; 3], f: f32| {
            RGBColor(
                (c[0] as f32 + (255.0 - c[0] as f32) * f) as u8,
                (c[1] as f32 + (255.0 - c[1] as f32) * f) as u8,
                (c[2] as f32 + (255.0 - c[2] as f32) * f) as u8,
            )
        };
        map.draw(&Rectangle::new(
            [(0, 0), (MAP_SIDE as i32, MAP_SIDE as i32)],
            lighten(kind_colour(Kind::Ground), 0.6).filled(),
        ))
        .map_err(draw_err)?;
        // Flat ground-level obstacles first, then the rest by height.
        let mut order: Vec<(bool, f32, usize)> = world
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let (_, hi) = o.aabb();
                let flat = hi.z < 0.5 || matches!(o.kind, Kind::Ground | Kind::Road | Kind::Water);
                (!flat, hi.z, i)
            })
            .collect();
        order.sort_by(|a, b| {
            a.0.cmp(&b.0)
                .then(a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal))
        });
        for (tall, _, i) in order {
            let o = &world.obstacles[i];
            let c = kind_colour(o.kind);
            let fill = if tall {
                lighten(c, 0.0)
            } else {
                lighten(c, 0.45)
            };
            let edge = lighten([c[0] / 2, c[1] / 2, c[2] / 2], 0.0);
            match &o.shape {
                Shape::Cuboid { half_extents } => {
                    let e = *half_extents;
                    let mut pts = Vec::with_capacity(8);
                    for sx in [-1.0, 1.0] {
                        for sy in [-1.0, 1.0] {
                            for sz in [-1.0, 1.0] {
                                let p = o.position + o.rotation * (glam::Vec3::new(sx, sy, sz) * e);
                                pts.push((p.x, p.y));
                            }
                        }
                    }
                    let px: Vec<(i32, i32)> = convex_hull(pts)
                        .into_iter()
                        .map(|(x, y)| to_px(x, y))
                        .collect();
                    map.draw(&Polygon::new(px.clone(), fill.filled()))
                        .map_err(draw_err)?;
                    if tall {
                        let mut closed = px;
                        closed.push(closed[0]);
                        map.draw(&PathElement::new(closed, edge.stroke_width(1)))
                            .map_err(draw_err)?;
                    }
                }
                Shape::Cylinder { radius, .. }
                | Shape::Cone { radius, .. }
                | Shape::Sphere { radius } => {
                    let r = ((radius * scale).round() as i32).max(1);
                    let (x, y) = to_px(o.position.x, o.position.y);
                    map.draw(&Circle::new((x, y), r, fill.filled()))
                        .map_err(draw_err)?;
                    if tall && r > 2 {
                        map.draw(&Circle::new((x, y), r, edge.stroke_width(1)))
                            .map_err(draw_err)?;
                    }
                }
                Shape::Mesh(m) => {
                    for t in &m.triangles {
                        let px: Vec<(i32, i32)> = t
                            .iter()
                            .filter_map(|&k| m.vertices.get(k as usize))
                            .map(|v| {
                                let p = o.position + o.rotation * glam::Vec3::from_array(*v);
                                to_px(p.x, p.y)
                            })
                            .collect();
                        if px.len() == 3 {
                            map.draw(&Polygon::new(px, fill.filled()))
                                .map_err(draw_err)?;
                        }
                    }
                }
            }
        }
        // Flight region outline.
        let he = world.half_extent;
        let (a, b) = (to_px(-he, he), to_px(he, -he));
        map.draw(&Rectangle::new([a, b], BLACK.mix(0.6).stroke_width(1)))
            .map_err(draw_err)?;
        // Paths, starts, goals, collisions.
        for (k, f) in flights.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let pts: Vec<(i32, i32)> = f.points.iter().map(|p| to_px(p[0], p[1])).collect();
            if pts.len() >= 2 {
                map.draw(&PathElement::new(pts, colour.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            let s = to_px(f.start[0], f.start[1]);
            map.draw(&Circle::new(s, 5, RGBColor(20, 170, 40).filled()))
                .map_err(draw_err)?;
            map.draw(&Circle::new(s, 5, BLACK.stroke_width(1)))
                .map_err(draw_err)?;
            let g = to_px(f.goal[0], f.goal[1]);
            map.draw(&Circle::new(g, 7, RGBColor(20, 80, 230).stroke_width(3)))
                .map_err(draw_err)?;
            if let Some(c) = f.collision {
                let (x, y) = to_px(c[0], c[1]);
                for (dx, dy) in [(7, 7), (7, -7)] {
                    map.draw(&PathElement::new(
                        vec![(x - dx, y - dy), (x + dx, y + dy)],
                        RGBColor(230, 20, 20).stroke_width(3),
                    ))
                    .map_err(draw_err)?;
                }
            }
        }
        // Title and legend.
        let title = format!(
            "{} (seed {}), {} obstacles, {} flights",
            world.name,
            world.seed,
            world.obstacles.len(),
            flights.len()
        );
        root.draw(&Text::new(title, (10, 8), ("sans-serif", 18).into_font()))
            .map_err(draw_err)?;
        let lx = w as i32 - 330;
        root.draw(&Circle::new((lx, 18), 5, RGBColor(20, 170, 40).filled()))
            .map_err(draw_err)?;
        root.draw(&Text::new(
            "start",
            (lx + 10, 10),
            ("sans-serif", 15).into_font(),
        ))
        .map_err(draw_err)?;
        root.draw(&Circle::new(
            (lx + 70, 18),
            7,
            RGBColor(20, 80, 230).stroke_width(3),
        ))
        .map_err(draw_err)?;
        root.draw(&Text::new(
            "goal",
            (lx + 82, 10),
            ("sans-serif", 15).into_font(),
        ))
        .map_err(draw_err)?;
        for (dx, dy) in [(6, 6), (6, -6)] {
            root.draw(&PathElement::new(
                vec![(lx + 140 - dx, 18 - dy), (lx + 140 + dx, 18 + dy)],
                RGBColor(230, 20, 20).stroke_width(3),
            ))
            .map_err(draw_err)?;
        }
        root.draw(&Text::new(
            "collision",
            (lx + 152, 10),
            ("sans-serif", 15).into_font(),
        ))
        .map_err(draw_err)?;
        // Scale bar: a 1-2-5 length near a fifth of the map.
        let target = 2.0 * ext / 5.0;
        let mag = 10f32.powf(target.log10().floor());
        let len = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * mag)
            .rfind(|&l| l <= target)
            .unwrap_or(mag);
        let y = (MAP_TOP + MAP_SIDE + 18) as i32;
        let x0 = 20;
        let x1 = x0 + (len * scale).round() as i32;
        root.draw(&Rectangle::new([(x0, y - 3), (x1, y + 3)], BLACK.filled()))
            .map_err(draw_err)?;
        for x in [x0, x1] {
            root.draw(&PathElement::new(
                vec![(x, y - 8), (x, y + 8)],
                BLACK.stroke_width(2),
            ))
            .map_err(draw_err)?;
        }
        root.draw(&Text::new(
            format!("{len} m"),
            (x1 + 10, y - 8),
            ("sans-serif", 16).into_font(),
        ))
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    write_png_rgb(path, w, h, &buf)
}
