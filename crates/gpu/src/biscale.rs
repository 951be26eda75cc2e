//! Bi-scale shading on the GPU (dissertation §4.2.3, eq. 4.5; Sloan, Liu, Shum and Snyder,
//! "Bi-scale radiance transfer", SIGGRAPH 2003; Sloan, Luna and Snyder, "Local, deformable
//! precomputed radiance transfer", SIGGRAPH 2005): per pixel, the ZH lobes of the RTT cell
//! rotated by the deformed tangent frame and dotted with the interpolated per-vertex shadowed
//! lighting `f = g ⋆ L`.
//!
//! The split: the host rasterises (`prt_biscale::render::rasterize`: one triangle and
//! perspective-correct barycentrics per pixel, [`GpuPixel`]) and computes `f` per vertex
//! (`prt_biscale::render::vertex_lighting`); one compute pass (`shaders/biscale.wgsl`) does
//! the rest of `prt_biscale::frame::shade_pixel` with `ShadePath::Lobes`: the interpolated
//! position, normal, Gram–Schmidt tangent and handedness (the first vertex's tangent `w`),
//! the wrapped nearest texel, the equal-area view bin of the local view direction (clamped
//! above the horizon), the interpolated `f`, and `Σ_i (y(Q s_i) ⊙ G_i) · f` with the lobe
//! axes rotated by the frame as it is (det −1 included, as the CPU does).
//!
//! [`GpuBiscale::new`] uploads the fitted lobes (axes and ZH coefficients per cell) once;
//! [`GpuBiscale::shade`] uploads one frame's mesh, `f` and pixels, runs the pass in chunks
//! under the adapter's storage-binding and dispatch limits and reads the radiance back.
//! [`GpuBiscale::render`] is the raster path: the GPU draws the deformed mesh itself (vertex
//! pulling from the same buffers, depth test, no culling) and the fragment shader runs the
//! same eq. 4.5 function at the fragment's perspective-correct barycentrics into an
//! `Rgba32Float` target, read back with each pixel's triangle and barycentrics.
//!
//! Not here: the UBO-81 view sampling (nearest of 81 directions; only `EqualArea` views),
//! the full-RTT-rotation and normal-mapped paths, and keeping the frame on the GPU for a
//! window (both paths read back).

use glam::{Vec2, Vec3, Vec4};
use prt_sh::{MAX_BANDS, n_coeffs};

use crate::layout::WgslLayout;
use crate::{GpuContext, GpuError};

/// Invocations per workgroup (`@workgroup_size(64)` in `biscale.wgsl`).
const WORKGROUP: u32 = 64;

/// The eq. 4.5 pass (`shade_lobes`), without its SH basis.
pub const BISCALE_WGSL: &str = include_str!("shaders/biscale.wgsl");

/// The complete bi-scale shader for `n_bands` (1 to 8): `NB`, `NC`, the generated
/// `sh_basis_N` (the same generator as `prt_sh::eval_basis`) and [`BISCALE_WGSL`].
///
/// # Panics
/// If `n_bands` is outside 1..=8.
pub fn biscale_source(n_bands: usize) -> String {
    assert!((1..=MAX_BANDS).contains(&n_bands), "1 to 8 bands");
    let basis = format!("sh_basis_{n_bands}");
    format!(
        "const NB: u32 = {n_bands}u;\nconst NC: u32 = {}u;\n\n{}\n\
         fn sh_basis(d: vec3<f32>) -> array<f32, NC> {{\n    return {basis}(d.x, d.y, d.z);\n}}\n\n{BISCALE_WGSL}",
        n_coeffs(n_bands),
        crate::wgsl::extract_function(crate::wgsl::BASIS_WGSL, &basis)
            .expect("generated basis function")
    )
}

/// One pixel to shade (`struct BiscalePixel` in WGSL): the covering triangle and its
/// barycentrics, as `prt_biscale::render::RasterTarget` holds them; 16 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuPixel {
    /// Triangle index, or [`GpuPixel::NONE`] (shaded black).
    pub tri: u32,
    /// Barycentric weight of the triangle's first vertex.
    pub b0: f32,
    /// Of the second.
    pub b1: f32,
    /// Of the third.
    pub b2: f32,
}

