//! SHEXP on the GPU: sphere posing, distance culling, per-receiver log accumulation over
//! blocker spheres, exponentiation (OL, HYB, PS*-2, PS*), and diffuse shading through the
//! `LH(N)` cube map, as compute passes over the same buffers (dissertation chapter 3; Ren
//! et al. 2006); and the per-blocker SH product baseline (one product per seen sphere,
//! [`FrameOptions::products`]) in the same accumulation pass.
//!
//! [`GpuShexp::new`] uploads the tables of a [`prt_shexp::FrameContext`] (its log-cap rows,
//! its OL table, its `LH` cube map, its Γ) and compiles the passes for its band count;
//! [`GpuShexp::shade`] runs one frame for any receivers and posed spheres, in chunks that
//! keep every storage binding under the adapter's limit, and reads the radiance
//! (optionally the logs and visibility vectors) back. [`GpuShexp::bind_rest_spheres`]
//! keeps rest spheres on the GPU; [`GpuShexp::shade_posed`] then uploads only one
//! [`SphereTransform`] per moving part and poses the spheres in a compute pass.
//! [`GpuShexp::exponentiate_logs`] runs only the exponentiation on given logs (parity
//! tests of the exponentiation alone).
//!
//! Distance culling ([`FrameOptions::cull`]) is `prt_shexp::cull::block_spheres` on the
//! GPU: per block of [`GpuShexp::cull_block`] receivers (the CPU context's SIMD width, so
//! both sides keep the same spheres) a `cull` pass writes one bit per sphere, and the
//! accumulation skips the spheres whose bit is clear.

use std::sync::mpsc;
use std::time::Instant;

use glam::Vec3;
use prt_geom::Sphere;
use prt_scene::{CubeFace, cube_direction};
use prt_sh::{ExpMethod, SQRT_4PI, n_coeffs};
use prt_shexp::FrameContext;

use crate::device::{storage_entry, uniform_entry};
use crate::layout::{GpuReceiver, GpuRestSphere, GpuSphere, ShexpParams, SphereTransform};
use crate::{GpuContext, GpuError};

/// Invocations per workgroup of every SHEXP pass (`@workgroup_size(64)` in the shader).
pub const WORKGROUP: u32 = 64;

/// How a frame is timed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Timing {
    /// One submission per frame chunk; only the total wall time is measured (unless the
    /// adapter has timestamps, which are then read per pass at no extra sync).
    #[default]
    Total,
    /// Per-pass times: GPU timestamps when the adapter has `TIMESTAMP_QUERY`, otherwise one
    /// submission per pass with a wait after each (wall clock with queue sync).
    PerStage,
    /// Per-pass times by the wall clock (one submission and queue wait per pass) even where
    /// the adapter has timestamps: a cross-check of the timestamps, and the clock of
    /// `prt bench gpu`'s per-pixel row, whose gather-fed passes lavapipe timestamps as
    /// near zero while the frame takes seconds.
    PerStageWall,
}

/// What the per-stage times were measured with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TimingClock {
    /// GPU timestamps written at the beginning and end of each compute pass.
    GpuTimestamps,
    /// Host wall clock around a submission and a wait for the queue to finish.
    #[default]
    WallClock,
    /// Not measured per stage.
    NotMeasured,
}

/// Seconds per stage of one frame (summed over chunks).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimings {
    /// Writing spheres (or transforms), receivers and parameters (wall clock).
    pub upload_s: f64,
    /// The G-buffer gather pass ([`GpuShexp::shade_gbuffer`]; 0 otherwise).
    pub gather_s: f64,
    /// The posing pass ([`GpuShexp::shade_posed`]; 0 otherwise).
    pub pose_s: f64,
    /// The distance-culling pass (0 without culling).
    pub cull_s: f64,
    /// The accumulation pass.
    pub accumulate_s: f64,
    /// The exponentiation pass.
    pub exponentiate_s: f64,
    /// The shading pass.
    pub shade_s: f64,
    /// The glossy pass (0 without [`FrameOptions::glossy_eye`]).
    pub glossy_s: f64,
    /// Copy to host and map (wall clock).
    pub readback_s: f64,
    /// The whole frame, wall clock, upload to host copy.
    pub total_s: f64,
    /// What the pass times were measured with.
    pub clock: TimingClock,
}

/// Options of one GPU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOptions {
    /// Exponentiation method (every [`ExpMethod`] but `Exact`).
    pub method: ExpMethod,
    /// The per-blocker SH product baseline instead of SHEXP (`prt_shexp`'s
    /// `VisibilityMethod::Products`): `method` is then unused and no exponentiation runs.
    pub products: bool,
    /// Distance culling (`prt_shexp`'s `FrameContext::cull`); `None` keeps every sphere
    /// above the tangent plane.
    pub cull: Option<prt_shexp::cull::DistanceCull>,
    /// Also shade the glossy term `(B_r * L)·g` of the map given to
    /// [`GpuShexp::set_glossy`], seen from this eye (world space): [`GpuFrame::glossy`].
    pub glossy_eye: Option<Vec3>,
    /// Read the radiance back (on by default; off, it stays on the GPU).
    pub read_radiance: bool,
    /// Read the summed logs back (`n²` per receiver).
    pub read_logs: bool,
    /// Read the visibility vectors back (`n²` per receiver).
    pub read_visibility: bool,
    /// How to time the frame.
    pub timing: Timing,
}

impl FrameOptions {
    /// Radiance only, total time only.
    pub fn new(method: ExpMethod) -> Self {
        FrameOptions {
            method,
            products: false,
            cull: None,
            glossy_eye: None,
            read_radiance: true,
            read_logs: false,
            read_visibility: false,
            timing: Timing::Total,
        }
    }
}

/// One frame's results.
#[derive(Clone, Debug, Default)]
pub struct GpuFrame {
    /// Exit radiance for albedo 1, one RGB triple per receiver.
    pub radiance: Vec<[f32; 3]>,
    /// Glossy exit radiance `(B_r * L)·g` per receiver (empty without
    /// [`FrameOptions::glossy_eye`]): `prt_shexp::glossy::shade_glossy`'s `glossy`.
    pub glossy: Vec<[f32; 3]>,
    /// Summed SH logs, `n²` per receiver (empty unless requested).
    pub logs: Vec<f32>,
    /// SH visibility `exp*(logs)`, `n²` per receiver (empty unless requested).
    pub visibility: Vec<f32>,
    /// The posed spheres of [`GpuShexp::shade_posed`] (empty unless `read_logs`: tests).
    pub posed: Vec<prt_geom::Sphere>,
    /// Culling bits, `⌈n_spheres/32⌉` words per block of [`GpuShexp::cull_block`]
    /// receivers (empty unless culling and `read_logs`: tests).
    pub cull_bits: Vec<u32>,
    /// Stage times.
    pub timings: StageTimings,
}

