//! Classic PRT relighting on the GPU, the second pipeline of this crate (Sloan, Kautz and
//! Snyder, "Precomputed radiance transfer for real-time rendering in dynamic,
//! low-frequency lighting environments", SIGGRAPH 2002; dissertation eq. 2.6): exit
//! radiance `T_p · L` per vertex from the transfer vectors of a `prt_transfer` bake
//! (unshadowed, shadowed or interreflected), for any SH light and rotation.
//!
//! [`GpuTransfer::new`] uploads a bake's vectors once, in chunks under the adapter's
//! storage-binding limit; [`GpuTransfer::relight`] uploads the light (3 × n² floats) and
//! runs one compute pass per chunk. The light's rotation runs on the host
//! (`prt_transfer::rotate_light`, Ivanic–Ruedenberg: about `Σ (2l+1)²` multiplies per
//! channel, nothing to parallelise), the per-vertex dot products on the GPU.
//! [`GpuTransfer::radiance_buffers`] exposes the results for a render pipeline.

use glam::Mat3;
use prt_sh::{ShLight, n_coeffs};
use prt_transfer::TransferBake;

use crate::device::{storage_entry, uniform_entry};
use crate::layout::TransferParams;
use crate::{GpuContext, GpuError};

/// Invocations per workgroup (`@workgroup_size(64)` in `transfer.wgsl`).
const WORKGROUP: u32 = 64;

/// The relighting shader.
pub const TRANSFER_WGSL: &str = include_str!("shaders/transfer.wgsl");