impl GpuPixel {
    /// No triangle (`prt_biscale::render::NONE`).
    pub const NONE: u32 = u32::MAX;

    /// Triangle `tri` at barycentrics `bary`.
    pub fn new(tri: u32, bary: [f32; 3]) -> Self {
        GpuPixel {
            tri,
            b0: bary[0],
            b1: bary[1],
            b2: bary[2],
        }
    }
}

impl Default for GpuPixel {
    fn default() -> Self {
        GpuPixel::new(GpuPixel::NONE, [0.0; 3])
    }
}

crate::layout::layout!(GpuPixel, "BiscalePixel", [tri, b0, b1, b2]);

/// One vertex of the deformed mesh (`struct BiscaleVertex` in WGSL): position, normal,
/// tangent with handedness in `w`, UV; 64 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuBiscaleVertex {
    /// Position (`w` unused).
    pub p: [f32; 4],
    /// Normal (`w` unused).
    pub n: [f32; 4],
    /// Tangent, handedness in `w`.
    pub t: [f32; 4],
    /// Tiled texture coordinate (`zw` unused).
    pub uv: [f32; 4],
}

crate::layout::layout!(GpuBiscaleVertex, "BiscaleVertex", [p, n, t, uv]);

/// The uniform block of the passes (`struct BiscaleParams` in WGSL): 112 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BiscaleParams {
    /// Pixels of this chunk.
    pub n_pixels: u32,
    /// Lobes per cell.
    pub n_lobes: u32,
    /// Texels in u.
    pub res_u: u32,
    /// Texels in v.
    pub res_v: u32,
    /// Equal-area view rings.
    pub n_theta: u32,
    /// Equal-area view sectors.
    pub n_phi: u32,
    /// View bins, `n_theta · n_phi`.
    pub n_view: u32,
    /// Padding.
    pub _pad0: u32,
    /// The eye, world space (`w` unused).
    pub eye: [f32; 4],
    /// World to clip space (wgpu's depth 0..1) of the raster path, column-major.
    pub view_proj: [[f32; 4]; 4],
}

crate::layout::layout!(
    BiscaleParams,
    "BiscaleParams",
    [
        n_pixels, n_lobes, res_u, res_v, n_theta, n_phi, n_view, _pad0, eye, view_proj
    ]
);

/// Fitted lobes to upload, as `prt_biscale::lobes::LobeRtt` holds them with equal-area
/// views (`DirSampling::EqualArea { n_theta, n_phi }`).
#[derive(Clone, Copy, Debug)]
pub struct GpuLobes<'a> {
    /// Texels in u.
    pub res_u: u32,
    /// Texels in v.
    pub res_v: u32,
    /// Equal-area view rings.
    pub n_theta: u32,
    /// Equal-area view sectors.
    pub n_phi: u32,
    /// SH bands (1 to 8).
    pub n_bands: u32,
    /// Lobes per cell.
    pub n_lobes: u32,
    /// Unit local axes, index `cell * n_lobes + i`, `cell = texel * n_view + view`.
    pub axes: &'a [[f32; 3]],
    /// RGB ZH coefficients, index `(cell * n_lobes + i) * n_bands + l`.
    pub zh: &'a [[f32; 3]],
}

/// One frame's inputs: the deformed receiver mesh, `f` per vertex and the pixels.
#[derive(Clone, Copy, Debug)]
pub struct BiscaleFrame<'a> {
    /// Vertex positions.
    pub positions: &'a [Vec3],
    /// Vertex normals.
    pub normals: &'a [Vec3],
    /// Vertex tangents, handedness in `w`.
    pub tangents: &'a [Vec4],
    /// Tiled texture coordinates.
    pub uvs: &'a [Vec2],
    /// Triangles (vertex indices).
    pub triangles: &'a [[u32; 3]],
    /// `f = g ⋆ L`, index `(v * 3 + c) * n² + k` (`prt_biscale::frame::VertexLighting::f`).
    pub f: &'a [f32],
    /// The pixels to shade.
    pub pixels: &'a [GpuPixel],
    /// The eye, world space.
    pub eye: Vec3,
}

