//! The wgpu raster pipeline of the viewport, drawn inside egui's render pass through an
//! `egui_wgpu` paint callback: the environment as background (a full-viewport triangle,
//! the camera ray of each pixel rotated by `Rᵀ`, bilinear between texel centres as
//! `prt_envmap::sample_bilinear`), the meshes with their per-vertex colours, and optionally
//! the sphere set as wireframes. The colours are a second vertex buffer (`vec4` per
//! vertex): either uploaded from the host ([`ColorSource::Host`], CPU frames) or
//! `prt-gpu`'s radiance buffer itself ([`ColorSource::Gpu`], no readback: the raster
//! reads what the compute passes wrote, scaled by the albedo in the vertex shader).
//! Colours are tone-mapped in the fragment shader by the same curve as
//! [`crate::reference`] and written as sRGB (encoded by hand when the window's format is
//! not an sRGB one).

use std::sync::Arc;

use eframe::egui_wgpu::{self, wgpu};
use glam::{Mat4, Vec3};
use prt_geom::Sphere;
use prt_scene::{Camera, EnvironmentMap};
use wgpu::util::DeviceExt as _;

use crate::reference::{NEAR_REL, WHITE};
use crate::state::env_rotation;

/// The depth format of eframe's main render pass (`NativeOptions::depth_buffer = 32`).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Segments per great circle of the sphere wireframes.
const CIRCLE_SEGMENTS: usize = 32;

const SHADER: &str = r#"
struct Uniforms {
    view_proj: mat4x4<f32>,
    // xyz: forward, right * tan_half_x, up * tan_half_y (camera rays: forward + x r + y u)
    forward: vec4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    // columns of R^T (environment lookup of a world direction)
    env0: vec4<f32>,
    env1: vec4<f32>,
    env2: vec4<f32>,
    // x: 2^exposure, y: white point, z: 1 when the target encodes sRGB itself,
    // w: scale of the vertex colours (the albedo for GPU radiance, 1 otherwise)
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> u: Uniforms;
@group(0) @binding(1) var env: texture_2d<f32>;

fn tone(c: vec3<f32>) -> vec3<f32> {
    let x = max(c * u.params.x, vec3<f32>(0.0));
    let w2 = max(u.params.y * u.params.y, 1e-6);
    return x * (vec3<f32>(1.0) + x / w2) / (vec3<f32>(1.0) + x);
}

fn encode(c: vec3<f32>) -> vec4<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    if (u.params.z > 0.5) {
        return vec4<f32>(x, 1.0);
    }
    let lo = 12.92 * x;
    let hi = 1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055;
    return vec4<f32>(select(hi, lo, x <= vec3<f32>(0.0031308)), 1.0);
}

fn texel(i: i32, j: i32) -> vec3<f32> {
    return textureLoad(env, vec2<i32>(i, j), 0).xyz;
}

// prt_envmap::sample_bilinear: lat-long (u = 0.5 - atan2(x, z) / 2pi, v = acos(y) / pi),
// bilinear between texel centres, wrapping in u, clamping in v.
fn sample_env(d: vec3<f32>) -> vec3<f32> {
    let size = vec2<i32>(textureDimensions(env));
    let w = size.x;
    let h = size.y;
    let pi = 3.14159265358979;
    var uu = 0.5 - atan2(d.x, d.z) / (2.0 * pi);
    if (uu >= 1.0) { uu = uu - 1.0; }
    if (uu < 0.0) { uu = uu + 1.0; }
    let vv = acos(clamp(d.y / length(d), -1.0, 1.0)) / pi;
    let fx = uu * f32(w) - 0.5;
    let fy = clamp(vv * f32(h) - 0.5, 0.0, f32(h - 1));
    let f = floor(fx);
    let i0 = ((i32(f) % w) + w) % w;
    let i1 = (i0 + 1) % w;
    let tx = fx - f;
    let j0 = min(i32(floor(fy)), h - 1);
    let j1 = min(j0 + 1, h - 1);
    let ty = fy - f32(j0);
    let a = texel(i0, j0);
    let b = texel(i1, j0);
    let c = texel(i0, j1);
    let e = texel(i1, j1);
    let top = a + (b - a) * tx;
    let bot = c + (e - c) * tx;
    return top + (bot - top) * ty;
}

