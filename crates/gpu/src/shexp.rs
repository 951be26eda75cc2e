//! SHEXP on the GPU: per-receiver log accumulation over blocker spheres, exponentiation
//! (OL, HYB, PS*-2, PS*), and diffuse shading through the `LH(N)` cube map, as three
//! compute passes over the same buffers (dissertation chapter 3; Ren et al. 2006).
//!
//! [`GpuShexp::new`] uploads the tables of a [`prt_shexp::FrameContext`] (its log-cap rows,
//! its OL table, its `LH` cube map, its Γ) and compiles the passes for its band count;
//! [`GpuShexp::shade`] runs one frame for any receivers and spheres, in chunks that keep
//! every storage binding under the adapter's limit, and reads the radiance (optionally the
//! logs and visibility vectors) back. [`GpuShexp::exponentiate_logs`] runs only the
//! exponentiation on given logs (parity tests of the exponentiation alone).

use std::sync::mpsc;
use std::time::Instant;

use glam::Vec3;
use prt_geom::Sphere;
use prt_scene::{CubeFace, cube_direction};
use prt_sh::{ExpMethod, SQRT_4PI, n_coeffs};
use prt_shexp::FrameContext;

use crate::layout::{GpuReceiver, GpuSphere, ShexpParams};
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
    /// Writing spheres, receivers and parameters (wall clock).
    pub upload_s: f64,
    /// The accumulation pass.
    pub accumulate_s: f64,
    /// The exponentiation pass.
    pub exponentiate_s: f64,
    /// The shading pass.
    pub shade_s: f64,
    /// Copy to host and map (wall clock).
    pub readback_s: f64,
    /// The whole frame, wall clock, upload to host copy.
    pub total_s: f64,
    /// What the three pass times were measured with.
    pub clock: TimingClock,
}

/// Options of one GPU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOptions {
    /// Exponentiation method (every [`ExpMethod`] but `Exact`).
    pub method: ExpMethod,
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
    /// Summed SH logs, `n²` per receiver (empty unless requested).
    pub logs: Vec<f32>,
    /// SH visibility `exp*(logs)`, `n²` per receiver (empty unless requested).
    pub visibility: Vec<f32>,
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
        ..Default::default()
    };
    (data, params)
}

