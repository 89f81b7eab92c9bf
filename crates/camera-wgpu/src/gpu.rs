//! Adapter selection, scene upload, the two passes and read-back.

use std::fmt;
use std::ops::Range;
use std::sync::{Arc, Mutex};

use bytemuck::{Pod, Zeroable};
use glam::{Mat3, Vec3};
use simrun_camera::{
    CameraPose, FAR_PLANE, Frame, Intrinsics, NEAR_PLANE, RenderError, Renderer, Scene,
};
use simrun_world::{Material, Pattern};
use wgpu::util::DeviceExt;

const NAME: &str = "wgpu";
const SHADER: &str = include_str!("render.wgsl");
const GEOM_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const WORKGROUP: u32 = 8;

fn err(message: impl Into<String>) -> RenderError {
    RenderError {
        renderer: NAME,
        message: message.into(),
    }
}

/// How [`WgpuRenderer::new`] picks an adapter.
#[derive(Clone, Debug)]
pub struct WgpuOptions {
    /// Accept a software adapter ([`wgpu::DeviceType::Cpu`], e.g. Mesa's lavapipe/llvmpipe). Hardware
    /// adapters are always preferred.
    pub allow_software: bool,
    /// Backends to consider. The default is every backend compiled in, overridden by the `WGPU_BACKEND`
    /// environment variable (e.g. `vulkan`, `gl`).
    pub backends: wgpu::Backends,
    /// Among several hardware adapters, prefer discrete (`HighPerformance`) or integrated (`LowPower`)
    /// ones.
    pub power_preference: wgpu::PowerPreference,
}

impl Default for WgpuOptions {
    fn default() -> Self {
        WgpuOptions {
            allow_software: false,
            backends: wgpu::Backends::all().with_env(),
            power_preference: wgpu::PowerPreference::HighPerformance,
        }
    }
}

impl WgpuOptions {
    /// Defaults, but accepting a software adapter (tests, CI without a GPU).
    pub fn allow_software() -> Self {
        WgpuOptions {
            allow_software: true,
            ..Self::default()
        }
    }
}