struct BgOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) ndc: vec2<f32>,
};

@vertex
fn vs_background(@builtin(vertex_index) k: u32) -> BgOut {
    var p = array<vec2<f32>, 3>(vec2<f32>(-1.0, -1.0), vec2<f32>(3.0, -1.0), vec2<f32>(-1.0, 3.0));
    var o: BgOut;
    o.pos = vec4<f32>(p[k], 1.0, 1.0);
    o.ndc = p[k];
    return o;
}

@fragment
fn fs_background(i: BgOut) -> @location(0) vec4<f32> {
    let d = normalize(u.forward.xyz + i.ndc.x * u.right.xyz + i.ndc.y * u.up.xyz);
    let r = u.env0.xyz * d.x + u.env1.xyz * d.y + u.env2.xyz * d.z;
    return encode(tone(sample_env(r)));
}

struct MeshOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) color: vec3<f32>,
};

@vertex
fn vs_mesh(@location(0) p: vec3<f32>, @location(1) c: vec4<f32>) -> MeshOut {
    var o: MeshOut;
    o.pos = u.view_proj * vec4<f32>(p, 1.0);
    o.color = max(c.xyz * u.params.w, vec3<f32>(0.0));
    return o;
}

@fragment
fn fs_mesh(i: MeshOut) -> @location(0) vec4<f32> {
    return encode(tone(i.color));
}

@vertex
fn vs_lines(@location(0) p: vec3<f32>) -> @builtin(position) vec4<f32> {
    return u.view_proj * vec4<f32>(p, 1.0);
}

@fragment
fn fs_lines() -> @location(0) vec4<f32> {
    return encode(vec3<f32>(1.0, 0.8, 0.15));
}
"#;

/// The uniform block of the shader (16-byte aligned rows).
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    view_proj: [[f32; 4]; 4],
    forward: [f32; 4],
    right: [f32; 4],
    up: [f32; 4],
    env: [[f32; 4]; 3],
    params: [f32; 4],
}

/// Where the mesh's vertex colours come from.
#[derive(Clone, Debug)]
pub enum ColorSource {
    /// Linear colours from the host, uploaded when the draw's version changes.
    Host(Arc<Vec<[f32; 3]>>),
    /// A GPU buffer of `vec4<f32>` radiance per vertex (prt-gpu's radiance buffer), drawn
    /// as it is times `scale` (the albedo): no readback, no upload.
    Gpu {
        /// The buffer (on the window's device).
        buffer: wgpu::Buffer,
        /// Colour = radiance × scale.
        scale: f32,
    },
}

/// What one viewport draw needs: shared geometry (uploaded when `version` changes) and the
/// camera and display settings.
#[derive(Clone, Debug)]
pub struct DrawData {
    /// Changes whenever positions, colours, triangles or spheres change.
    pub version: u64,
    /// Vertex positions.
    pub positions: Arc<Vec<Vec3>>,
    /// The vertex colours.
    pub colors: ColorSource,
    /// Triangles.
    pub triangles: Arc<Vec<[u32; 3]>>,
    /// Spheres of the wireframe overlay (empty: none).
    pub spheres: Arc<Vec<Sphere>>,
    /// The camera.
    pub camera: Camera,
    /// Viewport aspect (width / height in pixels).
    pub aspect: f32,
    /// Environment rotation about +Y, degrees.
    pub env_rotation_deg: f32,
    /// Exposure in stops.
    pub exposure: f32,
}

/// The GPU resources of the viewport, kept in egui_wgpu's callback resources.
pub struct Resources {
    background: wgpu::RenderPipeline,
    mesh: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    uniforms: wgpu::Buffer,
    vertices: Option<wgpu::Buffer>,
    colors: Option<wgpu::Buffer>,
    color_scale: f32,
    indices: Option<(wgpu::Buffer, u32)>,
    line_vertices: Option<(wgpu::Buffer, u32)>,
    version: Option<u64>,
    srgb_target: bool,
}

