//! All-frequency relighting on the GPU (dissertation §4.3, Algorithm 4): per lighting, the
//! partial product of every multi-column bicluster, then every row's sum of its
//! biclusters' partial products and residual entries, then the per-vertex 64-D dot product
//! with the material response, as three compute passes over one table
//! (`shaders/allfreq.wgsl`). The lists come from `prt_allfreq::FlatAlgorithm4`; this crate
//! takes them as plain slices ([`AllFreqLists`]), so it does not depend on `prt-allfreq`.
//!
//! The sums run in the lists' order, per row one accumulator, so results equal the CPU's
//! up to float summation order (the CPU sums in four lanes).

use crate::device::{storage_entry, uniform_entry};
use crate::{GpuContext, GpuError};

/// Invocations per workgroup (`@workgroup_size(64)` in `allfreq.wgsl`).
const WORKGROUP: u32 = 64;

/// The shader.
pub const ALLFREQ_WGSL: &str = include_str!("shaders/allfreq.wgsl");

/// Local light directions per vertex (the 8 × 8 bins).
const N_LOCAL: usize = 64;

/// Algorithm 4's lists (`prt_allfreq::FlatAlgorithm4`'s fields).
#[derive(Clone, Copy, Debug)]
pub struct AllFreqLists<'a> {
    /// Vertices `n` (rows `64 n`).
    pub n_vertices: usize,
    /// Key entries at the start of the table (`4 · 6N²`).
    pub n_keys: usize,
    /// Multi-column bicluster `i` sums the keys `cluster_keys[cluster_ptr[i]..cluster_ptr[i+1]]`.
    pub cluster_ptr: &'a [u32],
    /// Keys (below `n_keys`).
    pub cluster_keys: &'a [u32],
    /// Row `r` sums the table entries `row_ids[row_ptr[r]..row_ptr[r+1]]`.
    pub row_ptr: &'a [u32],
    /// Table indices (below `n_keys` + the number of multi-column biclusters).
    pub row_ids: &'a [u32],
}

impl AllFreqLists<'_> {
    /// Offsets increasing from 0 to the list length, every index in range.
    fn validate(&self) -> Result<(), String> {
        let offsets = |name: &str, ptr: &[u32], n: usize, len: usize| {
            if ptr.len() != n + 1
                || ptr[0] != 0
                || ptr[n] as usize != len
                || ptr.windows(2).any(|w| w[0] > w[1])
            {
                return Err(format!(
                    "{name} offsets are not {} increasing values ending at {len}",
                    n + 1
                ));
            }
            Ok(())
        };
        if self.cluster_ptr.is_empty() {
            return Err("bicluster offsets are empty".into());
        }
        let n_partials = self.cluster_ptr.len() - 1;
        offsets(
            "bicluster",
            self.cluster_ptr,
            n_partials,
            self.cluster_keys.len(),
        )?;
        offsets(
            "row",
            self.row_ptr,
            N_LOCAL * self.n_vertices,
            self.row_ids.len(),
        )?;
        if self.cluster_keys.iter().any(|&k| k as usize >= self.n_keys) {
            return Err("a bicluster key is not below n_keys".into());
        }
        if self
            .row_ids
            .iter()
            .any(|&i| i as usize >= self.n_keys + n_partials)
        {
            return Err("a row index is beyond the table".into());
        }
        Ok(())
    }
}

/// Algorithm 4's lists on the GPU and its three passes.
pub struct GpuAllFreq {
    n_vertices: usize,
    n_keys: usize,
    n_partials: usize,
    table: wgpu::Buffer,
    responses: wgpu::Buffer,
    flags: wgpu::Buffer,
    radiance: wgpu::Buffer,
    staging: wgpu::Buffer,
    pipelines: [wgpu::ComputePipeline; 3],
    bind_group: wgpu::BindGroup,
    max_per_dim: u32,
}

