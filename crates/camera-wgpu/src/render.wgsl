// simrun-camera-wgpu shaders.
//
// Pass 1 (`vs_geom` / `fs_geom`): rasterise the scene triangles with a reversed-Z Depth32Float buffer for
// visibility; each fragment writes its planar depth (bit pattern) and triangle id + 1 into an Rg32Uint
// target. Integer targets are renderable on every backend (R32Float is not on GL).
//
// Pass 2 (`cs_resolve`, compute): per pixel, intersect the ray with the ground plane z = 0 analytically,
// keep the nearer of ground and triangle (triangle wins only when strictly nearer, as in the CPU
// renderer), and shade with the model of `simrun_camera::shade`, followed step by step (u32 wrapping
// arithmetic and f32 only). Writes planar depth bits (+inf for sky) and packed RGB8 to storage buffers.

struct Camera {
    // Columns of the inverse rotation (world -> camera), w unused.
    inv0: vec4<f32>,
    inv1: vec4<f32>,
    inv2: vec4<f32>,
    // Columns of the rotation (camera -> world), w unused.
    rot0: vec4<f32>,
    rot1: vec4<f32>,
    rot2: vec4<f32>,
    // xyz: camera position (world).
    pos: vec4<f32>,
    // xyz: world z component of each rotated camera axis, ((R e_x).z, (R e_y).z, (R e_z).z).
    down: vec4<f32>,
    // xyz: normalised direction towards the sun; w: fog distance (m, 0 = no fog).
    sun_fog: vec4<f32>,
    // fx, fy, cx, cy.
    intr: vec4<f32>,
    // Clip-space coefficients: clip.x = cx0 * x + cx1 * y, clip.y = cy0 * x + cy1 * z.
    clip: vec4<f32>,
    // Reversed-Z: depth_ndc = za / x + zb (1 at the near plane, 0 at the far plane); near, far.
    zrange: vec4<f32>,
    // Sky colour at the horizon (rgb, 0..255), w unused.
    horizon: vec4<f32>,
    // Sky colour at the zenith (rgb, 0..255), w unused.
    zenith: vec4<f32>,
    // width, height, want_rgb (0/1), index of the ground material.
    dims: vec4<u32>,
};

struct Triangle {
    // Flat outward normal.
    n: vec3<f32>,
    material: u32,
};

struct Material {
    // Base colour (0..255).
    color: vec3<f32>,
    // 0 plain, 1 noise, 2 windows, 3 checker, 4 stripes.
    kind: u32,
    // Pattern parameters: noise (scale, amount), windows (spacing, floor), checker (size, amount),
    // stripes (period, width).
    a: f32,
    b: f32,
    pad0: f32,
    pad1: f32,
};

@group(0) @binding(0) var<uniform> cam: Camera;

// ---------------------------------------------------------------------------------------------------
// Pass 1: geometry.

struct GeomOut {
    @builtin(position) clip: vec4<f32>,
    // Planar depth, perspective-correct: interpolates 1/depth affinely in screen space, like the CPU.
    @location(0) depth: f32,
    @location(1) @interpolate(flat) id: u32,
};

@vertex
fn vs_geom(@location(0) p: vec3<f32>, @location(1) id: u32) -> GeomOut {
    let d = p - cam.pos.xyz;
    let c = cam.inv0.xyz * d.x + cam.inv1.xyz * d.y + cam.inv2.xyz * d.z;
    var o: GeomOut;
    // u = cx - fx y / x maps to ndc_x = 2 u / W - 1; v = cy - fy z / x to ndc_y = 1 - 2 v / H.
    o.clip = vec4<f32>(
        cam.clip.x * c.x + cam.clip.y * c.y,
        cam.clip.z * c.x + cam.clip.w * c.z,
        cam.zrange.x + cam.zrange.y * c.x,
        c.x,
    );
    o.depth = c.x;
    o.id = id;
    return o;
}

@fragment
fn fs_geom(in: GeomOut) -> @location(0) vec2<u32> {
    return vec2<u32>(bitcast<u32>(in.depth), in.id + 1u);
}

// ---------------------------------------------------------------------------------------------------
// Pass 2: ground, sky, shading.

@group(1) @binding(0) var geom: texture_2d<u32>;
@group(1) @binding(1) var<storage, read> tris: array<Triangle>;
@group(1) @binding(2) var<storage, read> mats: array<Material>;
@group(1) @binding(3) var<storage, read_write> out_depth: array<u32>;
@group(1) @binding(4) var<storage, read_write> out_rgb: array<u32>;

const INF_BITS: u32 = 0x7f800000u;

// simrun_camera::hash3.
fn hash3(x: i32, y: i32, z: i32) -> f32 {
    var h = u32(x) * 0x8da6b343u + u32(y) * 0xd8163841u + u32(z) * 0xcb1ab31fu;
    h = h ^ (h >> 13u);
    h = h * 0x5bd1e995u;
    h = h ^ (h >> 15u);
    return f32(h >> 8u) / 16777216.0;
}

fn cell(p: vec3<f32>, size: f32) -> vec3<i32> {
    let q = p / size;
    return vec3<i32>(floor(q));
}