/// The exponentiation method as the shader's `(method, terms, threshold, squarings)`.
fn method_code(m: ExpMethod) -> Result<(u32, u32, f32, u32), GpuError> {
    Ok(match m {
        ExpMethod::Ol => (0, 1, 0.0, 0),
        ExpMethod::Hyb { threshold } => (1, 1, threshold, 0),
        ExpMethod::Ps2 { threshold } => (2, 1, threshold, 0),
        ExpMethod::Ps { terms } => (3, terms, 0.0, 0),
        ExpMethod::PsStar { terms, squarings } => (3, terms, 0.0, squarings),
        ExpMethod::PsAdaptive { terms, threshold } => (4, terms, threshold, 0),
        ExpMethod::Exact => {
            return Err(GpuError::Unsupported(
                "the exact (eigen) exponentiation has no GPU path: use OL, HYB, PS*-2 or PS*"
                    .into(),
            ));
        }
    })
}

/// The tables of a frame context as one f32 buffer: log-cap rows (the CPU's
/// `rotated_rows`, as is), OL `(a, b)` pairs, `LH` texels. The OL and `LH` tables keep
/// their samples private, so they are read back through the CPU's own lookups at their
/// nodes and texel centres (`OlTable::lookup`, `LhCubeMap::lookup`): the same values to
/// within one rounding of the interpolation weight.
fn frame_tables(ctx: &FrameContext) -> (Vec<f32>, ShexpParams) {
    let shexp = &ctx.shexp;
    let nb = shexp.n_bands();
    let nc = n_coeffs(nb);
    let log = shexp.log_table.rotated_rows();
    let log_samples = shexp.log_table.n_samples();
    // Shexp::with_samples builds both tables with the same sample count.
    let ol_len = log_samples;
    let norm_max = shexp.ol_table.norm_max();
    let mut data = Vec::with_capacity(log.len() + 2 * ol_len);
    data.extend_from_slice(log);
    let ol_offset = data.len();
    for j in 0..ol_len {
        let (a, b) = shexp
            .ol_table
            .lookup(norm_max * j as f32 / (ol_len - 1) as f32);
        data.extend([a, b]);
    }
    let lh_offset = data.len();
    let fs = prt_shexp::frame::LH_FACE_SIZE;
    let mut texel = vec![0.0f32; 3 * nc];
    for face in 0..6 {
        for j in 0..fs {
            for i in 0..fs {
                let s = (i as f32 + 0.5) / fs as f32;
                let t = (j as f32 + 0.5) / fs as f32;
                ctx.lh
                    .lookup(cube_direction(CubeFace::from_index(face), s, t), &mut texel);
                data.extend_from_slice(&texel);
            }
        }
    }
    // Per-band constants of the product baseline, computed as prt_sh computes them.
    let const_offset = data.len();
    let mut zrs = [0.0f32; 8];
    let mut capf = [0.0f32; 8];
    for l in 0..8 {
        zrs[l] = prt_sh::rotate::zonal_rotation_scale(l);
        capf[l] = (std::f32::consts::PI / (2 * l + 1) as f32).sqrt();
    }
    data.extend_from_slice(&zrs);
    data.extend_from_slice(&capf);
    data.push(std::f32::consts::PI.sqrt());
    let params = ShexpParams {
        max_squarings: prt_sh::exp::MAX_SQUARINGS,
        fade_blend: prt_shexp::cull::FADE_BLEND,
        sqrt_4pi: SQRT_4PI as f32,
        log_samples: log_samples as u32,
        to_index: (log_samples - 1) as f32 / std::f32::consts::FRAC_PI_2,
        ol_norm_max: norm_max,
        ol_len: ol_len as u32,
        lh_face: fs as u32,
        log_offset: 0,
        ol_offset: ol_offset as u32,
        lh_offset: lh_offset as u32,
        const_offset: const_offset as u32,
        ..Default::default()
    };
    (data, params)
}

/// Buffers of one frame chunk, sized for `capacity` receivers and `sphere_capacity` spheres.
struct FrameBuffers {
    capacity: usize,
    sphere_capacity: usize,
    bits_capacity: usize,
    spheres: wgpu::Buffer,
    receivers: wgpu::Buffer,
    logs: wgpu::Buffer,
    vis: wgpu::Buffer,
    radiance: wgpu::Buffer,
    cull_bits: wgpu::Buffer,
    glossy: wgpu::Buffer,
    staging: wgpu::Buffer,
    staging_size: usize,
    bind_group: wgpu::BindGroup,
}

/// Rest spheres kept on the GPU ([`GpuShexp::bind_rest_spheres`]).
struct RestSpheres {
    n: usize,
    n_transforms_min: u32,
    buffer: wgpu::Buffer,
    transforms: Option<(wgpu::Buffer, usize)>,
}

/// The stages a pass belongs to (its timing slot).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    Gather,
    Pose,
    Cull,
    Accumulate,
    Exponentiate,
    Shade,
    Glossy,
}

/// Passes per submission, at most (timestamp slots).
const MAX_PASSES: u32 = 7;

/// The glossy pass: its pipeline, the map, the uniform block.
struct Glossy {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    map: wgpu::Buffer,
    params: wgpu::Buffer,
    face_size: u32,
}

/// GPU timestamp queries of the three passes.
struct Timestamps {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    period_ns: f64,
}