/// The fitted lobes on the GPU and the eq. 4.5 pipeline.
pub struct GpuBiscale {
    lobes: BiscaleParams,
    n_bands: usize,
    n_cells: usize,
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::ComputePipeline,
    render_layout: wgpu::BindGroupLayout,
    render_pipeline: wgpu::RenderPipeline,
    axes: wgpu::Buffer,
    zh: wgpu::Buffer,
}

fn check_binding(gpu: &GpuContext, what: &str, bytes: u64) -> Result<(), GpuError> {
    if bytes > gpu.max_storage_binding() {
        return Err(GpuError::Limit(format!(
            "{what} take {bytes} bytes, over the adapter's storage binding limit of {}",
            gpu.max_storage_binding()
        )));
    }
    Ok(())
}

/// A storage buffer holding `data` (at least 16 bytes: empty bindings are invalid).
fn storage_init(gpu: &GpuContext, label: &str, data: &[u8]) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    let padded;
    let contents = if data.len() < 16 {
        padded = {
            let mut v = data.to_vec();
            v.resize(16, 0);
            v
        };
        &padded[..]
    } else {
        data
    };
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE,
        })
}

impl GpuBiscale {
    /// Uploads `lobes` and compiles the pass for their band count.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for bands outside 1..=8, no lobes, an empty texture or view
    /// sampling, or axis / ZH arrays of the wrong length; [`GpuError::Limit`] when they do
    /// not fit one storage binding; [`GpuError::Shader`] when the adapter rejects the shader.
    pub fn new(gpu: &GpuContext, lobes: &GpuLobes<'_>) -> Result<Self, GpuError> {
        let nb = lobes.n_bands as usize;
        if !(1..=MAX_BANDS).contains(&nb) {
            return Err(GpuError::Invalid(format!(
                "bi-scale lobes on the GPU need 1 to {MAX_BANDS} bands, got {nb}"
            )));
        }
        if lobes.n_lobes == 0 || lobes.res_u == 0 || lobes.res_v == 0 {
            return Err(GpuError::Invalid(format!(
                "{} lobes over {}x{} texels: nothing to shade",
                lobes.n_lobes, lobes.res_u, lobes.res_v
            )));
        }
        if lobes.n_theta == 0 || lobes.n_phi == 0 {
            return Err(GpuError::Invalid(format!(
                "view sampling {}x{} is empty",
                lobes.n_theta, lobes.n_phi
            )));
        }
        let n_view = lobes.n_theta as u64 * lobes.n_phi as u64;
        let n_cells = lobes.res_u as u64 * lobes.res_v as u64 * n_view;
        let nl = lobes.n_lobes as u64;
        if lobes.axes.len() as u64 != n_cells * nl
            || lobes.zh.len() as u64 != n_cells * nl * nb as u64
        {
            return Err(GpuError::Invalid(format!(
                "{} axes and {} ZH rows for {n_cells} cells of {nl} lobes and {nb} bands",
                lobes.axes.len(),
                lobes.zh.len()
            )));
        }
        check_binding(gpu, "the lobe axes", n_cells * nl * 16)?;
        check_binding(gpu, "the ZH coefficients", n_cells * nl * nb as u64 * 16)?;
        if n_cells > u32::MAX as u64 / (nl * nb as u64) {
            return Err(GpuError::Limit(format!(
                "{n_cells} cells of {nl} lobes overflow 32-bit indices"
            )));
        }
        let device = &gpu.device;
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let ro = wgpu::BufferBindingType::Storage { read_only: true };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("biscale"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, ro),
                entry(2, ro),
                entry(3, ro),
                entry(4, ro),
                entry(5, ro),
                entry(6, ro),
                entry(7, wgpu::BufferBindingType::Storage { read_only: false }),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("biscale"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let raster_entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ..entry(binding, ty)
        };
        let render_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("biscale raster"),
            entries: &[
                raster_entry(0, wgpu::BufferBindingType::Uniform),
                raster_entry(1, ro),
                raster_entry(2, ro),
                raster_entry(3, ro),
                raster_entry(4, ro),
                raster_entry(5, ro),
            ],
        });
        let render_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("biscale raster"),
                bind_group_layouts: &[Some(&render_layout)],
                immediate_size: 0,
            });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("biscale.wgsl"),
            source: wgpu::ShaderSource::Wgsl(biscale_source(nb).into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("shade_lobes"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("shade_lobes"),
            compilation_options: Default::default(),
            cache: None,
        });
        let target = |format| {
            Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })
        };
        let render_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("biscale raster"),
            layout: Some(&render_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_biscale"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_biscale"),
                compilation_options: Default::default(),
                targets: &[
                    target(wgpu::TextureFormat::Rgba32Float),
                    target(wgpu::TextureFormat::Rgba32Uint),
                ],
            }),
            multiview_mask: None,
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("biscale: {e}")));
        }
        let v4 = |a: &[[f32; 3]]| -> Vec<[f32; 4]> {
            a.iter().map(|x| [x[0], x[1], x[2], 0.0]).collect()
        };
        let axes = storage_init(gpu, "biscale axes", bytemuck::cast_slice(&v4(lobes.axes)));
        let zh = storage_init(gpu, "biscale zh", bytemuck::cast_slice(&v4(lobes.zh)));
        Ok(GpuBiscale {
            lobes: BiscaleParams {
                n_pixels: 0,
                n_lobes: lobes.n_lobes,
                res_u: lobes.res_u,
                res_v: lobes.res_v,
                n_theta: lobes.n_theta,
                n_phi: lobes.n_phi,
                n_view: n_view as u32,
                _pad0: 0,
                eye: [0.0; 4],
                view_proj: [[0.0; 4]; 4],
            },
            n_bands: nb,
            n_cells: n_cells as usize,
            layout,
            pipeline,
            render_layout,
            render_pipeline,
            axes,
            zh,
        })
    }

    /// SH bands of the lobes (and of the frame's `f`).
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Cells (texels × view bins) uploaded.
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// Checks one frame's mesh and lighting (and pixels) and uploads them.
    fn upload_mesh(
        &self,
        gpu: &GpuContext,
        frame: &BiscaleFrame<'_>,
    ) -> Result<[wgpu::Buffer; 3], GpuError> {
        let nv = frame.positions.len();
        let nc = n_coeffs(self.n_bands);
        if frame.normals.len() != nv || frame.tangents.len() != nv || frame.uvs.len() != nv {
            return Err(GpuError::Invalid(format!(
                "{nv} positions, {} normals, {} tangents, {} uvs: one of each per vertex",
                frame.normals.len(),
                frame.tangents.len(),
                frame.uvs.len()
            )));
        }
        if frame.f.len() != nv * 3 * nc {
            return Err(GpuError::Invalid(format!(
                "{} lighting coefficients for {nv} vertices of 3 x {nc}",
                frame.f.len()
            )));
        }
        if let Some(t) = frame
            .triangles
            .iter()
            .find(|t| t.iter().any(|&v| v as usize >= nv))
        {
            return Err(GpuError::Invalid(format!(
                "triangle {t:?} indexes past {nv} vertices"
            )));
        }
        let nt = frame.triangles.len();
        if let Some(p) = frame
            .pixels
            .iter()
            .find(|p| p.tri != GpuPixel::NONE && p.tri as usize >= nt)
        {
            return Err(GpuError::Invalid(format!(
                "a pixel names triangle {} of {nt}",
                p.tri
            )));
        }
        check_binding(gpu, "the vertices", nv as u64 * 64)?;
        check_binding(gpu, "the per-vertex lighting", frame.f.len() as u64 * 4)?;
        check_binding(gpu, "the triangles", nt as u64 * 12)?;
        let verts: Vec<GpuBiscaleVertex> = (0..nv)
            .map(|v| {
                let (p, n, t, uv) = (
                    frame.positions[v],
                    frame.normals[v],
                    frame.tangents[v],
                    frame.uvs[v],
                );
                GpuBiscaleVertex {
                    p: [p.x, p.y, p.z, 0.0],
                    n: [n.x, n.y, n.z, 0.0],
                    t: t.to_array(),
                    uv: [uv.x, uv.y, 0.0, 0.0],
                }
            })
            .collect();
        let vertices = storage_init(gpu, "biscale vertices", bytemuck::cast_slice(&verts));
        let tris = storage_init(
            gpu,
            "biscale triangles",
            bytemuck::cast_slice(frame.triangles),
        );
        let fvals = storage_init(gpu, "biscale f", bytemuck::cast_slice(frame.f));
        Ok([vertices, tris, fvals])
    }

    /// Eq. 4.5 at every pixel of `frame`, read back in pixel order (`[0; 3]` where the
    /// pixel has no triangle).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when the mesh arrays differ in length, `f` is not `3 n²` per
    /// vertex, or a triangle or pixel indexes past the mesh; [`GpuError::Limit`] when the
    /// mesh or `f` do not fit one storage binding; [`GpuError::Readback`] when mapping fails.
    pub fn shade(
        &self,
        gpu: &GpuContext,
        frame: &BiscaleFrame<'_>,
    ) -> Result<Vec<[f32; 3]>, GpuError> {
        let [vertices, tris, fvals] = self.upload_mesh(gpu, frame)?;
        if frame.pixels.is_empty() {
            return Ok(Vec::new());
        }
        // Pixels per chunk: pixels and radiance under the binding limit, the dispatch under
        // the workgroup-count limit, whole workgroups.
        let by_binding = (gpu.max_storage_binding() / 16) as usize;
        let by_dispatch =
            gpu.limits.max_compute_workgroups_per_dimension as usize * WORKGROUP as usize;
        let per_chunk =
            (by_binding.min(by_dispatch) / WORKGROUP as usize).max(1) * WORKGROUP as usize;
        let n_px = frame.pixels.len();
        let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("biscale staging"),
            size: (per_chunk.min(n_px) * 16) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut out = Vec::with_capacity(n_px);
        for px in frame.pixels.chunks(per_chunk) {
            use wgpu::util::DeviceExt;
            let n = px.len();
            let params = gpu
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("biscale params"),
                    contents: bytemuck::bytes_of(&BiscaleParams {
                        n_pixels: n as u32,
                        eye: [frame.eye.x, frame.eye.y, frame.eye.z, 0.0],
                        ..self.lobes
                    }),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
            let pixels = storage_init(gpu, "biscale pixels", bytemuck::cast_slice(px));
            let radiance = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("biscale radiance"),
                size: (n * 16) as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let buffers = [
                &params, &vertices, &tris, &fvals, &self.axes, &self.zh, &pixels, &radiance,
            ];
            let entries: Vec<wgpu::BindGroupEntry<'_>> = buffers
                .iter()
                .enumerate()
                .map(|(binding, b)| wgpu::BindGroupEntry {
                    binding: binding as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
            let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("biscale"),
                layout: &self.layout,
                entries: &entries,
            });
            let mut enc = gpu.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind_group, &[]);
                pass.dispatch_workgroups((n as u32).div_ceil(WORKGROUP), 1, 1);
            }
            enc.copy_buffer_to_buffer(&radiance, 0, &staging, 0, (n * 16) as u64);
            gpu.queue.submit([enc.finish()]);
            let v: Vec<[f32; 4]> = crate::shexp::map_read(gpu, &staging, n * 16)?;
            out.extend(v.iter().map(|x| [x[0], x[1], x[2]]));
        }
        Ok(out)
    }

    /// The raster path: draws `frame`'s mesh seen through `view_proj` (world to clip, wgpu's
    /// depth 0..1; `glam::Mat4::perspective_rh · look_at_rh` gives the image of
    /// `prt_render::CameraRig` for the same camera) into `width × height` pixels, no culling,
    /// nearest fragment wins, and shades every fragment by eq. 4.5 in the fragment shader.
    /// `frame.pixels` is not used. Returns the radiance and each pixel's triangle and
    /// barycentrics (what the rasteriser produced, for comparisons), rows from the top.
    ///
    /// # Errors
    /// As [`shade`](Self::shade); [`GpuError::Limit`] past the adapter's texture size.
    pub fn render(
        &self,
        gpu: &GpuContext,
        frame: &BiscaleFrame<'_>,
        view_proj: glam::Mat4,
        width: u32,
        height: u32,
    ) -> Result<RasterFrame, GpuError> {
        let max = gpu.limits.max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(GpuError::Limit(format!(
                "a bi-scale frame of {width}x{height} pixels: each edge must be 1 to {max}"
            )));
        }
        let n_idx = frame.triangles.len() as u64 * 3;
        if n_idx > u32::MAX as u64 {
            return Err(GpuError::Limit(format!("{n_idx} triangle corners")));
        }
        let [vertices, tris, fvals] = self.upload_mesh(gpu, frame)?;
        use wgpu::util::DeviceExt;
        let device = &gpu.device;
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("biscale raster params"),
            contents: bytemuck::bytes_of(&BiscaleParams {
                eye: [frame.eye.x, frame.eye.y, frame.eye.z, 0.0],
                view_proj: view_proj.to_cols_array_2d(),
                ..self.lobes
            }),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let buffers = [&params, &vertices, &tris, &fvals, &self.axes, &self.zh];
        let entries: Vec<wgpu::BindGroupEntry<'_>> = buffers
            .iter()
            .enumerate()
            .map(|(binding, b)| wgpu::BindGroupEntry {
                binding: binding as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("biscale raster"),
            layout: &self.render_layout,
            entries: &entries,
        });
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |label, format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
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
        let color = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let radiance = texture("biscale radiance", wgpu::TextureFormat::Rgba32Float, color);
        let pixel = texture("biscale pixels", wgpu::TextureFormat::Rgba32Uint, color);
        let depth = texture(
            "biscale depth",
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let (rv, pv, dv) = (
            radiance.create_view(&Default::default()),
            pixel.create_view(&Default::default()),
            depth.create_view(&Default::default()),
        );
        let attach = |view, clear| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                resolve_target: None,
                depth_slice: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let none = GpuPixel::NONE as f64;
        let mut enc = device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("biscale raster"),
                color_attachments: &[
                    attach(&rv, wgpu::Color::TRANSPARENT),
                    attach(
                        &pv,
                        wgpu::Color {
                            r: none,
                            g: 0.0,
                            b: 0.0,
                            a: 0.0,
                        },
                    ),
                ],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &dv,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.render_pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.draw(0..n_idx as u32, 0..1);
        }
        gpu.queue.submit([enc.finish()]);
        let rad: Vec<[f32; 4]> = read_texture(gpu, &radiance, width, height)?;
        let px: Vec<[u32; 4]> = read_texture(gpu, &pixel, width, height)?;
        Ok(RasterFrame {
            width,
            height,
            radiance: rad.iter().map(|x| [x[0], x[1], x[2]]).collect(),
            pixels: px
                .iter()
                .map(|x| GpuPixel {
                    tri: x[0],
                    b0: f32::from_bits(x[1]),
                    b1: f32::from_bits(x[2]),
                    b2: f32::from_bits(x[3]),
                })
                .collect(),
        })
    }
}

/// One frame of the raster path ([`GpuBiscale::render`]), row-major from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct RasterFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Eq. 4.5 per pixel (`[0; 3]` where nothing is drawn).
    pub radiance: Vec<[f32; 3]>,
    /// The triangle and barycentrics the GPU rasterised per pixel ([`GpuPixel::NONE`] where
    /// nothing is drawn).
    pub pixels: Vec<GpuPixel>,
}

/// Reads a 16-byte-per-texel texture back (rows padded to 256 bytes for the copy).
fn read_texture<T: bytemuck::Pod>(
    gpu: &GpuContext,
    texture: &wgpu::Texture,
    width: u32,
    height: u32,
) -> Result<Vec<T>, GpuError> {
    let row = width as usize * 16;
    let padded = row.div_ceil(256) * 256;
    let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("biscale read"),
        size: (padded * height as usize) as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded as u32),
                rows_per_image: Some(height),
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    gpu.queue.submit([enc.finish()]);
    let bytes: Vec<u8> = crate::shexp::map_read(gpu, &buffer, padded * height as usize)?;
    Ok(bytes
        .chunks(padded)
        .flat_map(|r| bytemuck::pod_collect_to_vec::<u8, T>(&r[..row]))
        .collect())
}