// simrun_camera::pattern_factor: (factor, marking as 0/1).
fn pattern_factor(m: Material, p: vec3<f32>, n: vec3<f32>) -> vec2<f32> {
    switch m.kind {
        case 1u: {
            let c = cell(p, m.a);
            return vec2<f32>(1.0 + m.b * (2.0 * hash3(c.x, c.y, c.z) - 1.0), 0.0);
        }
        case 2u: {
            if abs(n.z) > 0.5 {
                let c = cell(p, 1.0);
                return vec2<f32>(0.85 + 0.1 * hash3(c.x, c.y, c.z), 0.0);
            }
            let spacing = m.a;
            let fl = m.b;
            let s = p.x * -n.y + p.y * n.x;
            let fs = s / spacing - floor(s / spacing);
            let fz = p.z / fl - floor(p.z / fl);
            if fs > 0.2 && fs < 0.8 && fz > 0.3 && fz < 0.85 {
                let lit = hash3(i32(floor(s / spacing)), i32(floor(p.z / fl)), 7);
                return vec2<f32>(0.3 + 0.35 * lit, 0.0);
            }
            return vec2<f32>(1.0, 0.0);
        }
        case 3u: {
            let c = cell(p, m.a);
            // rem_euclid(2) == 1 is the low bit in two's complement (the sum wraps like the CPU's).
            let odd = ((c.x + c.y + c.z) & 1) == 1;
            return vec2<f32>(select(1.0 - m.b, 1.0 + m.b, odd), 0.0);
        }
        case 4u: {
            let period = m.a;
            let fx = p.x / period - floor(p.x / period);
            let fy = p.y / period - floor(p.y / period);
            let w = m.b / period;
            return vec2<f32>(1.0, select(0.0, 1.0, fx < w || fy < w));
        }
        default: {
            return vec2<f32>(1.0, 0.0);
        }
    }
}

// simrun_camera::sky_color.
fn sky_color(dir: vec3<f32>) -> vec3<u32> {
    let dz = dir.z * (1.0 / sqrt(dot(dir, dir)));
    let t = sqrt(clamp(dz, 0.0, 1.0));
    let h = cam.horizon.xyz;
    let z = cam.zenith.xyz;
    return vec3<u32>(h + (z - h) * t + 0.5);
}

// simrun_camera::shade.
fn shade(m: Material, p: vec3<f32>, n: vec3<f32>, distance: f32) -> vec3<u32> {
    let light = 0.45 + 0.55 * max(dot(n, cam.sun_fog.xyz), 0.0);
    // Patterns are sampled 1 mm inside the surface, so that a face lying on a cell boundary (a roof at
    // z = 8 with 1 m cells) does not take its cell from rounding. Same as shade.rs.
    let pf = pattern_factor(m, p - n * 1e-3, n);
    var fog = 0.0;
    if cam.sun_fog.w > 0.0 {
        fog = 1.0 - exp(-distance / cam.sun_fog.w);
    }
    var base = m.color;
    if pf.y > 0.5 {
        base = vec3<f32>(235.0);
    }
    let c = min(base * pf.x * light, vec3<f32>(255.0));
    let h = cam.horizon.xyz;
    return vec3<u32>(clamp(c + (h - c) * fog + 0.5, vec3<f32>(0.0), vec3<f32>(255.0)));
}

@compute @workgroup_size(8, 8, 1)
fn cs_resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = cam.dims.x;
    let hgt = cam.dims.y;
    if gid.x >= w || gid.y >= hgt {
        return;
    }
    let i = gid.y * w + gid.x;
    // Intrinsics::ray through the pixel centre.
    let u = f32(gid.x) + 0.5;
    let v = f32(gid.y) + 0.5;
    let ray = vec3<f32>(1.0, -(u - cam.intr.z) / cam.intr.x, -(v - cam.intr.w) / cam.intr.y);

    // Ground plane z = 0.
    let pz = cam.pos.z;
    let dz = dot(cam.down.xyz, ray);
    var ground = false;
    var t = 0.0;
    if pz > 0.0 && dz < 0.0 {
        t = -pz / dz;
        ground = t < cam.zrange.w;
    }

    // Nearest triangle, if strictly nearer than the ground.
    let g = textureLoad(geom, vec2<i32>(i32(gid.x), i32(gid.y)), 0).xy;
    var tri = 0u;
    if g.y != 0u {
        let d = bitcast<f32>(g.x);
        if !ground || d < t {
            tri = g.y;
            t = d;
        }
    }
    let hit = ground || tri != 0u;
    out_depth[i] = select(INF_BITS, bitcast<u32>(t), hit);

    if cam.dims.z == 0u {
        return;
    }
    let rw = cam.rot0.xyz * ray.x + cam.rot1.xyz * ray.y + cam.rot2.xyz * ray.z;
    var c: vec3<u32>;
    if !hit {
        c = sky_color(rw);
    } else {
        let p = cam.pos.xyz + rw * t;
        let dist = length(rw) * t;
        if tri == 0u {
            // The ground point lies exactly on z = 0 (the computed p.z is +-epsilon, whose sign would flip
            // the pattern's z cell, e.g. the checker parity, from pixel to pixel).
            c = shade(mats[cam.dims.w], vec3<f32>(p.xy, 0.0), vec3<f32>(0.0, 0.0, 1.0), dist);
        } else {
            let tr = tris[tri - 1u];
            var n = tr.n;
            if dot(n, rw) > 0.0 {
                n = -n;
            }
            c = shade(mats[tr.material], p, n, dist);
        }
    }
    out_rgb[i] = c.x | (c.y << 8u) | (c.z << 16u);
}