/// What an adapter is, for logging.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AdapterSummary {
    /// Adapter name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)` or `NVIDIA GeForce RTX 4090`.
    pub name: String,
    /// `vulkan`, `metal`, `dx12` or `gl`.
    pub backend: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` or `Other`.
    pub device_type: String,
    /// Driver name and version information.
    pub driver: String,
    /// Whether this is a software rasteriser ([`wgpu::DeviceType::Cpu`]).
    pub software: bool,
}

impl AdapterSummary {
    fn from_info(i: &wgpu::AdapterInfo) -> Self {
        AdapterSummary {
            name: i.name.clone(),
            backend: i.backend.to_string(),
            device_type: format!("{:?}", i.device_type),
            driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
            software: i.device_type == wgpu::DeviceType::Cpu,
        }
    }
}

impl fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({}, {}", self.name, self.backend, self.device_type)?;
        if !self.driver.is_empty() {
            write!(f, ", {}", self.driver)?;
        }
        write!(f, ")")
    }
}

fn new_instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    desc.flags = wgpu::InstanceFlags::from_build_config().with_env();
    wgpu::Instance::new(desc)
}

/// Whether an adapter can run this renderer (compute shaders for the resolve pass).
fn usable(a: &wgpu::Adapter) -> bool {
    let d = a.get_downlevel_capabilities();
    d.flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
        && a.limits().max_storage_buffers_per_shader_stage >= 4
}

/// Lower is better.
fn rank(i: &wgpu::AdapterInfo, pref: wgpu::PowerPreference) -> (u32, u32) {
    use wgpu::DeviceType as D;
    let ty = match (i.device_type, pref) {
        (D::DiscreteGpu, wgpu::PowerPreference::LowPower) => 1,
        (D::IntegratedGpu, wgpu::PowerPreference::LowPower) => 0,
        (D::DiscreteGpu, _) => 0,
        (D::IntegratedGpu, _) => 1,
        (D::VirtualGpu, _) => 2,
        (D::Other, _) => 3,
        (D::Cpu, _) => 4,
    };
    let backend = match i.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        wgpu::Backend::Gl => 1,
        _ => 2,
    };
    (ty, backend)
}

/// Usable adapters (and the instance each belongs to), best first. Native backends (Vulkan, Metal, DX12)
/// are enumerated first; GL only when they offer nothing acceptable (`allow_software`) or no hardware
/// adapter (`!allow_software`), which keeps GL/EGL start-up (and its warnings) off most machines.
fn candidates(
    backends: wgpu::Backends,
    allow_software: bool,
    pref: wgpu::PowerPreference,
    seen: &mut Vec<AdapterSummary>,
) -> Vec<(wgpu::Instance, wgpu::Adapter)> {
    let mut out: Vec<(wgpu::Instance, wgpu::Adapter)> = Vec::new();
    for group in [
        backends & wgpu::Backends::PRIMARY,
        backends & !wgpu::Backends::PRIMARY,
    ] {
        if group.is_empty() || !out.is_empty() {
            continue;
        }
        let instance = new_instance(group);
        for a in pollster::block_on(instance.enumerate_adapters(group)) {
            let info = a.get_info();
            seen.push(AdapterSummary::from_info(&info));
            if usable(&a) && (allow_software || info.device_type != wgpu::DeviceType::Cpu) {
                out.push((instance.clone(), a));
            }
        }
    }
    out.sort_by_key(|(_, a)| rank(&a.get_info(), pref));
    out
}

/// Every usable adapter the default backends (or `WGPU_BACKEND`) expose, best first, for logging. GL is
/// listed only when the native backends offer none.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let opts = WgpuOptions::allow_software();
    candidates(opts.backends, true, opts.power_preference, &mut Vec::new())
        .iter()
        .map(|(_, a)| AdapterSummary::from_info(&a.get_info()))
        .collect()
}

/// Whether a real GPU adapter (anything but [`wgpu::DeviceType::Cpu`]) that can run this renderer
/// exists. For `--renderer auto`: wgpu where this is true, else the CPU renderer.
pub fn hardware_adapter_available() -> bool {
    let opts = WgpuOptions::default();
    !candidates(opts.backends, false, opts.power_preference, &mut Vec::new()).is_empty()
}

/// Camera uniform; the layout matches `struct Camera` in `render.wgsl` (all members 16 bytes).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    inv: [[f32; 4]; 3],
    rot: [[f32; 4]; 3],
    pos: [f32; 4],
    down: [f32; 4],
    sun_fog: [f32; 4],
    intr: [f32; 4],
    clip: [f32; 4],
    zrange: [f32; 4],
    horizon: [f32; 4],
    zenith: [f32; 4],
    dims: [u32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GpuVertex {
    p: [f32; 3],
    triangle: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GpuTriangle {
    n: [f32; 3],
    material: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GpuMaterial {
    color: [f32; 3],
    kind: u32,
    a: f32,
    b: f32,
    pad: [f32; 2],
}

impl GpuMaterial {
    fn new(m: &Material) -> Self {
        let (kind, a, b) = match m.pattern {
            Pattern::Plain => (0, 0.0, 0.0),
            Pattern::Noise { scale, amount } => (1, scale, amount),
            Pattern::Windows { spacing, floor } => (2, spacing, floor),
            Pattern::Checker { size, amount } => (3, size, amount),
            Pattern::Stripes { period, width } => (4, period, width),
        };
        GpuMaterial {
            color: m.color.map(f32::from),
            kind,
            a,
            b,
            pad: [0.0; 2],
        }
    }
}

fn v4(v: Vec3) -> [f32; 4] {
    [v.x, v.y, v.z, 0.0]
}

/// A scene resident on the GPU.
struct GpuScene {
    id: u64,
    triangles: usize,
    vertices: usize,
    vertex_buf: Option<wgpu::Buffer>,
    tri_buf: wgpu::Buffer,
    mat_buf: wgpu::Buffer,
    ground_material: u32,
}

/// Per-size targets and buffers.
struct Targets {
    width: u32,
    height: u32,
    geom_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    out_depth: wgpu::Buffer,
    out_rgb: wgpu::Buffer,
    /// Depth bits then packed RGB, `4 * w * h` bytes each.
    staging: wgpu::Buffer,
}

/// The wgpu renderer. Create once (adapter and device setup takes a while); render many frames.
pub struct WgpuRenderer {
    _instance: wgpu::Instance,
    adapter: wgpu::Adapter,
    info: AdapterSummary,
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// First uncaptured device error (validation, out of memory) or device loss since the last check.
    errors: Arc<Mutex<Option<String>>>,
    geom_culled: wgpu::RenderPipeline,
    geom_two_sided: wgpu::RenderPipeline,
    resolve: wgpu::ComputePipeline,
    resolve_bgl: wgpu::BindGroupLayout,
    uniform_buf: wgpu::Buffer,
    uniform_bind: wgpu::BindGroup,
    scene: Option<GpuScene>,
    targets: Option<Targets>,
    /// Depends on `scene` and `targets`; dropped when either changes.
    resolve_bind: Option<wgpu::BindGroup>,
    culled_ranges: Vec<Range<u32>>,
    two_sided_ranges: Vec<Range<u32>>,
}

impl fmt::Debug for WgpuRenderer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("WgpuRenderer")
            .field("adapter", &self.info)
            .finish_non_exhaustive()
    }
}

impl WgpuRenderer {
    /// Pick the best usable adapter (hardware first; software only if `opts.allow_software`), open a
    /// device and build the pipelines.
    pub fn new(opts: WgpuOptions) -> Result<WgpuRenderer, RenderError> {
        let mut seen = Vec::new();
        let adapters = candidates(
            opts.backends,
            opts.allow_software,
            opts.power_preference,
            &mut seen,
        );
        let seen: Vec<String> = seen.iter().map(|a| a.to_string()).collect();
        let mut failures = Vec::new();
        for (instance, adapter) in adapters {
            let info = AdapterSummary::from_info(&adapter.get_info());
            match Self::with_adapter(instance, adapter) {
                Ok(r) => return Ok(r),
                Err(e) => failures.push(format!("{info}: {}", e.message)),
            }
        }
        Err(err(if failures.is_empty() {
            format!(
                "no usable wgpu adapter (software {}; adapters seen: [{}])",
                if opts.allow_software {
                    "allowed"
                } else {
                    "not allowed"
                },
                seen.join("; ")
            )
        } else {
            format!("no adapter opened a device: {}", failures.join("; "))
        }))
    }

    fn with_adapter(
        instance: wgpu::Instance,
        adapter: wgpu::Adapter,
    ) -> Result<WgpuRenderer, RenderError> {
        let info = AdapterSummary::from_info(&adapter.get_info());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("simrun-camera-wgpu"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| err(format!("request_device: {e}")))?;

        let errors = Arc::new(Mutex::new(None::<String>));
        {
            let errors = errors.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                let mut g = errors.lock().unwrap_or_else(|p| p.into_inner());
                g.get_or_insert_with(|| e.to_string());
            }));
        }
        {
            let errors = errors.clone();
            device.set_device_lost_callback(move |reason, msg| {
                let mut g = errors.lock().unwrap_or_else(|p| p.into_inner());
                g.get_or_insert_with(|| format!("device lost ({reason:?}): {msg}"));
            });
        }

        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("simrun-camera-wgpu shaders"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });

        let uniform_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera uniform"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(size_of::<CameraUniform>() as u64),
                },
                count: None,
            }],
        });
        let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let resolve_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("resolve"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Uint,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                storage(1, true),
                storage(2, true),
                storage(3, false),
                storage(4, false),
            ],
        });

        let uniform_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera uniform"),
            size: size_of::<CameraUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let uniform_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera uniform"),
            layout: &uniform_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform_buf.as_entire_binding(),
            }],
        });

        let geom_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("geometry"),
            bind_group_layouts: &[Some(&uniform_bgl)],
            immediate_size: 0,
        });
        let resolve_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("resolve"),
            bind_group_layouts: &[Some(&uniform_bgl), Some(&resolve_bgl)],
            immediate_size: 0,
        });

        let attributes = [
            wgpu::VertexAttribute {
                format: wgpu::VertexFormat::Float32x3,
                offset: 0,
                shader_location: 0,
            },
            wgpu::VertexAttribute {
                format: wgpu::VertexFormat::Uint32,
                offset: 12,
                shader_location: 1,
            },
        ];
        let geom_pipeline = |label, cull_mode| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&geom_layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs_geom"),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: size_of::<GpuVertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &attributes,
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    // Outward faces are counter-clockwise seen from outside; the projection keeps the
                    // orientation (image u right = camera -y, v up = camera z).
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    // Reversed Z: nearer is larger.
                    depth_compare: Some(wgpu::CompareFunction::Greater),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some("fs_geom"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: GEOM_FORMAT,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let geom_culled = geom_pipeline("geometry (back faces culled)", Some(wgpu::Face::Back));
        let geom_two_sided = geom_pipeline("geometry (two-sided)", None);
        let resolve = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("resolve"),
            layout: Some(&resolve_layout),
            module: &module,
            entry_point: Some("cs_resolve"),
            compilation_options: Default::default(),
            cache: None,
        });

        let r = WgpuRenderer {
            _instance: instance,
            adapter,
            info,
            device,
            queue,
            errors,
            geom_culled,
            geom_two_sided,
            resolve,
            resolve_bgl,
            uniform_buf,
            uniform_bind,
            scene: None,
            targets: None,
            resolve_bind: None,
            culled_ranges: Vec::new(),
            two_sided_ranges: Vec::new(),
        };
        r.check_errors()?;
        Ok(r)
    }

    /// The adapter in use, for logging.
    pub fn adapter_info(&self) -> &AdapterSummary {
        &self.info
    }

    /// The full wgpu adapter description.
    pub fn wgpu_adapter_info(&self) -> wgpu::AdapterInfo {
        self.adapter.get_info()
    }

    /// Whether the adapter in use is a software rasteriser.
    pub fn is_software(&self) -> bool {
        self.info.software
    }

    fn check_errors(&self) -> Result<(), RenderError> {
        let mut g = self.errors.lock().unwrap_or_else(|p| p.into_inner());
        match g.take() {
            Some(m) => Err(err(m)),
            None => Ok(()),
        }
    }

    fn upload_scene(&mut self, scene: &Scene) -> Result<(), RenderError> {
        if let Some(s) = &self.scene
            && s.id == scene.id
            && s.triangles == scene.triangles.len()
            && s.vertices == scene.positions.len()
        {
            return Ok(());
        }
        let n = scene.triangles.len();
        if scene.normals.len() != n || scene.triangle_material.len() != n {
            return Err(err("scene: normals/materials do not match the triangles"));
        }
        let nm = scene.materials.len();
        let mut vertices = Vec::with_capacity(3 * n);
        let mut tris = Vec::with_capacity(n.max(1));
        for (ti, t) in scene.triangles.iter().enumerate() {
            for &i in t {
                let p = *scene
                    .positions
                    .get(i as usize)
                    .ok_or_else(|| err("scene: triangle index out of range"))?;
                vertices.push(GpuVertex {
                    p: p.to_array(),
                    triangle: ti as u32,
                });
            }
            let m = scene.triangle_material[ti];
            if m as usize >= nm {
                return Err(err("scene: material index out of range"));
            }
            tris.push(GpuTriangle {
                n: scene.normals[ti].to_array(),
                material: m,
            });
        }
        if tris.is_empty() {
            tris.push(GpuTriangle::zeroed());
        }
        let mut mats: Vec<GpuMaterial> = scene.materials.iter().map(GpuMaterial::new).collect();
        mats.push(GpuMaterial::new(&scene.ground));

        let max = self.device.limits().max_storage_buffer_binding_size;
        if (std::mem::size_of_val(tris.as_slice()) as u64) > max {
            return Err(err(format!(
                "scene of {n} triangles exceeds the adapter's storage buffer limit ({max} bytes)"
            )));
        }
        let vbytes = std::mem::size_of_val(vertices.as_slice()) as u64;
        if vbytes > self.device.limits().max_buffer_size {
            return Err(err(format!(
                "scene of {n} triangles exceeds the adapter's buffer size limit ({vbytes} bytes of vertices)"
            )));
        }
        let vertex_buf = (!vertices.is_empty()).then(|| {
            self.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("scene vertices"),
                    contents: bytemuck::cast_slice(&vertices),
                    usage: wgpu::BufferUsages::VERTEX,
                })
        });
        let tri_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("scene triangles"),
                contents: bytemuck::cast_slice(&tris),
                usage: wgpu::BufferUsages::STORAGE,
            });
        let mat_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("scene materials"),
                contents: bytemuck::cast_slice(&mats),
                usage: wgpu::BufferUsages::STORAGE,
            });
        self.scene = Some(GpuScene {
            id: scene.id,
            triangles: n,
            vertices: scene.positions.len(),
            vertex_buf,
            tri_buf,
            mat_buf,
            ground_material: nm as u32,
        });
        self.resolve_bind = None;
        self.check_errors()
    }

    fn ensure_targets(&mut self, width: u32, height: u32) -> Result<(), RenderError> {
        if let Some(t) = &self.targets
            && t.width == width
            && t.height == height
        {
            return Ok(());
        }
        let max = self.device.limits().max_texture_dimension_2d;
        if width > max || height > max {
            return Err(err(format!(
                "image size {width}x{height} exceeds the adapter's limit {max}"
            )));
        }
        let bytes = 4 * width as u64 * height as u64;
        if bytes > self.device.limits().max_storage_buffer_binding_size {
            return Err(err(format!(
                "image size {width}x{height} exceeds the adapter's storage buffer limit"
            )));
        }
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |label, format, usage| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let geom = texture(
            "geometry (depth bits, triangle id)",
            GEOM_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let depth = texture(
            "visibility depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let buffer = |label, size, usage| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        let out_usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        self.targets = Some(Targets {
            width,
            height,
            geom_view: geom.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            out_depth: buffer("output depth", bytes, out_usage),
            out_rgb: buffer("output rgb", bytes, out_usage),
            staging: buffer(
                "read-back",
                2 * bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
        });
        self.resolve_bind = None;
        self.check_errors()
    }

    /// Visible objects' vertex ranges, merged where contiguous, split by culling mode.
    fn cull(&mut self, scene: &Scene, k: &Intrinsics, pose: &CameraPose) {
        self.culled_ranges.clear();
        self.two_sided_ranges.clear();
        let inv = pose.rotation.inverse();
        let pos = pose.position;
        // Frustum side planes (camera frame), inward normals, as in the CPU renderer.
        let tl = k.cx / k.fx;
        let tr = (k.width as f32 - k.cx) / k.fx;
        let tt = k.cy / k.fy;
        let tb = (k.height as f32 - k.cy) / k.fy;
        let planes = [
            Vec3::new(tl, -1.0, 0.0).normalize(),
            Vec3::new(tr, 1.0, 0.0).normalize(),
            Vec3::new(tt, 0.0, -1.0).normalize(),
            Vec3::new(tb, 0.0, 1.0).normalize(),
        ];
        for obj in &scene.objects {
            if obj.triangle_count == 0 {
                continue;
            }
            let c = inv * (obj.center - pos);
            let r = obj.radius;
            if c.x + r < NEAR_PLANE || c.x - r > FAR_PLANE {
                continue;
            }
            if planes.iter().any(|n| n.dot(c) < -r) {
                continue;
            }
            let range = 3 * obj.first_triangle..3 * (obj.first_triangle + obj.triangle_count);
            let list = if obj.two_sided {
                &mut self.two_sided_ranges
            } else {
                &mut self.culled_ranges
            };
            match list.last_mut() {
                Some(last) if last.end == range.start => last.end = range.end,
                _ => list.push(range),
            }
        }
    }

    fn uniform(
        &self,
        k: &Intrinsics,
        pose: &CameraPose,
        atm: &simrun_world::Atmosphere,
        want_rgb: bool,
    ) -> CameraUniform {
        let rot = pose.rotation;
        let r = Mat3::from_quat(rot);
        let ri = Mat3::from_quat(rot.inverse());
        let down = Vec3::new((rot * Vec3::X).z, (rot * Vec3::Y).z, (rot * Vec3::Z).z);
        let sun = Vec3::from_array(atm.sun_direction).normalize();
        let (w, h) = (k.width as f32, k.height as f32);
        let (near, far) = (NEAR_PLANE, FAR_PLANE);
        let ground_material = self.scene.as_ref().map_or(0, |s| s.ground_material);
        CameraUniform {
            inv: [v4(ri.x_axis), v4(ri.y_axis), v4(ri.z_axis)],
            rot: [v4(r.x_axis), v4(r.y_axis), v4(r.z_axis)],
            pos: v4(pose.position),
            down: v4(down),
            sun_fog: [sun.x, sun.y, sun.z, atm.fog_distance],
            intr: [k.fx, k.fy, k.cx, k.cy],
            clip: [
                2.0 * k.cx / w - 1.0,
                -2.0 * k.fx / w,
                1.0 - 2.0 * k.cy / h,
                2.0 * k.fy / h,
            ],
            zrange: [near * far / (far - near), -near / (far - near), near, far],
            horizon: [
                atm.sky_horizon[0] as f32,
                atm.sky_horizon[1] as f32,
                atm.sky_horizon[2] as f32,
                0.0,
            ],
            zenith: [
                atm.sky_zenith[0] as f32,
                atm.sky_zenith[1] as f32,
                atm.sky_zenith[2] as f32,
                0.0,
            ],
            dims: [
                k.width as u32,
                k.height as u32,
                want_rgb as u32,
                ground_material,
            ],
        }
    }
}

impl Renderer for WgpuRenderer {
    fn name(&self) -> &'static str {
        NAME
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
            return Err(err("image size must be non-zero"));
        }
        let (wu, hu) = (
            u32::try_from(w).map_err(|_| err("image too wide"))?,
            u32::try_from(h).map_err(|_| err("image too tall"))?,
        );
        self.check_errors()?;
        self.upload_scene(scene)?;
        self.ensure_targets(wu, hu)?;
        self.cull(scene, k, pose);
        let uniform = self.uniform(k, pose, &scene.atmosphere, want_rgb);
        self.queue
            .write_buffer(&self.uniform_buf, 0, bytemuck::bytes_of(&uniform));

        let (Some(gs), Some(t)) = (&self.scene, &self.targets) else {
            unreachable!("scene and targets were just ensured");
        };
        let resolve_bind = self.resolve_bind.get_or_insert_with(|| {
            self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("resolve"),
                layout: &self.resolve_bgl,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&t.geom_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: gs.tri_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: gs.mat_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: t.out_depth.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: t.out_rgb.as_entire_binding(),
                    },
                ],
            })
        });

        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("camera frame"),
            });
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("geometry"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &t.geom_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        // Triangle id 0: no triangle.
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        // Reversed Z: 0 is the far plane.
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if let Some(vb) = &gs.vertex_buf {
                pass.set_bind_group(0, &self.uniform_bind, &[]);
                pass.set_vertex_buffer(0, vb.slice(..));
                for (pipeline, ranges) in [
                    (&self.geom_culled, &self.culled_ranges),
                    (&self.geom_two_sided, &self.two_sided_ranges),
                ] {
                    if ranges.is_empty() {
                        continue;
                    }
                    pass.set_pipeline(pipeline);
                    for r in ranges {
                        pass.draw(r.clone(), 0..1);
                    }
                }
            }
        }
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("resolve"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.resolve);
            pass.set_bind_group(0, &self.uniform_bind, &[]);
            pass.set_bind_group(1, &*resolve_bind, &[]);
            pass.dispatch_workgroups(wu.div_ceil(WORKGROUP), hu.div_ceil(WORKGROUP), 1);
        }
        let bytes = 4 * w as u64 * h as u64;
        enc.copy_buffer_to_buffer(&t.out_depth, 0, &t.staging, 0, bytes);
        if want_rgb {
            enc.copy_buffer_to_buffer(&t.out_rgb, 0, &t.staging, bytes, bytes);
        }
        self.queue.submit([enc.finish()]);

        let read = if want_rgb { 2 * bytes } else { bytes };
        let slice = t.staging.slice(..read);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| err(format!("poll: {e}")))?;
        self.check_errors()?;
        rx.recv()
            .map_err(|_| err("read-back callback dropped"))?
            .map_err(|e| err(format!("read-back map failed: {e}")))?;
        {
            let view = slice
                .get_mapped_range()
                .map_err(|e| err(format!("read-back view: {e}")))?;
            let data: &[u8] = &view;
            let n = w * h;
            out.width = w;
            out.height = h;
            out.depth.clear();
            out.depth.extend(
                data[..4 * n]
                    .chunks_exact(4)
                    .map(|b| f32::from_bits(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
            );
            if want_rgb {
                out.rgb.resize(3 * n, 0);
                for (dst, src) in out
                    .rgb
                    .chunks_exact_mut(3)
                    .zip(data[4 * n..].chunks_exact(4))
                {
                    dst.copy_from_slice(&src[..3]);
                }
            }
            out.has_rgb = want_rgb;
        }
        t.staging.unmap();
        self.check_errors()
    }
}