impl Resources {
    /// Pipelines for `target` (the window's format) with eframe's depth buffer, and the
    /// environment map as an `Rgba32Float` texture.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        target: wgpu::TextureFormat,
        env: &EnvironmentMap,
    ) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("prt-viewer"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("prt-viewer"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("prt-viewer"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let texels: Vec<[f32; 4]> = env.texels.iter().map(|t| [t[0], t[1], t[2], 1.0]).collect();
        let texture = device.create_texture_with_data(
            queue,
            &wgpu::TextureDescriptor {
                label: Some("prt-viewer environment"),
                size: wgpu::Extent3d {
                    width: env.width,
                    height: env.height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba32Float,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            bytemuck::cast_slice(&texels),
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("prt-viewer uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("prt-viewer"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniforms.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
            ],
        });
        let pipeline = |label: &str,
                        vs: &str,
                        fs: &str,
                        buffers: Vec<Option<wgpu::VertexBufferLayout<'_>>>,
                        topology: wgpu::PrimitiveTopology,
                        depth: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    buffers: &buffers,
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                },
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    targets: &[Some(target.into())],
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                }),
                primitive: wgpu::PrimitiveState {
                    topology,
                    cull_mode: None,
                    ..wgpu::PrimitiveState::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth),
                    depth_compare: Some(if depth {
                        wgpu::CompareFunction::Less
                    } else {
                        wgpu::CompareFunction::Always
                    }),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState::default(),
                multiview_mask: None,
                cache: None,
            })
        };
        let position_layout = wgpu::VertexBufferLayout {
            array_stride: 12,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3],
        };
        let color_layout = wgpu::VertexBufferLayout {
            array_stride: 16,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![1 => Float32x4],
        };
        let line_layout = wgpu::VertexBufferLayout {
            array_stride: 12,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3],
        };
        Resources {
            background: pipeline(
                "prt-viewer background",
                "vs_background",
                "fs_background",
                Vec::new(),
                wgpu::PrimitiveTopology::TriangleList,
                false,
            ),
            mesh: pipeline(
                "prt-viewer mesh",
                "vs_mesh",
                "fs_mesh",
                vec![Some(position_layout), Some(color_layout)],
                wgpu::PrimitiveTopology::TriangleList,
                true,
            ),
            lines: pipeline(
                "prt-viewer spheres",
                "vs_lines",
                "fs_lines",
                vec![Some(line_layout)],
                wgpu::PrimitiveTopology::LineList,
                true,
            ),
            bind_group,
            uniforms,
            vertices: None,
            colors: None,
            color_scale: 1.0,
            indices: None,
            line_vertices: None,
            version: None,
            srgb_target: target.is_srgb(),
        }
    }

    fn prepare(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, d: &DrawData) {
        self.color_scale = match &d.colors {
            ColorSource::Host(_) => 1.0,
            ColorSource::Gpu { scale, .. } => *scale,
        };
        queue.write_buffer(
            &self.uniforms,
            0,
            bytemuck::bytes_of(&uniforms(d, self.srgb_target, self.color_scale)),
        );
        if self.version == Some(d.version) {
            return;
        }
        let positions: Vec<[f32; 3]> = d.positions.iter().map(|p| p.to_array()).collect();
        self.vertices = (!positions.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("prt-viewer positions"),
                contents: bytemuck::cast_slice(&positions),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        self.colors = match &d.colors {
            ColorSource::Host(c) => (!c.is_empty()).then(|| {
                let c4: Vec<[f32; 4]> = c.iter().map(|c| [c[0], c[1], c[2], 0.0]).collect();
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("prt-viewer colours"),
                    contents: bytemuck::cast_slice(&c4),
                    usage: wgpu::BufferUsages::VERTEX,
                })
            }),
            ColorSource::Gpu { buffer, .. } => Some(buffer.clone()),
        };
        let same_triangles = self
            .indices
            .as_ref()
            .is_some_and(|(_, n)| *n as usize == d.triangles.len() * 3);
        if !same_triangles {
            self.indices = (!d.triangles.is_empty()).then(|| {
                (
                    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("prt-viewer indices"),
                        contents: bytemuck::cast_slice(d.triangles.as_slice()),
                        usage: wgpu::BufferUsages::INDEX,
                    }),
                    (d.triangles.len() * 3) as u32,
                )
            });
        }
        let lines = sphere_lines(&d.spheres);
        self.line_vertices = (!lines.is_empty()).then(|| {
            (
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("prt-viewer spheres"),
                    contents: bytemuck::cast_slice(&lines),
                    usage: wgpu::BufferUsages::VERTEX,
                }),
                lines.len() as u32,
            )
        });
        self.version = Some(d.version);
    }

    fn paint(&self, pass: &mut wgpu::RenderPass<'static>) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_pipeline(&self.background);
        pass.draw(0..3, 0..1);
        if let (Some(v), Some(c), Some((i, n))) = (&self.vertices, &self.colors, &self.indices) {
            pass.set_pipeline(&self.mesh);
            pass.set_vertex_buffer(0, v.slice(..));
            pass.set_vertex_buffer(1, c.slice(..));
            pass.set_index_buffer(i.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..*n, 0, 0..1);
        }
        if let Some((v, n)) = &self.line_vertices {
            pass.set_pipeline(&self.lines);
            pass.set_vertex_buffer(0, v.slice(..));
            pass.draw(0..*n, 0..1);
        }
    }
}

