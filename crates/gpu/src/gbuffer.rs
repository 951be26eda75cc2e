//! Per-pixel SHEXP: receivers are the pixels of a G-buffer. [`GBuffer::render`] rasterises
//! a mesh into world positions and unit normals (two `Rgba32Float` targets, alpha 1 where
//! covered, with depth); [`crate::GpuShexp::shade_gbuffer`] then gathers the pixels into
//! its receiver buffer on the GPU (`gather` pass, no upload) and runs the SHEXP passes
//! over them, chunk by chunk. Background pixels become receivers that every sphere misses.

use glam::{Mat4, Vec3};

use crate::device::{storage_entry, uniform_entry};
use crate::layout::GBufferParams;
use crate::{GpuContext, GpuError};

/// The G-buffer targets' format.
pub const GBUFFER_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

/// Largest G-buffer edge in pixels (8192: a 4K frame and more).
pub const MAX_EDGE: u32 = 8192;

/// A right-handed view from `eye` towards `center` (+Y up) times a perspective projection
/// with wgpu's depth range 0..1 (near 0.1, far 50): the `view_proj` of [`GBuffer::render`]
/// for tests and benchmarks that place a camera by hand.
pub fn look_at_perspective(eye: Vec3, center: Vec3, vfov_deg: f32, aspect: f32) -> Mat4 {
    let f = (center - eye).normalize();
    let s = f.cross(Vec3::Y).normalize();
    let u = s.cross(f);
    let view = Mat4::from_cols(
        glam::Vec4::new(s.x, u.x, -f.x, 0.0),
        glam::Vec4::new(s.y, u.y, -f.y, 0.0),
        glam::Vec4::new(s.z, u.z, -f.z, 0.0),
        glam::Vec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    );
    let (near, far) = (0.1f32, 50.0f32);
    let h = 1.0 / (0.5 * vfov_deg.to_radians()).tan();
    let r = far / (near - far);
    let proj = Mat4::from_cols(
        glam::Vec4::new(h / aspect, 0.0, 0.0, 0.0),
        glam::Vec4::new(0.0, h, 0.0, 0.0),
        glam::Vec4::new(0.0, 0.0, r, -1.0),
        glam::Vec4::new(0.0, 0.0, r * near, 0.0),
    );
    proj * view
}

/// One G-buffer target read back: RGBA per pixel, row-major from the top.
pub type PixelTarget = Vec<[f32; 4]>;

/// A mesh ready for [`GBuffer::render`].
pub struct GBufferMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    n_indices: u32,
}

impl GBufferMesh {
    /// Uploads positions, normals and triangles.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when the lengths differ, an index is out of range or the mesh
    /// is empty.
    pub fn new(
        gpu: &GpuContext,
        positions: &[Vec3],
        normals: &[Vec3],
        triangles: &[[u32; 3]],
    ) -> Result<Self, GpuError> {
        if positions.len() != normals.len() || triangles.is_empty() {
            return Err(GpuError::Invalid(format!(
                "a G-buffer mesh needs one normal per position and triangles ({} positions, {} normals, {} triangles)",
                positions.len(),
                normals.len(),
                triangles.len()
            )));
        }
        if triangles
            .iter()
            .flatten()
            .any(|&i| i as usize >= positions.len())
        {
            return Err(GpuError::Invalid("a triangle index is out of range".into()));
        }
        let verts: Vec<[f32; 6]> = positions
            .iter()
            .zip(normals)
            .map(|(p, n)| [p.x, p.y, p.z, n.x, n.y, n.z])
            .collect();
        use wgpu::util::DeviceExt;
        let vertices = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("gbuffer vertices"),
                contents: bytemuck::cast_slice(&verts),
                usage: wgpu::BufferUsages::VERTEX,
            });
        let indices = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("gbuffer indices"),
                contents: bytemuck::cast_slice(triangles),
                usage: wgpu::BufferUsages::INDEX,
            });
        Ok(GBufferMesh {
            vertices,
            indices,
            n_indices: (triangles.len() * 3) as u32,
        })
    }
}

/// World positions and normals per pixel, and the pass that turns them into receivers.
pub struct GBuffer {
    width: u32,
    height: u32,
    position: wgpu::Texture,
    normal: wgpu::Texture,
    position_view: wgpu::TextureView,
    normal_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    params: wgpu::Buffer,
    view_proj: Mat4,
    render: wgpu::RenderPipeline,
    render_bind_group: wgpu::BindGroup,
    pub(crate) gather: wgpu::ComputePipeline,
    pub(crate) gather_layout: wgpu::BindGroupLayout,
}