/// Buffers of one frame chunk, sized for `capacity` receivers and `sphere_capacity` spheres.
struct FrameBuffers {
    capacity: usize,
    sphere_capacity: usize,
    spheres: wgpu::Buffer,
    receivers: wgpu::Buffer,
    logs: wgpu::Buffer,
    vis: wgpu::Buffer,
    radiance: wgpu::Buffer,
    staging: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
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
    accumulate: wgpu::ComputePipeline,
    exponentiate: wgpu::ComputePipeline,
    shade: wgpu::ComputePipeline,
    buffers: Option<FrameBuffers>,
    timestamps: Option<Timestamps>,
    max_chunk: usize,
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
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
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                storage_entry(1, true),
                storage_entry(2, true),
                storage_entry(3, true),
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
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("shexp.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::wgsl::shexp_source(n_bands).into()),
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let accumulate = pipeline("accumulate");
        let exponentiate = pipeline("exponentiate");
        let shade = pipeline("shade_diffuse");
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("{n_bands} bands: {e}")));
        }
        let timestamps = gpu.has_timestamps().then(|| Timestamps {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("shexp passes"),
                ty: wgpu::QueryType::Timestamp,
                count: 6,
            }),
            resolve: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps"),
                size: 48,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            read: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps read"),
                size: 48,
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
        let max_chunk = by_binding.min(by_dispatch).max(WORKGROUP as usize);
        Ok(GpuShexp {
            n_bands,
            base,
            params,
            tables,
            layout,
            accumulate,
            exponentiate,
            shade,
            buffers: None,
            timestamps,
            max_chunk,
        })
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
        self.max_chunk =
            receivers.clamp(WORKGROUP as usize, self.max_chunk.max(WORKGROUP as usize));
        self.buffers = None;
    }

    fn ensure_buffers(&mut self, gpu: &GpuContext, receivers: usize, spheres: usize) {
        let nc = n_coeffs(self.n_bands);
        let receivers = receivers.clamp(1, self.max_chunk);
        let spheres = spheres.max(1);
        if let Some(b) = &self.buffers
            && b.capacity >= receivers
            && b.sphere_capacity >= spheres
        {
            return;
        }
        let (receivers, spheres) = match &self.buffers {
            Some(b) => (receivers.max(b.capacity), spheres.max(b.sphere_capacity)),
            None => (receivers, spheres),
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
        let radiance = storage("radiance", receivers * 16);
        let staging = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size: (receivers * nc * 4) as u64,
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
            spheres: sphere_buf,
            receivers: receiver_buf,
            logs,
            vis,
            radiance,
            staging,
            bind_group,
        });
    }

    /// One frame: exit radiance for albedo 1 at each receiver (unit normals) under the
    /// blockers `spheres`, by `options.method`. Spheres with a non-finite centre or a
    /// radius that is not positive are dropped (the CPU kernel skips them).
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
        if positions.len() != normals.len() {
            return Err(GpuError::Invalid(format!(
                "{} positions but {} normals",
                positions.len(),
                normals.len()
            )));
        }
        let (method, terms, threshold, squarings) = method_code(options.method)?;
        let t_frame = Instant::now();
        let spheres: Vec<GpuSphere> = spheres
            .iter()
            .filter(|s| s.center.is_finite() && s.radius > 0.0)
            .map(|s| GpuSphere {
                center: s.center.to_array(),
                radius: s.radius,
            })
            .collect();
        let sphere_bytes = (spheres.len() * std::mem::size_of::<GpuSphere>()) as u64;
        if sphere_bytes > gpu.max_storage_binding() {
            return Err(GpuError::Limit(format!(
                "{} spheres take {sphere_bytes} bytes, more than the storage binding limit of {}",
                spheres.len(),
                gpu.max_storage_binding()
            )));
        }
        let n = positions.len();
        let nc = n_coeffs(self.n_bands);
        let mut frame = GpuFrame {
            radiance: Vec::with_capacity(n),
            ..Default::default()
        };
        frame.timings.clock = match (options.timing, self.timestamps.is_some()) {
            (_, true) => TimingClock::GpuTimestamps,
            (Timing::PerStage, false) => TimingClock::WallClock,
            (Timing::Total, false) => TimingClock::NotMeasured,
        };
        self.ensure_buffers(gpu, n, spheres.len());
        let t = Instant::now();
        {
            let b = self.buffers.as_ref().expect("buffers");
            if !spheres.is_empty() {
                gpu.queue
                    .write_buffer(&b.spheres, 0, bytemuck::cast_slice(&spheres));
            }
        }
        frame.timings.upload_s += t.elapsed().as_secs_f64();
        let mut start = 0;
        while start < n {
            let len = (n - start).min(self.max_chunk);
            let t = Instant::now();
            let recv: Vec<GpuReceiver> = (start..start + len)
                .map(|i| GpuReceiver {
                    position: positions[i].to_array(),
                    normal: normals[i].to_array(),
                    ..Default::default()
                })
                .collect();
            let params = ShexpParams {
                n_receivers: len as u32,
                n_spheres: spheres.len() as u32,
                method,
                terms,
                threshold,
                squarings,
                ..self.base
            };
            let b = self.buffers.as_ref().expect("buffers");
            gpu.queue
                .write_buffer(&b.receivers, 0, bytemuck::cast_slice(&recv));
            gpu.queue
                .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
            frame.timings.upload_s += t.elapsed().as_secs_f64();
            let passes = [&self.accumulate, &self.exponentiate, &self.shade];
            self.run_passes(gpu, &passes, len, options.timing, &mut frame.timings)?;
            let t = Instant::now();
            let rad: Vec<[f32; 4]> = self.read(gpu, Which::Radiance, len * 16)?;
            frame
                .radiance
                .extend(rad.iter().map(|c| [c[0], c[1], c[2]]));
            if options.read_logs {
                frame
                    .logs
                    .extend(self.read::<f32>(gpu, Which::Logs, len * nc * 4)?);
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
        self.ensure_buffers(gpu, n, 1);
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
            self.run_passes(gpu, &[&self.exponentiate], len, Timing::Total, &mut timings)?;
            out.extend(self.read::<f32>(gpu, Which::Visibility, len * nc * 4)?);
            start += len;
        }
        Ok(out)
    }

    /// Encodes and submits `passes` over `len` receivers, timing them into `timings`.
    fn run_passes(
        &self,
        gpu: &GpuContext,
        passes: &[&wgpu::ComputePipeline],
        len: usize,
        timing: Timing,
        timings: &mut StageTimings,
    ) -> Result<(), GpuError> {
        let b = self.buffers.as_ref().expect("buffers");
        let groups = (len as u32).div_ceil(WORKGROUP);
        let stamps = self.timestamps.as_ref().filter(|_| passes.len() == 3);
        let separate = stamps.is_none() && timing == Timing::PerStage && passes.len() == 3;
        let slots = [
            &mut timings.accumulate_s,
            &mut timings.exponentiate_s,
            &mut timings.shade_s,
        ];
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let mut secs = [0.0f64; 3];
        for (k, pipeline) in passes.iter().enumerate() {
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
                pass.set_bind_group(0, &b.bind_group, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            if separate {
                let t = Instant::now();
                gpu.queue.submit([enc.finish()]);
                wait(gpu)?;
                secs[k] = t.elapsed().as_secs_f64();
                enc = gpu.device.create_command_encoder(&Default::default());
            }
        }
        if let Some(s) = stamps {
            enc.resolve_query_set(&s.set, 0..6, &s.resolve, 0);
            enc.copy_buffer_to_buffer(&s.resolve, 0, &s.read, 0, 48);
        }
        gpu.queue.submit([enc.finish()]);
        wait(gpu)?;
        if let Some(s) = stamps {
            let ticks: Vec<u64> = map_read(gpu, &s.read, 48)?;
            for k in 0..3 {
                secs[k] = ticks[2 * k + 1].saturating_sub(ticks[2 * k]) as f64 * s.period_ns * 1e-9;
            }
        }
        if stamps.is_some() || separate {
            for (slot, s) in slots.into_iter().zip(secs) {
                *slot += s;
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
        };
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, 0, &b.staging, 0, bytes as u64);
        gpu.queue.submit([enc.finish()]);
        map_read(gpu, &b.staging, bytes)
    }
}

#[derive(Clone, Copy)]
enum Which {
    Radiance,
    Logs,
    Visibility,
}

/// Waits for the queue to finish.
fn wait(gpu: &GpuContext) -> Result<(), GpuError> {
    gpu.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map(|_| ())
        .map_err(|e| GpuError::Readback(format!("waiting for the queue: {e}")))
}

/// Maps the first `bytes` of a `MAP_READ` buffer and copies them out.
fn map_read<T: bytemuck::Pod>(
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