/// The projection of both renderers: `prt_render::CameraRig`'s pinhole (its frame, vertical
/// field of view, `tan_half_x = tan_half_y · aspect`) with wgpu's depth range, near plane
/// [`NEAR_REL`] × the distance to the target, no far plane. For a view-space point
/// `(x, y, z)` (`z` along the view direction): clip `(x / tan_x, y / tan_y, z − near, z)`,
/// so depth is `1 − near / z` and `z < near` is clipped as the CPU rasterizer clips it.
pub fn view_proj(camera: &Camera, aspect: f32) -> Mat4 {
    let near = NEAR_REL * (camera.eye - camera.target).length();
    let rig = prt_render::CameraRig::new(camera, 1000, 1000);
    let (tan_y, tan_x) = (rig.tan_half_y, rig.tan_half_y * aspect);
    let row = |axis: Vec3, scale: f32, offset: f32| {
        glam::Vec4::new(axis.x, axis.y, axis.z, -axis.dot(rig.eye) - offset) * scale
    };
    Mat4::from_cols(
        row(rig.right, 1.0 / tan_x, 0.0),
        row(rig.up, 1.0 / tan_y, 0.0),
        row(rig.forward, 1.0, near),
        row(rig.forward, 1.0, 0.0),
    )
    .transpose()
}

fn uniforms(d: &DrawData, srgb_target: bool, color_scale: f32) -> Uniforms {
    let rig = prt_render::CameraRig::new(&d.camera, 1000, 1000);
    let tan_y = rig.tan_half_y;
    let tan_x = tan_y * d.aspect;
    let inv = env_rotation(d.env_rotation_deg).transpose();
    let v4 = |v: Vec3| [v.x, v.y, v.z, 0.0];
    Uniforms {
        view_proj: view_proj(&d.camera, d.aspect).to_cols_array_2d(),
        forward: v4(rig.forward),
        right: v4(rig.right * tan_x),
        up: v4(rig.up * tan_y),
        env: [v4(inv.col(0)), v4(inv.col(1)), v4(inv.col(2))],
        params: [
            d.exposure.exp2(),
            WHITE,
            if srgb_target { 1.0 } else { 0.0 },
            color_scale,
        ],
    }
}

/// Three great circles per sphere (about the x, y and z axes) as a line list.
fn sphere_lines(spheres: &[Sphere]) -> Vec<[f32; 3]> {
    let mut out = Vec::with_capacity(spheres.len() * 3 * CIRCLE_SEGMENTS * 2);
    for s in spheres {
        for axis in 0..3 {
            let point = |k: usize| {
                let a = std::f32::consts::TAU * k as f32 / CIRCLE_SEGMENTS as f32;
                let (x, y) = (a.cos() * s.radius, a.sin() * s.radius);
                let off = match axis {
                    0 => Vec3::new(0.0, x, y),
                    1 => Vec3::new(x, 0.0, y),
                    _ => Vec3::new(x, y, 0.0),
                };
                (s.center + off).to_array()
            };
            for k in 0..CIRCLE_SEGMENTS {
                out.push(point(k));
                out.push(point(k + 1));
            }
        }
    }
    out
}

/// The paint callback of one viewport draw.
pub struct ViewportCallback(pub DrawData);

impl egui_wgpu::CallbackTrait for ViewportCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(r) = resources.get_mut::<Resources>() {
            r.prepare(device, queue, &self.0);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        if let Some(r) = resources.get::<Resources>() {
            r.paint(pass);
        }
    }
}
