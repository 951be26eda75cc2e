//! Headless device creation: one adapter, one device and queue, with the adapter's
//! description, limits and features kept for the pipelines (chunk sizes, timestamps).

use crate::GpuError;

/// Environment variable that turns a missing adapter into a test failure instead of a
/// visible skip (`scripts/test.sh` sets it when `CI` is set).
pub const REQUIRE_GPU_ENV: &str = "PRT_REQUIRE_GPU";

/// A wgpu device and queue with what the adapter reported. `Device` and `Queue` are
/// cheap handles (clones share the device), so a viewer can build a context from the
/// device its window library made ([`GpuContext::from_device`]).
#[derive(Clone, Debug)]
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Name, vendor, backend and device type of the adapter.
    pub info: wgpu::AdapterInfo,
    /// The device's limits (the adapter's, as requested).
    pub limits: wgpu::Limits,
    /// The features enabled on the device (`TIMESTAMP_QUERY` when the adapter has it).
    pub features: wgpu::Features,
}

impl GpuContext {
    /// A headless device on the first adapter wgpu finds (any backend: Vulkan, Metal,
    /// DX12, GL; `WGPU_BACKEND` narrows the search), with the adapter's own limits and
    /// `TIMESTAMP_QUERY` if it has it. No window, no surface.
    ///
    /// # Errors
    /// [`GpuError::NoAdapter`] when no adapter exists (a machine without a GPU and without
    /// Mesa's lavapipe: `apt-get install mesa-vulkan-drivers libvulkan1`),
    /// [`GpuError::Device`] when the adapter refuses the device.
    pub fn new_headless() -> Result<Self, GpuError> {
        pollster::block_on(Self::new_headless_async())
    }

    /// The async form of [`new_headless`](Self::new_headless).
    pub async fn new_headless_async() -> Result<Self, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = desc.backends.with_env();
        let instance = wgpu::Instance::new(desc);
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let wanted = wgpu::Features::TIMESTAMP_QUERY;
        let features = adapter.features() & wanted;
        let limits = adapter.limits();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("prt-gpu"),
                required_features: features,
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::Device(format!("{} ({:?}): {e}", info.name, info.backend)))?;
        Ok(Self::from_device(info, device, queue))
    }

    /// Wraps a device made elsewhere (by a window library, for instance); limits and
    /// features are read back from the device.
    pub fn from_device(info: wgpu::AdapterInfo, device: wgpu::Device, queue: wgpu::Queue) -> Self {
        let limits = device.limits();
        let features = device.features();
        GpuContext {
            device,
            queue,
            info,
            limits,
            features,
        }
    }

    /// Whether the adapter is a CPU (software) implementation such as lavapipe: its
    /// timings are software numbers.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Whether per-pass GPU timestamps are available.
    pub fn has_timestamps(&self) -> bool {
        self.features.contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// The largest storage buffer binding in bytes (lavapipe: 128 MiB), also bounded by the
    /// largest buffer: every storage buffer a pipeline binds is chunked under it.
    pub fn max_storage_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    /// One line for reports: `llvmpipe (LLVM 15.0.6, 256 bits), Vulkan, Cpu (software)`.
    pub fn describe(&self) -> String {
        format!(
            "{}, {:?}, {:?}{}, driver {} {}",
            self.info.name,
            self.info.backend,
            self.info.device_type,
            if self.is_software() {
                " (software: timings are CPU numbers)"
            } else {
                ""
            },
            self.info.driver,
            self.info.driver_info
        )
    }
}

/// For tests: a device, or `None` after printing a visible `skipped: no GPU adapter ...`
/// line. With [`REQUIRE_GPU_ENV`] set to `1` a missing adapter panics instead, so CI
/// cannot pass silently without running the GPU tests.
///
/// # Panics
/// When no adapter exists and `PRT_REQUIRE_GPU=1`.
pub fn context_or_skip(test: &str) -> Option<GpuContext> {
    match GpuContext::new_headless() {
        Ok(ctx) => Some(ctx),
        Err(e) => {
            if std::env::var(REQUIRE_GPU_ENV).is_ok_and(|v| v == "1") {
                panic!("{test}: {REQUIRE_GPU_ENV}=1 but no GPU device: {e}");
            }
            eprintln!(
                "skipped: no GPU adapter for {test} ({e}); install mesa-vulkan-drivers libvulkan1 for lavapipe"
            );
            None
        }
    }
}

/// A compute-stage buffer binding of a bind group layout (no dynamic offset, any size):
/// the one shape every compute pass of this crate binds.
pub(crate) fn buffer_entry(
    binding: u32,
    ty: wgpu::BufferBindingType,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A compute-stage storage buffer binding, read-only or read-write.
pub(crate) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    buffer_entry(binding, wgpu::BufferBindingType::Storage { read_only })
}

/// A compute-stage uniform buffer binding.
pub(crate) fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    buffer_entry(binding, wgpu::BufferBindingType::Uniform)
}