/// SHEXP compute pipelines and uploaded tables for one band count and lighting.
pub struct GpuShexp {
    n_bands: usize,
    base: ShexpParams,
    params: wgpu::Buffer,
    tables: wgpu::Buffer,
    layout: wgpu::BindGroupLayout,
    prep_layout: wgpu::BindGroupLayout,
    accumulate: wgpu::ComputePipeline,
    /// The untiled accumulation (made on first use) and whether frames use it.
    accumulate_flat: Option<wgpu::ComputePipeline>,
    tiled: bool,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    exponentiate: wgpu::ComputePipeline,
    shade: wgpu::ComputePipeline,
    pose: wgpu::ComputePipeline,
    cull: wgpu::ComputePipeline,
    buffers: Option<FrameBuffers>,
    rest: Option<RestSpheres>,
    glossy: Option<Glossy>,
    timestamps: Option<Timestamps>,
    max_chunk: usize,
    cull_block: u32,
    /// Bound to the posing pass's rest-sphere and transform slots when the frame brings
    /// posed spheres (the pass does not run then; binding the sphere buffer there instead
    /// would use it read-only and read-write in one dispatch, which wgpu refuses).
    placeholder: wgpu::Buffer,
}

/// Where a frame's receivers come from.
#[derive(Clone, Copy)]
enum ReceiverInput<'a> {
    /// Uploaded from the host.
    Host(&'a [Vec3], &'a [Vec3]),
    /// Gathered from a G-buffer's pixels on the GPU.
    GBuffer(&'a crate::GBuffer),
}

