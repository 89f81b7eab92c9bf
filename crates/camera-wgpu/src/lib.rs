//! # simrun-camera-wgpu
//!
//! The GPU renderer for the simrun camera: [`WgpuRenderer`] implements [`simrun_camera::Renderer`] with
//! [wgpu](https://wgpu.rs) (Vulkan, Metal, DX12 or GL) and produces the same frames as
//! [`simrun_camera::CpuRenderer`] (planar depth in metres, `inf` for sky, and RGB8), to the tolerance
//! below.
//!
//! This crate owns only the GPU renderer: adapter selection ([`WgpuRenderer::new`],
//! [`hardware_adapter_available`]), the upload of a [`Scene`] (cached per [`Scene::id`]), the two GPU
//! passes and the read-back into a [`Frame`]. It reuses the camera crate's conventions, scene layout and
//! shading model ([`simrun_camera::shade`], reproduced step by step in WGSL). It must not know about
//! physics, depth methods, planners or the harness; choosing between CPU and GPU (`--renderer auto`) is
//! the binary's business, with [`hardware_adapter_available`] as its input.
//!
//! ## How it renders
//! 1. **Geometry pass.** Scene triangles (non-indexed, each vertex carries its triangle id) are drawn
//!    with a reversed-Z `Depth32Float` buffer (near plane [`NEAR_PLANE`] maps to 1, [`FAR_PLANE`] to 0)
//!    for visibility. Back faces are culled in hardware (counter-clockwise outward winding, as the CPU
//!    renderer's `n . (a - eye) >= 0` test); objects with [`simrun_camera::SceneObject::two_sided`] are
//!    drawn without culling. Objects whose bounding sphere is outside the frustum are skipped, as on the
//!    CPU. The fragment shader writes the exact planar depth (perspective-correct interpolation of the
//!    camera-frame `x`, i.e. `1 / depth` interpolated affinely in screen space, as the CPU does) as
//!    `bitcast<u32>` together with `triangle id + 1` into an `Rg32Uint` colour target (integer targets
//!    are renderable on every backend, including GL where `R32Float` is not).
//! 2. **Resolve pass (compute).** Per pixel: the ray through the pixel centre is intersected with the
//!    ground plane `z = 0` analytically (depth beyond [`FAR_PLANE`] is sky); a triangle wins only when
//!    strictly nearer than the ground; the pixel is shaded with the flat triangle normal turned towards
//!    the camera, or the ground material, or the sky gradient. The shader writes depth bits (`+inf` for
//!    sky) and packed RGB into storage buffers, which are copied to one mappable buffer and read back.
//!    Because the output is a tightly packed buffer, not a texture, the 256-byte row alignment of
//!    texture-to-buffer copies never arises. With `want_rgb == false` shading and the colour read-back
//!    are skipped.
//!
//! Scene buffers are uploaded once per [`Scene::id`]; targets and buffers are reused across frames of
//! the same size.
//!
//! ## Tolerance against the CPU renderer
//! Measured on lavapipe (Mesa 22.3.6 llvmpipe, Vulkan and GL backends alike) by `tests/vs_cpu.rs` (a
//! scene of boxes, cylinder, sphere, cone, a near-plane-clipped box, a 5 cm pole, a two-sided mesh,
//! ground and sky; six poses with pitch and roll; 256x256 and 320x200). Asserted per pose, with the
//! worst measured value in brackets:
//! - sky/hit classification agrees on >= 99.8 % of pixels (99.989 %);
//! - planar depth within 1e-4 relative on >= 99.9 % of the pixels both call a hit (99.995 %);
//! - RGB mean absolute difference <= 0.1 level (0.014), >= 99.9 % of pixels with every channel within 8
//!   levels (99.9875 %; edge pixels only).
//!
//! `tests/worlds.rs` checks depth on the project's worlds against parry3d ray casts through every pixel
//! centre: within 1e-4 relative on >= 99.9 % of pixels (measured >= 99.987 %; the CPU renderer reaches
//! only 95.8 % there, see the README).
//!
//! Differences come from pixels whose centre lies on a triangle edge (hardware top-left fill rule vs. the
//! CPU's inclusive edge test), f32 rounding (fused multiply-add, matrix vs. quaternion rotation, GPU
//! `exp` and division), surfaces lying on a lattice plane of their pattern, and two CPU-side issues
//! described in the README (checker/noise ground speckle, depth precision of large near-clipped
//! triangles).
//!
//! ## Known differences
//! Triangles beyond [`FAR_PLANE`] are clipped here (sky); the CPU renderer clips only the ground there.
//! The ground is shaded at `z = 0` exactly.
//!
//! ## CI
//! Tests need a wgpu adapter; Mesa's lavapipe (Debian `mesa-vulkan-drivers`) is enough. Without one
//! they print `skipped: no wgpu adapter` and pass, unless `SIMRUN_REQUIRE_WGPU=1`.

mod gpu;

pub use gpu::{
    AdapterSummary, WgpuOptions, WgpuRenderer, hardware_adapter_available, list_adapters,
};

#[doc(no_inline)]
pub use simrun_camera::{FAR_PLANE, Frame, NEAR_PLANE, RenderError, Renderer, Scene};
#[doc(no_inline)]
pub use wgpu;