impl GBuffer {
    /// Targets of `width × height` pixels (1 to [`MAX_EDGE`] each) and the pipelines.
    ///
    /// # Errors
    /// [`GpuError::Limit`] past [`MAX_EDGE`] or the adapter's texture limit,
    /// [`GpuError::Shader`] when the adapter rejects the pipelines.
    pub fn new(gpu: &GpuContext, width: u32, height: u32) -> Result<Self, GpuError> {
        let max = MAX_EDGE.min(gpu.limits.max_texture_dimension_2d);
        if width == 0 || height == 0 || width > max || height > max {
            return Err(GpuError::Limit(format!(
                "a G-buffer of {width}×{height} pixels: each edge must be 1 to {max}"
            )));
        }
        let device = &gpu.device;
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let target = |label| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: GBUFFER_FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let position = target("gbuffer position");
        let normal = target("gbuffer normal");
        let depth = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("gbuffer depth"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Depth32Float,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("gbuffer params"),
            size: std::mem::size_of::<GBufferParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let uniform = wgpu::BindGroupLayoutEntry {
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::COMPUTE,
            ..uniform_entry(0)
        };
        let render_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gbuffer render"),
            entries: &[uniform],
        });
        let texture = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        };
        let gather_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gbuffer gather"),
            entries: &[uniform, texture(1), texture(2), storage_entry(3, false)],
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("gbuffer.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::wgsl::gbuffer_source().into()),
        });
        let render_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gbuffer render"),
            bind_group_layouts: &[Some(&render_layout)],
            immediate_size: 0,
        });
        let targets = [Some(GBUFFER_FORMAT.into()), Some(GBUFFER_FORMAT.into())];
        let render = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("gbuffer"),
            layout: Some(&render_pl),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_gbuffer"),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: 24,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
                })],
                compilation_options: Default::default(),
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_gbuffer"),
                targets: &targets,
                compilation_options: Default::default(),
            }),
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
            multiview_mask: None,
            cache: None,
        });
        let gather_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gbuffer gather"),
            bind_group_layouts: &[Some(&gather_layout)],
            immediate_size: 0,
        });
        let gather = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("gather"),
            layout: Some(&gather_pl),
            module: &module,
            entry_point: Some("gather"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("gbuffer: {e}")));
        }
        let render_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gbuffer render"),
            layout: &render_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: params.as_entire_binding(),
            }],
        });
        Ok(GBuffer {
            width,
            height,
            position_view: position.create_view(&Default::default()),
            normal_view: normal.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            position,
            normal,
            params,
            view_proj: Mat4::IDENTITY,
            render,
            render_bind_group,
            gather,
            gather_layout,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Pixels (receivers of a per-pixel frame), row-major from the top row.
    pub fn n_pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Rasterises `mesh` with `view_proj` (world to clip space, wgpu's depth range 0..1)
    /// into the targets, clearing them first (alpha 0: no surface).
    pub fn render(&mut self, gpu: &GpuContext, mesh: &GBufferMesh, view_proj: Mat4) {
        self.view_proj = view_proj;
        self.write_params(gpu, 0, 0);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let clear = |view| {
                Some(wgpu::RenderPassColorAttachment {
                    view,
                    resolve_target: None,
                    depth_slice: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })
            };
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("gbuffer"),
                color_attachments: &[clear(&self.position_view), clear(&self.normal_view)],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth_view,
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
            pass.set_pipeline(&self.render);
            pass.set_bind_group(0, &self.render_bind_group, &[]);
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..mesh.n_indices, 0, 0..1);
        }
        gpu.queue.submit([enc.finish()]);
    }

    /// Writes the uniform block for gathering pixels `first..first + count`.
    pub(crate) fn write_params(&self, gpu: &GpuContext, first: u32, count: u32) {
        gpu.queue.write_buffer(
            &self.params,
            0,
            bytemuck::bytes_of(&GBufferParams {
                view_proj: self.view_proj.to_cols_array_2d(),
                width: self.width,
                first,
                count,
                _pad0: 0,
            }),
        );
    }

    /// The bind group of the gather pass writing into `receivers`.
    pub(crate) fn gather_bind_group(
        &self,
        gpu: &GpuContext,
        receivers: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gbuffer gather"),
            layout: &self.gather_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&self.position_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&self.normal_view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: receivers.as_entire_binding(),
                },
            ],
        })
    }

    /// Reads the targets back (tests, CPU baselines): per pixel, row-major from the top,
    /// world position (alpha 1 where covered) and normal.
    ///
    /// # Errors
    /// [`GpuError::Readback`] when mapping fails.
    pub fn read_pixels(&self, gpu: &GpuContext) -> Result<(PixelTarget, PixelTarget), GpuError> {
        Ok((
            self.read_target(gpu, &self.position)?,
            self.read_target(gpu, &self.normal)?,
        ))
    }

    fn read_target(
        &self,
        gpu: &GpuContext,
        texture: &wgpu::Texture,
    ) -> Result<Vec<[f32; 4]>, GpuError> {
        let row = self.width as usize * 16;
        let padded = row.div_ceil(256) * 256;
        let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("gbuffer read"),
            size: (padded * self.height as usize) as u64,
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
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: 1,
            },
        );
        gpu.queue.submit([enc.finish()]);
        let bytes: Vec<u8> = crate::shexp::map_read(gpu, &buffer, padded * self.height as usize)?;
        Ok(bytes
            .chunks(padded)
            .flat_map(|r| bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&r[..row]))
            .collect())
    }
}