/// Where a frame's spheres come from.
#[derive(Clone, Copy)]
enum SphereInput<'a> {
    /// Posed on the host.
    Posed(&'a [Sphere]),
    /// Posed on the GPU from the bound rest spheres.
    Transforms(&'a [SphereTransform]),
}

impl GpuShexp {
    /// Uploads `frame`'s tables (2 to 8 bands) and compiles the passes.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for a band count outside 2..=8, [`GpuError::Limit`] when the
    /// tables exceed the adapter's storage binding, [`GpuError::Shader`] when the adapter
    /// rejects the shader.
    pub fn new(gpu: &GpuContext, frame: &FrameContext) -> Result<Self, GpuError> {
        let n_bands = frame.shexp.n_bands();
        if !(2..=prt_sh::MAX_BANDS).contains(&n_bands) {
            return Err(GpuError::Invalid(format!(
                "SHEXP on the GPU needs 2 to {} bands, got {n_bands}",
                prt_sh::MAX_BANDS
            )));
        }
        let nc = n_coeffs(n_bands);
        let device = &gpu.device;
        let (data, base) = frame_tables(frame);
        let max_binding = gpu.max_storage_binding();
        if (data.len() * 4) as u64 > max_binding {
            return Err(GpuError::Limit(format!(
                "SHEXP tables of {n_bands} bands take {} bytes, more than the adapter's storage binding limit of {max_binding}",
                data.len() * 4
            )));
        }
        use wgpu::util::DeviceExt;
        let tables = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("shexp tables"),
            contents: bytemuck::cast_slice(&data),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("shexp params"),
            size: std::mem::size_of::<ShexpParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shexp"),
            entries: &[
                uniform_entry(0),
                storage_entry(1, true),
                storage_entry(2, true),
                storage_entry(3, true),
                storage_entry(4, true),
                storage_entry(5, false),
                storage_entry(6, false),
                storage_entry(7, false),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("shexp"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let prep_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shexp prep"),
            entries: &[
                uniform_entry(0),
                storage_entry(1, false),
                storage_entry(2, true),
                storage_entry(3, true),
                storage_entry(4, false),
                storage_entry(5, true),
            ],
        });
        let prep_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("shexp prep"),
            bind_group_layouts: &[Some(&prep_layout)],
            immediate_size: 0,
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("shexp.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::wgsl::shexp_source(n_bands).into()),
        });
        let prep_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("prep.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::wgsl::prep_source().into()),
        });
        let pipeline = |entry: &str, layout: &wgpu::PipelineLayout, module: &wgpu::ShaderModule| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(layout),
                module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let accumulate = pipeline("accumulate", &pipeline_layout, &module);
        let exponentiate = pipeline("exponentiate", &pipeline_layout, &module);
        let shade = pipeline("shade_diffuse", &pipeline_layout, &module);
        let pose = pipeline("pose", &prep_pipeline_layout, &prep_module);
        let cull = pipeline("cull", &prep_pipeline_layout, &prep_module);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("{n_bands} bands: {e}")));
        }
        let timestamps = gpu.has_timestamps().then(|| Timestamps {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("shexp passes"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * MAX_PASSES,
            }),
            resolve: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps"),
                size: 16 * MAX_PASSES as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            read: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps read"),
                size: 16 * MAX_PASSES as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            period_ns: gpu.queue.get_timestamp_period() as f64,
        });
        // Chunks keep every per-receiver binding (logs, visibility: 4·n² bytes each) under the
        // storage binding limit and the dispatch under the workgroup-count limit.
        let per_receiver = (4 * nc).max(std::mem::size_of::<GpuReceiver>()) as u64;
        let by_binding = (max_binding / per_receiver) as usize;
        let by_dispatch =
            gpu.limits.max_compute_workgroups_per_dimension as usize * WORKGROUP as usize;
        let max_chunk = round_to_workgroups(by_binding.min(by_dispatch));
        Ok(GpuShexp {
            n_bands,
            base,
            params,
            tables,
            layout,
            prep_layout,
            accumulate,
            accumulate_flat: None,
            tiled: true,
            module,
            pipeline_layout,
            exponentiate,
            shade,
            pose,
            cull,
            buffers: None,
            rest: None,
            glossy: None,
            timestamps,
            max_chunk,
            cull_block: frame.isa.or_fallback().lanes() as u32,
            placeholder: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("prep placeholder"),
                size: PLACEHOLDER_BYTES,
                usage: wgpu::BufferUsages::STORAGE,
                mapped_at_creation: false,
            }),
        })
    }

    /// Uploads the tables of another lighting with the same band count (an environment
    /// rotation, a new map): no recompilation.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when `frame` has another band count.
    pub fn set_lighting(&mut self, gpu: &GpuContext, frame: &FrameContext) -> Result<(), GpuError> {
        if frame.shexp.n_bands() != self.n_bands {
            return Err(GpuError::Invalid(format!(
                "the pipelines are for {} bands, the lighting has {}",
                self.n_bands,
                frame.shexp.n_bands()
            )));
        }
        let (data, base) = frame_tables(frame);
        gpu.queue
            .write_buffer(&self.tables, 0, bytemuck::cast_slice(&data));
        self.base = base;
        self.cull_block = frame.isa.or_fallback().lanes() as u32;
        Ok(())
    }

    /// Uploads a glossy cube map (`B_r * L` of one Phong exponent, built on this band count
    /// with `face_size` texels per face edge: `GlossyCubeMap::for_frame` uses
    /// `prt_shexp::frame::LH_FACE_SIZE`) for frames with [`FrameOptions::glossy_eye`].
    /// The texels are read through the map's own lookup at their centres, as the `LH` map's.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for another band count or a zero face size,
    /// [`GpuError::Limit`] past the binding limit, [`GpuError::Shader`] when the adapter
    /// rejects the glossy pass.
    pub fn set_glossy(
        &mut self,
        gpu: &GpuContext,
        map: &prt_shexp::GlossyCubeMap,
        face_size: usize,
    ) -> Result<(), GpuError> {
        if map.n_bands() != self.n_bands || face_size == 0 {
            return Err(GpuError::Invalid(format!(
                "a glossy map of {} bands and face {face_size} for pipelines of {} bands",
                map.n_bands(),
                self.n_bands
            )));
        }
        let nc = n_coeffs(self.n_bands);
        let fs = face_size;
        let mut data = Vec::with_capacity(6 * fs * fs * 3 * nc);
        let mut texel = vec![0.0f32; 3 * nc];
        for face in 0..6 {
            for j in 0..fs {
                for i in 0..fs {
                    let s = (i as f32 + 0.5) / fs as f32;
                    let t = (j as f32 + 0.5) / fs as f32;
                    map.lookup(cube_direction(CubeFace::from_index(face), s, t), &mut texel);
                    data.extend_from_slice(&texel);
                }
            }
        }
        if (data.len() * 4) as u64 > gpu.max_storage_binding() {
            return Err(GpuError::Limit(format!(
                "a glossy map of {} bytes exceeds the storage binding limit",
                data.len() * 4
            )));
        }
        use wgpu::util::DeviceExt;
        let buffer = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("glossy map"),
                contents: bytemuck::cast_slice(&data),
                usage: wgpu::BufferUsages::STORAGE,
            });
        if let Some(g) = &mut self.glossy {
            g.map = buffer;
            g.face_size = fs as u32;
            return Ok(());
        }
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("glossy"),
            entries: &[
                uniform_entry(0),
                storage_entry(1, true),
                storage_entry(2, true),
                storage_entry(3, true),
                storage_entry(4, false),
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("glossy"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("glossy.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::wgsl::glossy_source(self.n_bands).into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("shade_glossy"),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("shade_glossy"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("glossy: {e}")));
        }
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("glossy params"),
            size: std::mem::size_of::<crate::layout::GlossyParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.glossy = Some(Glossy {
            pipeline,
            layout,
            map: buffer,
            params,
            face_size: fs as u32,
        });
        Ok(())
    }

    /// Whether the accumulation stages 64 spheres at a time in workgroup memory (the
    /// default) or reads each sphere from the storage buffer (`false`: the flat loop,
    /// compiled on first use; for measuring what the tiling buys).
    ///
    /// # Errors
    /// [`GpuError::Shader`] when the adapter rejects the flat pipeline.
    pub fn set_tiled(&mut self, gpu: &GpuContext, tiled: bool) -> Result<(), GpuError> {
        if !tiled && self.accumulate_flat.is_none() {
            let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let p = gpu
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("accumulate (flat)"),
                    layout: Some(&self.pipeline_layout),
                    module: &self.module,
                    entry_point: Some("accumulate"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &[("TILED", 0.0)],
                        ..Default::default()
                    },
                    cache: None,
                });
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(GpuError::Shader(format!("flat accumulation: {e}")));
            }
            self.accumulate_flat = Some(p);
        }
        self.tiled = tiled;
        Ok(())
    }

    /// Whether the accumulation is tiled ([`set_tiled`](Self::set_tiled)).
    pub fn tiled(&self) -> bool {
        self.tiled
    }

    /// Receivers per distance-culling block: the SIMD width of the CPU context the tables
    /// came from (8 or 16), so that GPU and CPU keep the same spheres per receiver.
    pub fn cull_block(&self) -> u32 {
        self.cull_block
    }

    /// Sets the culling block (a divisor of the workgroup size, 64: 1, 2, 4, 8, 16, 32, 64).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for another value.
    pub fn set_cull_block(&mut self, receivers: u32) -> Result<(), GpuError> {
        if receivers == 0 || !WORKGROUP.is_multiple_of(receivers) {
            return Err(GpuError::Invalid(format!(
                "a culling block of {receivers} receivers does not divide the workgroup of {WORKGROUP}"
            )));
        }
        self.cull_block = receivers;
        Ok(())
    }

    /// Keeps `rest` spheres on the GPU for [`shade_posed`](Self::shade_posed); sphere `i`
    /// is posed by transform `transform_of[i]` of each frame.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when the lengths differ or a sphere is not finite or has no
    /// positive radius, [`GpuError::Limit`] past the storage binding limit.
    pub fn bind_rest_spheres(
        &mut self,
        gpu: &GpuContext,
        rest: &[Sphere],
        transform_of: &[u32],
    ) -> Result<(), GpuError> {
        if rest.len() != transform_of.len() {
            return Err(GpuError::Invalid(format!(
                "{} rest spheres but {} transform indices",
                rest.len(),
                transform_of.len()
            )));
        }
        if let Some(k) = rest
            .iter()
            .position(|s| !(s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0))
        {
            return Err(GpuError::Invalid(format!(
                "rest sphere {k} is not finite or has no positive radius"
            )));
        }
        let bytes = (rest.len().max(1) * std::mem::size_of::<GpuRestSphere>()) as u64;
        if bytes > gpu.max_storage_binding() {
            return Err(GpuError::Limit(format!(
                "{} rest spheres take {bytes} bytes, more than the storage binding limit of {}",
                rest.len(),
                gpu.max_storage_binding()
            )));
        }
        let mut data: Vec<GpuRestSphere> = rest
            .iter()
            .zip(transform_of)
            .map(|(s, &t)| GpuRestSphere {
                center: s.center.to_array(),
                radius: s.radius,
                transform: t,
                ..Default::default()
            })
            .collect();
        if data.is_empty() {
            data.push(GpuRestSphere::default());
        }
        use wgpu::util::DeviceExt;
        let buffer = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("rest spheres"),
                contents: bytemuck::cast_slice(&data),
                usage: wgpu::BufferUsages::STORAGE,
            });
        self.rest = Some(RestSpheres {
            n: rest.len(),
            n_transforms_min: transform_of.iter().max().map_or(0, |m| m + 1),
            buffer,
            transforms: None,
        });
        Ok(())
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Receivers per chunk (a frame with more runs in several chunks).
    pub fn max_chunk(&self) -> usize {
        self.max_chunk
    }

    /// Limits the chunk size (tests of the chunking; at least one workgroup).
    pub fn set_max_chunk(&mut self, receivers: usize) {
        self.max_chunk = round_to_workgroups(
            receivers.clamp(WORKGROUP as usize, self.max_chunk.max(WORKGROUP as usize)),
        );
        self.buffers = None;
    }

    /// Buffers for `receivers` per chunk, `spheres` spheres and `bits` culling words.
    fn ensure_buffers(&mut self, gpu: &GpuContext, receivers: usize, spheres: usize, bits: usize) {
        let nc = n_coeffs(self.n_bands);
        let receivers = receivers.clamp(1, self.max_chunk);
        let spheres = spheres.max(1);
        let bits = bits.max(1);
        if let Some(b) = &self.buffers
            && b.capacity >= receivers
            && b.sphere_capacity >= spheres
            && b.bits_capacity >= bits
        {
            return;
        }
        let (receivers, spheres, bits) = match &self.buffers {
            Some(b) => (
                receivers.max(b.capacity),
                spheres.max(b.sphere_capacity),
                bits.max(b.bits_capacity),
            ),
            None => (receivers, spheres, bits),
        };
        let device = &gpu.device;
        let storage = |label, size: usize| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_DST
                    | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        };
        let sphere_buf = storage("spheres", spheres * std::mem::size_of::<GpuSphere>());
        let receiver_buf = storage("receivers", receivers * std::mem::size_of::<GpuReceiver>());
        let logs = storage("logs", receivers * nc * 4);
        let vis = storage("visibility", receivers * nc * 4);
        // The radiance is also a vertex buffer (`Float32x4` per receiver): a raster
        // pipeline can draw it without a readback.
        let radiance = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("radiance"),
            size: (receivers * 16) as u64,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::VERTEX,
            mapped_at_creation: false,
        });
        let cull_bits = storage("cull bits", bits * 4);
        let glossy = storage("glossy", receivers * 16);
        let staging_size = (receivers * nc * 4)
            .max(bits * 4)
            .max(spheres * std::mem::size_of::<GpuSphere>());
        let staging = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size: staging_size as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shexp"),
            layout: &self.layout,
            entries: &[
                (0, &self.params),
                (1, &sphere_buf),
                (2, &receiver_buf),
                (3, &self.tables),
                (4, &cull_bits),
                (5, &logs),
                (6, &vis),
                (7, &radiance),
            ]
            .map(|(binding, b)| wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            }),
        });
        self.buffers = Some(FrameBuffers {
            capacity: receivers,
            sphere_capacity: spheres,
            bits_capacity: bits,
            spheres: sphere_buf,
            receivers: receiver_buf,
            logs,
            vis,
            radiance,
            cull_bits,
            glossy,
            staging,
            staging_size,
            bind_group,
        });
    }

    /// One frame: exit radiance for albedo 1 at each receiver (unit normals) under the
    /// blockers `spheres` (posed on the host), by `options.method`. Spheres with a
    /// non-finite centre or a radius that is not positive are dropped (the CPU kernel skips
    /// them).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when the slices disagree in length,
    /// [`GpuError::Unsupported`] for `ExpMethod::Exact`, [`GpuError::Limit`] when the
    /// spheres exceed a storage binding, [`GpuError::Readback`] when mapping fails.
    pub fn shade(
        &mut self,
        gpu: &GpuContext,
        options: &FrameOptions,
        positions: &[Vec3],
        normals: &[Vec3],
        spheres: &[Sphere],
    ) -> Result<GpuFrame, GpuError> {
        self.frame(
            gpu,
            options,
            ReceiverInput::Host(positions, normals),
            SphereInput::Posed(spheres),
        )
    }

    /// One per-pixel frame: the receivers are the pixels of `gbuffer` (rendered with
    /// [`crate::GBuffer::render`]), gathered on the GPU chunk by chunk, row-major from the
    /// top row; background pixels shade to junk that a renderer masks with the G-buffer's
    /// alpha. With `options.read_radiance` off nothing is read back (the radiance of the
    /// last chunk stays in [`radiance_buffer`](Self::radiance_buffer)).
    ///
    /// # Errors
    /// As [`shade`](Self::shade).
    pub fn shade_gbuffer(
        &mut self,
        gpu: &GpuContext,
        options: &FrameOptions,
        gbuffer: &crate::GBuffer,
        spheres: &[Sphere],
    ) -> Result<GpuFrame, GpuError> {
        self.frame(
            gpu,
            options,
            ReceiverInput::GBuffer(gbuffer),
            SphereInput::Posed(spheres),
        )
    }

    /// One frame with the spheres of [`bind_rest_spheres`](Self::bind_rest_spheres) posed
    /// on the GPU by `transforms` (rest sphere `i` by `transforms[transform_of[i]]`): the
    /// frame uploads the receivers and the transforms only.
    ///
    /// # Errors
    /// As [`shade`](Self::shade); [`GpuError::Invalid`] without bound rest spheres or with
    /// fewer transforms than the rest spheres name.
    pub fn shade_posed(
        &mut self,
        gpu: &GpuContext,
        options: &FrameOptions,
        positions: &[Vec3],
        normals: &[Vec3],
        transforms: &[SphereTransform],
    ) -> Result<GpuFrame, GpuError> {
        self.frame(
            gpu,
            options,
            ReceiverInput::Host(positions, normals),
            SphereInput::Transforms(transforms),
        )
    }

    fn frame(
        &mut self,
        gpu: &GpuContext,
        options: &FrameOptions,
        receivers: ReceiverInput<'_>,
        input: SphereInput<'_>,
    ) -> Result<GpuFrame, GpuError> {
        let n = match receivers {
            ReceiverInput::Host(positions, normals) => {
                if positions.len() != normals.len() {
                    return Err(GpuError::Invalid(format!(
                        "{} positions but {} normals",
                        positions.len(),
                        normals.len()
                    )));
                }
                positions.len()
            }
            ReceiverInput::GBuffer(g) => g.n_pixels(),
        };
        let (method, terms, threshold, squarings) = if options.products {
            (0, 1, 0.0, 0)
        } else {
            method_code(options.method)?
        };
        if options.glossy_eye.is_some() && self.glossy.is_none() {
            return Err(GpuError::Invalid(
                "a glossy frame needs set_glossy first".into(),
            ));
        }
        let t_frame = Instant::now();
        let host_spheres: Vec<GpuSphere> = match input {
            SphereInput::Posed(spheres) => spheres
                .iter()
                .filter(|s| s.center.is_finite() && s.radius > 0.0)
                .map(|s| GpuSphere {
                    center: s.center.to_array(),
                    radius: s.radius,
                })
                .collect(),
            SphereInput::Transforms(_) => Vec::new(),
        };
        let n_spheres = match input {
            SphereInput::Posed(_) => host_spheres.len(),
            SphereInput::Transforms(t) => {
                let rest = self.rest.as_ref().ok_or_else(|| {
                    GpuError::Invalid("shade_posed needs bind_rest_spheres first".into())
                })?;
                if (t.len() as u64) < u64::from(rest.n_transforms_min) {
                    return Err(GpuError::Invalid(format!(
                        "{} transforms, the rest spheres name {}",
                        t.len(),
                        rest.n_transforms_min
                    )));
                }
                rest.n
            }
        };
        let max_binding = gpu.max_storage_binding();
        let sphere_bytes = (n_spheres * std::mem::size_of::<GpuSphere>()) as u64;
        if sphere_bytes > max_binding {
            return Err(GpuError::Limit(format!(
                "{n_spheres} spheres take {sphere_bytes} bytes, more than the storage binding limit of {max_binding}"
            )));
        }
        let nc = n_coeffs(self.n_bands);
        let words = n_spheres.div_ceil(32);
        let block = self.cull_block as usize;
        // Chunks keep the culling bits under the binding limit too.
        let chunk = match options.cull {
            Some(_) => {
                let by_bits = (max_binding / (4 * words.max(1) as u64)) as usize * block;
                round_to_workgroups(self.max_chunk.min(by_bits))
            }
            None => self.max_chunk,
        };
        let mut frame = GpuFrame {
            radiance: Vec::with_capacity(n),
            ..Default::default()
        };
        frame.timings.clock = match (options.timing, self.timestamps.is_some()) {
            (Timing::PerStageWall, _) => TimingClock::WallClock,
            (_, true) => TimingClock::GpuTimestamps,
            (Timing::PerStage, false) => TimingClock::WallClock,
            (Timing::Total, false) => TimingClock::NotMeasured,
        };
        let bits_per_chunk = options.cull.map_or(1, |_| chunk.div_ceil(block) * words);
        self.ensure_buffers(gpu, n.min(chunk), n_spheres, bits_per_chunk);
        let (cull_block, cull_words, min_weight) = match options.cull {
            Some(c) => (self.cull_block, words as u32, c.min_weight),
            None => (0, 0, 0.0),
        };
        let base = ShexpParams {
            n_spheres: n_spheres as u32,
            method,
            terms,
            threshold,
            squarings,
            products: u32::from(options.products),
            ..self.base
        };
        let t = Instant::now();
        let mut transforms_len = 0;
        match input {
            SphereInput::Posed(_) => {
                if !host_spheres.is_empty() {
                    let b = self.buffers.as_ref().expect("buffers");
                    gpu.queue
                        .write_buffer(&b.spheres, 0, bytemuck::cast_slice(&host_spheres));
                }
            }
            SphereInput::Transforms(t) => {
                transforms_len = t.len();
                let rest = self.rest.as_mut().expect("checked");
                let need = t.len().max(1);
                if rest.transforms.as_ref().is_none_or(|(_, cap)| *cap < need) {
                    rest.transforms = Some((
                        gpu.device.create_buffer(&wgpu::BufferDescriptor {
                            label: Some("sphere transforms"),
                            size: (need * std::mem::size_of::<SphereTransform>()) as u64,
                            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                            mapped_at_creation: false,
                        }),
                        need,
                    ));
                }
                if !t.is_empty() {
                    let (buf, _) = rest.transforms.as_ref().expect("just made");
                    gpu.queue.write_buffer(buf, 0, bytemuck::cast_slice(t));
                }
            }
        }
        frame.timings.upload_s += t.elapsed().as_secs_f64();
        let prep = self.prep_bind_group(gpu);
        if let SphereInput::Transforms(_) = input {
            let params = ShexpParams {
                n_transforms: transforms_len as u32,
                ..base
            };
            gpu.queue
                .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
            let groups = (n_spheres as u32).div_ceil(WORKGROUP).max(1);
            self.run_passes(
                gpu,
                &[(Stage::Pose, &self.pose, &prep, [groups, 1])],
                options.timing,
                &mut frame.timings,
            )?;
            if options.read_logs {
                let s: Vec<GpuSphere> = self.read(gpu, Which::Spheres, n_spheres * 16)?;
                frame.posed = s
                    .iter()
                    .map(|s| Sphere {
                        center: Vec3::from_array(s.center),
                        radius: s.radius,
                    })
                    .collect();
            }
        }
        let mut start = 0;
        while start < n {
            let len = (n - start).min(chunk);
            let t = Instant::now();
            let b = self.buffers.as_ref().expect("buffers");
            let gather = match receivers {
                ReceiverInput::Host(positions, normals) => {
                    let recv: Vec<GpuReceiver> = (start..start + len)
                        .map(|i| GpuReceiver {
                            position: positions[i].to_array(),
                            normal: normals[i].to_array(),
                            ..Default::default()
                        })
                        .collect();
                    gpu.queue
                        .write_buffer(&b.receivers, 0, bytemuck::cast_slice(&recv));
                    None
                }
                ReceiverInput::GBuffer(g) => {
                    g.write_params(gpu, start as u32, len as u32);
                    Some((g, g.gather_bind_group(gpu, &b.receivers)))
                }
            };
            let params = ShexpParams {
                n_receivers: len as u32,
                cull_block,
                cull_words,
                min_weight,
                ..base
            };
            gpu.queue
                .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
            let glossy_bind = match (options.glossy_eye, &self.glossy) {
                (Some(eye), Some(g)) => {
                    gpu.queue.write_buffer(
                        &g.params,
                        0,
                        bytemuck::bytes_of(&crate::layout::GlossyParams {
                            eye: eye.to_array(),
                            n_receivers: len as u32,
                            face_size: g.face_size,
                            ..Default::default()
                        }),
                    );
                    Some(
                        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                            label: Some("glossy"),
                            layout: &g.layout,
                            entries: &[
                                (0, &g.params),
                                (1, &b.receivers),
                                (2, &b.vis),
                                (3, &g.map),
                                (4, &b.glossy),
                            ]
                            .map(|(binding, buf)| {
                                wgpu::BindGroupEntry {
                                    binding,
                                    resource: buf.as_entire_binding(),
                                }
                            }),
                        }),
                    )
                }
                _ => None,
            };
            frame.timings.upload_s += t.elapsed().as_secs_f64();
            let groups = (len as u32).div_ceil(WORKGROUP);
            let main = &b.bind_group;
            let mut passes: Vec<(Stage, &wgpu::ComputePipeline, &wgpu::BindGroup, [u32; 2])> =
                Vec::new();
            if let Some((g, bg)) = &gather {
                passes.push((Stage::Gather, &g.gather, bg, [groups, 1]));
            }
            if cull_block > 0 && cull_words > 0 {
                let n_blocks = (len as u32).div_ceil(cull_block);
                passes.push((
                    Stage::Cull,
                    &self.cull,
                    &prep,
                    [n_blocks.div_ceil(WORKGROUP), cull_words],
                ));
            }
            let accumulate = match (&self.accumulate_flat, self.tiled) {
                (Some(flat), false) => flat,
                _ => &self.accumulate,
            };
            passes.push((Stage::Accumulate, accumulate, main, [groups, 1]));
            if !options.products {
                passes.push((Stage::Exponentiate, &self.exponentiate, main, [groups, 1]));
            }
            passes.push((Stage::Shade, &self.shade, main, [groups, 1]));
            if let (Some(bg), Some(g)) = (&glossy_bind, &self.glossy) {
                passes.push((Stage::Glossy, &g.pipeline, bg, [groups, 1]));
            }
            self.run_passes(gpu, &passes, options.timing, &mut frame.timings)?;
            let t = Instant::now();
            if options.read_radiance {
                let rad: Vec<[f32; 4]> = self.read(gpu, Which::Radiance, len * 16)?;
                frame
                    .radiance
                    .extend(rad.iter().map(|c| [c[0], c[1], c[2]]));
            }
            if glossy_bind.is_some() {
                let gl: Vec<[f32; 4]> = self.read(gpu, Which::Glossy, len * 16)?;
                frame.glossy.extend(gl.iter().map(|c| [c[0], c[1], c[2]]));
            }
            if options.read_logs {
                frame
                    .logs
                    .extend(self.read::<f32>(gpu, Which::Logs, len * nc * 4)?);
                if cull_block > 0 && cull_words > 0 {
                    let words = len.div_ceil(block) * cull_words as usize;
                    frame
                        .cull_bits
                        .extend(self.read::<u32>(gpu, Which::CullBits, words * 4)?);
                }
            }
            if options.read_visibility {
                frame
                    .visibility
                    .extend(self.read::<f32>(gpu, Which::Visibility, len * nc * 4)?);
            }
            frame.timings.readback_s += t.elapsed().as_secs_f64();
            start += len;
        }
        frame.timings.total_s = t_frame.elapsed().as_secs_f64();
        Ok(frame)
    }

    /// The bind group of the posing and culling passes (made per frame: cheap, and the
    /// transform buffer may have grown).
    fn prep_bind_group(&self, gpu: &GpuContext) -> wgpu::BindGroup {
        let b = self.buffers.as_ref().expect("buffers");
        // Without rest spheres the posing bindings get the placeholder (the pass does not run).
        let rest = self.rest.as_ref().map_or(&self.placeholder, |r| &r.buffer);
        let transforms = self
            .rest
            .as_ref()
            .and_then(|r| r.transforms.as_ref())
            .map_or(&self.placeholder, |(t, _)| t);
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shexp prep"),
            layout: &self.prep_layout,
            entries: &[
                (0, &self.params),
                (1, &b.spheres),
                (2, &b.receivers),
                (3, rest),
                (4, &b.cull_bits),
                (5, transforms),
            ]
            .map(|(binding, buf)| wgpu::BindGroupEntry {
                binding,
                resource: buf.as_entire_binding(),
            }),
        })
    }

    /// The exponentiation pass alone on given logs (`n²` per receiver): returns the
    /// visibility vectors, `n²` per receiver.
    ///
    /// # Errors
    /// As [`shade`](Self::shade); [`GpuError::Invalid`] when `logs.len()` is not a multiple
    /// of `n²`.
    pub fn exponentiate_logs(
        &mut self,
        gpu: &GpuContext,
        method: ExpMethod,
        logs: &[f32],
    ) -> Result<Vec<f32>, GpuError> {
        let nc = n_coeffs(self.n_bands);
        if !logs.len().is_multiple_of(nc) {
            return Err(GpuError::Invalid(format!(
                "{} log coefficients is not a multiple of {nc}",
                logs.len()
            )));
        }
        let (method, terms, threshold, squarings) = method_code(method)?;
        let n = logs.len() / nc;
        self.ensure_buffers(gpu, n, 1, 1);
        let mut out = Vec::with_capacity(logs.len());
        let mut timings = StageTimings::default();
        let mut start = 0;
        while start < n {
            let len = (n - start).min(self.max_chunk);
            let params = ShexpParams {
                n_receivers: len as u32,
                method,
                terms,
                threshold,
                squarings,
                ..self.base
            };
            let b = self.buffers.as_ref().expect("buffers");
            gpu.queue.write_buffer(
                &b.logs,
                0,
                bytemuck::cast_slice(&logs[start * nc..(start + len) * nc]),
            );
            gpu.queue
                .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
            let groups = (len as u32).div_ceil(WORKGROUP);
            self.run_passes(
                gpu,
                &[(
                    Stage::Exponentiate,
                    &self.exponentiate,
                    &b.bind_group,
                    [groups, 1],
                )],
                Timing::Total,
                &mut timings,
            )?;
            out.extend(self.read::<f32>(gpu, Which::Visibility, len * nc * 4)?);
            start += len;
        }
        Ok(out)
    }

    /// Encodes and submits `passes` (stage, pipeline, bind group, workgroups in x and y),
    /// timing them into `timings`: GPU timestamps when the adapter has them; otherwise,
    /// with [`Timing::PerStage`] (or always with [`Timing::PerStageWall`]), one submission
    /// and queue wait per pass.
    fn run_passes(
        &self,
        gpu: &GpuContext,
        passes: &[(Stage, &wgpu::ComputePipeline, &wgpu::BindGroup, [u32; 2])],
        timing: Timing,
        timings: &mut StageTimings,
    ) -> Result<(), GpuError> {
        let stamps = self
            .timestamps
            .as_ref()
            .filter(|_| timing != Timing::PerStageWall);
        let separate = stamps.is_none() && timing != Timing::Total;
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let mut secs = vec![0.0f64; passes.len()];
        for (k, (_, pipeline, bind_group, [gx, gy])) in passes.iter().enumerate() {
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: None,
                    timestamp_writes: stamps.map(|s| wgpu::ComputePassTimestampWrites {
                        query_set: &s.set,
                        beginning_of_pass_write_index: Some(2 * k as u32),
                        end_of_pass_write_index: Some(2 * k as u32 + 1),
                    }),
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, *bind_group, &[]);
                pass.dispatch_workgroups(*gx, *gy, 1);
            }
            if separate {
                let t = Instant::now();
                gpu.queue.submit([enc.finish()]);
                wait(gpu)?;
                secs[k] = t.elapsed().as_secs_f64();
                enc = gpu.device.create_command_encoder(&Default::default());
            }
        }
        let n_queries = 2 * passes.len() as u32;
        if let Some(s) = stamps {
            enc.resolve_query_set(&s.set, 0..n_queries, &s.resolve, 0);
            enc.copy_buffer_to_buffer(&s.resolve, 0, &s.read, 0, 8 * u64::from(n_queries));
        }
        gpu.queue.submit([enc.finish()]);
        wait(gpu)?;
        if let Some(s) = stamps {
            let ticks: Vec<u64> = map_read(gpu, &s.read, 8 * n_queries as usize)?;
            for (k, sec) in secs.iter_mut().enumerate() {
                *sec = ticks[2 * k + 1].saturating_sub(ticks[2 * k]) as f64 * s.period_ns * 1e-9;
            }
        }
        if stamps.is_some() || separate {
            for ((stage, ..), s) in passes.iter().zip(secs) {
                *match stage {
                    Stage::Gather => &mut timings.gather_s,
                    Stage::Pose => &mut timings.pose_s,
                    Stage::Cull => &mut timings.cull_s,
                    Stage::Accumulate => &mut timings.accumulate_s,
                    Stage::Exponentiate => &mut timings.exponentiate_s,
                    Stage::Shade => &mut timings.shade_s,
                    Stage::Glossy => &mut timings.glossy_s,
                } += s;
            }
        }
        Ok(())
    }

    /// Copies the first `bytes` of a frame buffer to the staging buffer and reads them.
    fn read<T: bytemuck::Pod>(
        &self,
        gpu: &GpuContext,
        which: Which,
        bytes: usize,
    ) -> Result<Vec<T>, GpuError> {
        let b = self.buffers.as_ref().expect("buffers");
        let src = match which {
            Which::Radiance => &b.radiance,
            Which::Logs => &b.logs,
            Which::Visibility => &b.vis,
            Which::CullBits => &b.cull_bits,
            Which::Spheres => &b.spheres,
            Which::Glossy => &b.glossy,
        };
        if bytes > b.staging_size {
            return Err(GpuError::Readback(format!(
                "{bytes} bytes exceed the staging buffer of {}",
                b.staging_size
            )));
        }
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, 0, &b.staging, 0, bytes as u64);
        gpu.queue.submit([enc.finish()]);
        map_read(gpu, &b.staging, bytes)
    }

    /// The radiance buffer of the last chunk (`vec4<f32>` per receiver, `w` unused), for
    /// a render pipeline that reads it on the GPU without a readback; `None` before the
    /// first frame. Holds the whole frame when it fit one chunk ([`max_chunk`](Self::max_chunk)).
    pub fn radiance_buffer(&self) -> Option<&wgpu::Buffer> {
        self.buffers.as_ref().map(|b| &b.radiance)
    }
}