struct Chunk {
    n: usize,
    radiance: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// A transfer bake on the GPU and its relighting pipeline.
pub struct GpuTransfer {
    n_bands: usize,
    n_vertices: usize,
    light: wgpu::Buffer,
    pipeline: wgpu::ComputePipeline,
    chunks: Vec<Chunk>,
    staging: wgpu::Buffer,
}

impl GpuTransfer {
    /// Uploads `bake`'s transfer vectors (1 to 8 bands) and compiles the pass.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for a band count outside 1..=8 or vectors that are not
    /// `n²` per vertex, [`GpuError::Shader`] when the adapter rejects the shader.
    pub fn new(gpu: &GpuContext, bake: &TransferBake) -> Result<Self, GpuError> {
        let n_bands = bake.n_bands;
        if !(1..=prt_sh::MAX_BANDS).contains(&n_bands) {
            return Err(GpuError::Invalid(format!(
                "classic PRT on the GPU needs 1 to {} bands, got {n_bands}",
                prt_sh::MAX_BANDS
            )));
        }
        let nc = n_coeffs(n_bands);
        if !bake.vectors.len().is_multiple_of(nc) {
            return Err(GpuError::Invalid(format!(
                "{} transfer coefficients is not a multiple of {nc}",
                bake.vectors.len()
            )));
        }
        let n_vertices = bake.vectors.len() / nc;
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("transfer"),
            entries: &[
                uniform_entry(0),
                storage_entry(1, true),
                storage_entry(2, true),
                storage_entry(3, false),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("transfer"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("transfer.wgsl"),
            source: wgpu::ShaderSource::Wgsl(TRANSFER_WGSL.into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("relight"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("relight"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("transfer: {e}")));
        }
        let light = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("transfer light"),
            size: (3 * nc * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // Vertices per chunk: the vectors under the binding limit, the dispatch under the
        // workgroup-count limit, whole workgroups.
        let by_binding = (gpu.max_storage_binding() / (4 * nc as u64)) as usize;
        let by_dispatch =
            gpu.limits.max_compute_workgroups_per_dimension as usize * WORKGROUP as usize;
        let per_chunk =
            (by_binding.min(by_dispatch) / WORKGROUP as usize).max(1) * WORKGROUP as usize;
        use wgpu::util::DeviceExt;
        let mut chunks = Vec::new();
        let mut start = 0;
        while start < n_vertices {
            let n = (n_vertices - start).min(per_chunk);
            let vectors = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("transfer vectors"),
                contents: bytemuck::cast_slice(&bake.vectors[start * nc..(start + n) * nc]),
                usage: wgpu::BufferUsages::STORAGE,
            });
            let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("transfer params"),
                contents: bytemuck::bytes_of(&TransferParams {
                    n_vertices: n as u32,
                    n_coeffs: nc as u32,
                    ..Default::default()
                }),
                usage: wgpu::BufferUsages::UNIFORM,
            });
            let radiance = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("transfer radiance"),
                size: (n * 16) as u64,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::VERTEX,
                mapped_at_creation: false,
            });
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("transfer"),
                layout: &layout,
                entries: &[(0, &params), (1, &vectors), (2, &light), (3, &radiance)].map(
                    |(binding, b)| wgpu::BindGroupEntry {
                        binding,
                        resource: b.as_entire_binding(),
                    },
                ),
            });
            chunks.push(Chunk {
                n,
                radiance,
                bind_group,
            });
            start += n;
        }
        let staging = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("transfer staging"),
            size: (per_chunk.min(n_vertices.max(1)) * 16) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(GpuTransfer {
            n_bands,
            n_vertices,
            light,
            pipeline,
            chunks,
            staging,
        })
    }

    /// Band count of the bake.
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Vertices of the bake.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Runs the relighting pass for `light` (at least the bake's bands; extra bands are
    /// ignored) times `scale` (1: `prt_transfer::relight`, irradiance / π; the bake's
    /// albedo: `prt_transfer::shade_vertices`), leaving the result on the GPU.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when the light has fewer bands than the bake.
    pub fn dispatch(
        &mut self,
        gpu: &GpuContext,
        light: &ShLight,
        scale: f32,
    ) -> Result<(), GpuError> {
        let nc = n_coeffs(self.n_bands);
        if light.n_coeffs() < nc {
            return Err(GpuError::Invalid(format!(
                "the light has {} bands, the transfer bake {}",
                light.n_bands(),
                self.n_bands
            )));
        }
        // Scaled once, as the CPU scales the light's channels before its dot products.
        let data: Vec<f32> = (0..3)
            .flat_map(|c| light.channel(c)[..nc].iter().map(move |l| l * scale))
            .collect();
        gpu.queue
            .write_buffer(&self.light, 0, bytemuck::cast_slice(&data));
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipeline);
            for c in &self.chunks {
                pass.set_bind_group(0, &c.bind_group, &[]);
                pass.dispatch_workgroups((c.n as u32).div_ceil(WORKGROUP), 1, 1);
            }
        }
        gpu.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Exit radiance `scale · T_p · L` per vertex, read back (see [`dispatch`](Self::dispatch)).
    ///
    /// # Errors
    /// As [`dispatch`](Self::dispatch); [`GpuError::Readback`] when mapping fails.
    pub fn relight(
        &mut self,
        gpu: &GpuContext,
        light: &ShLight,
        scale: f32,
    ) -> Result<Vec<[f32; 3]>, GpuError> {
        self.dispatch(gpu, light, scale)?;
        let mut out = Vec::with_capacity(self.n_vertices);
        for c in &self.chunks {
            let mut enc = gpu.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&c.radiance, 0, &self.staging, 0, (c.n * 16) as u64);
            gpu.queue.submit([enc.finish()]);
            let v: Vec<[f32; 4]> = crate::shexp::map_read(gpu, &self.staging, c.n * 16)?;
            out.extend(v.iter().map(|x| [x[0], x[1], x[2]]));
        }
        Ok(out)
    }

    /// [`relight`](Self::relight) under the light rotated by `rotation` (the environment
    /// `L'(ω) = L(Rᵀω)`, `prt_transfer::rotate_light`, on the host).
    ///
    /// # Errors
    /// As [`relight`](Self::relight).
    pub fn relight_rotated(
        &mut self,
        gpu: &GpuContext,
        light: &ShLight,
        rotation: Mat3,
        scale: f32,
    ) -> Result<Vec<[f32; 3]>, GpuError> {
        if light.n_bands() < self.n_bands {
            return Err(GpuError::Invalid(format!(
                "the light has {} bands, the transfer bake {}",
                light.n_bands(),
                self.n_bands
            )));
        }
        let rotated = prt_transfer::rotate_light(&light.truncated(self.n_bands), rotation);
        self.relight(gpu, &rotated, scale)
    }

    /// The radiance buffers (`vec4<f32>` per vertex, `w` unused) with their vertex counts,
    /// in vertex order: what a render pipeline binds after [`dispatch`](Self::dispatch).
    pub fn radiance_buffers(&self) -> impl Iterator<Item = (&wgpu::Buffer, usize)> {
        self.chunks.iter().map(|c| (&c.radiance, c.n))
    }
}