impl GpuAllFreq {
    /// Uploads `lists` and compiles the passes.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for inconsistent lists, [`GpuError::Limit`] when a buffer
    /// exceeds the adapter's storage-binding limit, [`GpuError::Shader`] when the adapter
    /// rejects the shader.
    pub fn new(gpu: &GpuContext, lists: &AllFreqLists<'_>) -> Result<Self, GpuError> {
        lists.validate().map_err(GpuError::Invalid)?;
        let n_vertices = lists.n_vertices;
        let n_rows = N_LOCAL * n_vertices;
        let n_partials = lists.cluster_ptr.len() - 1;
        let limit = gpu.max_storage_binding();
        let sizes = [
            ("row indices", 4 * lists.row_ids.len() as u64),
            ("bicluster keys", 4 * lists.cluster_keys.len() as u64),
            ("table", 16 * (lists.n_keys + n_partials) as u64),
            ("rows", 16 * n_rows as u64),
            ("responses", 16 * n_rows.max(N_LOCAL) as u64),
        ];
        for (what, bytes) in sizes {
            if bytes > limit {
                return Err(GpuError::Limit(format!(
                    "the {what} take {bytes} bytes, over the adapter's storage binding of {limit}"
                )));
            }
        }
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("allfreq"),
            entries: &[
                uniform_entry(0),
                uniform_entry(1),
                storage_entry(2, true),
                storage_entry(3, true),
                storage_entry(4, true),
                storage_entry(5, true),
                storage_entry(6, false),
                storage_entry(7, false),
                storage_entry(8, true),
                storage_entry(9, false),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("allfreq"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("allfreq.wgsl"),
            source: wgpu::ShaderSource::Wgsl(ALLFREQ_WGSL.into()),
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
        let pipelines = [pipeline("partials"), pipeline("relight"), pipeline("shade")];
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("allfreq: {e}")));
        }
        use wgpu::util::DeviceExt;
        let init = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                // wgpu refuses empty bindings: one zero word stands for an empty list.
                contents: if contents.is_empty() {
                    &[0; 4]
                } else {
                    contents
                },
                usage,
            })
        };
        let empty = |label: &str, bytes: u64, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16),
                usage,
                mapped_at_creation: false,
            })
        };
        let storage = wgpu::BufferUsages::STORAGE;
        let copy_dst = wgpu::BufferUsages::COPY_DST;
        let counts = [
            lists.n_keys as u32,
            n_partials as u32,
            n_rows as u32,
            n_vertices as u32,
        ];
        let counts = init(
            "allfreq counts",
            bytemuck::cast_slice(&counts),
            wgpu::BufferUsages::UNIFORM,
        );
        let flags = empty("allfreq flags", 16, wgpu::BufferUsages::UNIFORM | copy_dst);
        let cluster_ptr = init(
            "bicluster offsets",
            bytemuck::cast_slice(lists.cluster_ptr),
            storage,
        );
        let cluster_keys = init(
            "bicluster keys",
            bytemuck::cast_slice(lists.cluster_keys),
            storage,
        );
        let row_ptr = init("row offsets", bytemuck::cast_slice(lists.row_ptr), storage);
        let row_ids = init("row indices", bytemuck::cast_slice(lists.row_ids), storage);
        let table = empty(
            "allfreq table",
            16 * (lists.n_keys + n_partials) as u64,
            storage | copy_dst,
        );
        let rows = empty("allfreq rows", 16 * n_rows as u64, storage);
        // At least the 64 shared responses, also for a mesh without vertices.
        let responses = empty(
            "allfreq responses",
            16 * n_rows.max(N_LOCAL) as u64,
            storage | copy_dst,
        );
        let radiance = empty(
            "allfreq radiance",
            16 * n_vertices as u64,
            storage | wgpu::BufferUsages::COPY_SRC,
        );
        let staging = empty(
            "allfreq staging",
            16 * n_vertices as u64,
            wgpu::BufferUsages::MAP_READ | copy_dst,
        );
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("allfreq"),
            layout: &layout,
            entries: &[
                (0, &counts),
                (1, &flags),
                (2, &cluster_ptr),
                (3, &cluster_keys),
                (4, &row_ptr),
                (5, &row_ids),
                (6, &table),
                (7, &rows),
                (8, &responses),
                (9, &radiance),
            ]
            .map(|(binding, b)| wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            }),
        });
        Ok(GpuAllFreq {
            n_vertices,
            n_keys: lists.n_keys,
            n_partials,
            table,
            responses,
            flags,
            radiance,
            staging,
            pipelines,
            bind_group,
            max_per_dim: gpu.limits.max_compute_workgroups_per_dimension.max(1),
        })
    }

    /// Vertices.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Sets the material responses: 64 shared by every vertex, or 64 per vertex
    /// (vertex-major), `[r, g, b, 0]`.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for another count.
    pub fn set_responses(
        &mut self,
        gpu: &GpuContext,
        responses: &[[f32; 4]],
    ) -> Result<(), GpuError> {
        let per_vertex = if responses.len() == N_LOCAL {
            false
        } else if responses.len() == N_LOCAL * self.n_vertices {
            true
        } else {
            return Err(GpuError::Invalid(format!(
                "{} responses: expected {N_LOCAL} shared or {N_LOCAL} per vertex ({})",
                responses.len(),
                N_LOCAL * self.n_vertices
            )));
        };
        gpu.queue
            .write_buffer(&self.responses, 0, bytemuck::cast_slice(responses));
        gpu.queue.write_buffer(
            &self.flags,
            0,
            bytemuck::cast_slice(&[u32::from(per_vertex), 0, 0, 0]),
        );
        Ok(())
    }

    /// Workgroups `(x, y)` covering `n` invocations under the per-dimension limit.
    fn grid(&self, n: usize) -> (u32, u32) {
        let groups = (n as u64).div_ceil(u64::from(WORKGROUP)).max(1);
        let x = groups.min(u64::from(self.max_per_dim));
        (x as u32, groups.div_ceil(x) as u32)
    }

    /// One lighting change: uploads the key entries (`prt_allfreq::FlatAlgorithm4::key_table`),
    /// runs the three passes and reads the exit radiance of every vertex back (with the
    /// responses of the last [`GpuAllFreq::set_responses`]; zero, so zero radiance, before
    /// the first).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for a key table of another length, [`GpuError::Readback`]
    /// when mapping fails.
    pub fn relight_and_shade(
        &mut self,
        gpu: &GpuContext,
        keys: &[[f32; 4]],
    ) -> Result<Vec<[f32; 3]>, GpuError> {
        if keys.len() != self.n_keys {
            return Err(GpuError::Invalid(format!(
                "{} key entries for a table of {}",
                keys.len(),
                self.n_keys
            )));
        }
        if self.n_vertices == 0 {
            return Ok(Vec::new());
        }
        gpu.queue
            .write_buffer(&self.table, 0, bytemuck::cast_slice(keys));
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        for (pipeline, n) in
            self.pipelines
                .iter()
                .zip([self.n_partials, N_LOCAL * self.n_vertices, self.n_vertices])
        {
            // One pass each: a pass boundary orders the table's writes before its reads.
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &self.bind_group, &[]);
            let (x, y) = self.grid(n);
            pass.dispatch_workgroups(x, y, 1);
        }
        let bytes = 16 * self.n_vertices;
        enc.copy_buffer_to_buffer(&self.radiance, 0, &self.staging, 0, bytes as u64);
        gpu.queue.submit([enc.finish()]);
        let v: Vec<[f32; 4]> = crate::shexp::map_read(gpu, &self.staging, bytes)?;
        Ok(v.iter().map(|x| [x[0], x[1], x[2]]).collect())
    }
}