/// Bytes of [`GpuShexp`]'s placeholder binding: one rest sphere or transform at least.
const PLACEHOLDER_BYTES: u64 = {
    let a = std::mem::size_of::<GpuRestSphere>();
    let b = std::mem::size_of::<SphereTransform>();
    (if a > b { a } else { b }) as u64
};

/// `n` rounded down to whole workgroups (at least one): chunks then start on culling
/// block boundaries.
fn round_to_workgroups(n: usize) -> usize {
    (n / WORKGROUP as usize).max(1) * WORKGROUP as usize
}

#[derive(Clone, Copy)]
enum Which {
    Radiance,
    Logs,
    Visibility,
    CullBits,
    Spheres,
    Glossy,
}

/// Waits for the queue to finish.
fn wait(gpu: &GpuContext) -> Result<(), GpuError> {
    gpu.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map(|_| ())
        .map_err(|e| GpuError::Readback(format!("waiting for the queue: {e}")))
}

/// Maps the first `bytes` of a `MAP_READ` buffer and copies them out.
pub(crate) fn map_read<T: bytemuck::Pod>(
    gpu: &GpuContext,
    buffer: &wgpu::Buffer,
    bytes: usize,
) -> Result<Vec<T>, GpuError> {
    let (tx, rx) = mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, 0..bytes as u64, move |r| {
        let _ = tx.send(r);
    });
    wait(gpu)?;
    rx.recv()
        .map_err(|e| GpuError::Readback(format!("map callback dropped: {e}")))?
        .map_err(|e| GpuError::Readback(format!("mapping a result buffer: {e}")))?;
    let out = {
        let view = buffer
            .get_mapped_range(0..bytes as u64)
            .map_err(|e| GpuError::Readback(format!("mapped range: {e}")))?;
        bytemuck::pod_collect_to_vec::<u8, T>(&view)
    };
    buffer.unmap();
    Ok(out)
}
