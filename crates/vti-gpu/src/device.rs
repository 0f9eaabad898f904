//! Acquiring a GPU, kept apart from using it.

use std::sync::Arc;

/// Why no GPU backend could be made.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter (no Vulkan driver, or none that works).
    #[error("no wgpu adapter: {0}")]
    NoAdapter(String),
    /// The adapter refused a device.
    #[error("the adapter {adapter} refused a device: {reason}")]
    Device { adapter: String, reason: String },
    /// The terrain does not fit the device's limits.
    #[error("terrain too large for the GPU: {0}")]
    TooLarge(String),
    /// A buffer could not be read back.
    #[error("GPU read-back failed: {0}")]
    Readback(String),
}

/// A device and queue with what is known about the adapter.
#[derive(Debug)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

impl GpuContext {
    /// The high-performance adapter (so lavapipe does not win over a real GPU), with the
    /// adapter's own storage-buffer limits. Logs which adapter it took.
    pub fn new() -> Result<Arc<GpuContext>, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let supported = adapter.limits();
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: supported.max_storage_buffer_binding_size,
            max_buffer_size: supported.max_buffer_size,
            max_compute_workgroups_per_dimension: supported.max_compute_workgroups_per_dimension,
            ..wgpu::Limits::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("vti"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device { adapter: info.name.clone(), reason: e.to_string() })?;
        tracing::info!(adapter = %info.name, backend = ?info.backend, kind = ?info.device_type, driver = %info.driver, "GPU adapter");
        Ok(Arc::new(GpuContext { device, queue, info, limits }))
    }

    /// True for software rasterisers (lavapipe/llvmpipe): their timings are CPU emulation.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
            || self.info.name.contains("llvmpipe")
            || self.info.name.contains("lavapipe")
    }

    /// "NVIDIA H100 …" or "llvmpipe … (CPU emulation)".
    pub fn describe(&self) -> String {
        if self.is_software() {
            format!("{} (CPU emulation)", self.info.name)
        } else {
            self.info.name.clone()
        }
    }
}
