//! The GPU: instance, adapter, device and queue. Prefers Vulkan (lavapipe on a machine without a GPU)
//! and falls back to GL (EGL, e.g. llvmpipe) when no Vulkan driver exists.

use std::sync::Arc;

/// No adapter could be opened.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found (tried {tried}). On Debian/Ubuntu install a CPU Vulkan driver: `apt-get install -y mesa-vulkan-drivers` (lavapipe)")]
    NoAdapter { tried: String },
    #[error("the adapter {adapter} refused a device: {source}")]
    Device {
        adapter: String,
        source: wgpu::RequestDeviceError,
    },
    #[error("cannot create a window surface: {0}")]
    Surface(#[from] wgpu::CreateSurfaceError),
}

/// An open device and what it is.
pub struct Gpu {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
}

/// Backends to try, in order: `WGPU_BACKEND` if set, else Vulkan then GL.
fn backend_order() -> Vec<wgpu::Backends> {
    match wgpu::Backends::from_env() {
        Some(b) => vec![b],
        None => vec![wgpu::Backends::VULKAN, wgpu::Backends::GL],
    }
}

fn new_instance(
    backends: wgpu::Backends,
    display: Option<Box<dyn wgpu::wgt::WgpuHasDisplayHandle>>,
) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    desc.flags = wgpu::InstanceFlags::from_build_config().with_env();
    desc.display = display;
    wgpu::Instance::new(desc)
}

impl Gpu {
    /// Opens a device for offscreen rendering.
    pub fn headless() -> Result<Self, GpuError> {
        Self::headless_with_limits(|_| {})
    }

    /// Opens an offscreen device with the adapter's limits narrowed by `narrow` (a smaller adapter,
    /// for testing what happens at a limit; wgpu enforces the narrowed limits).
    pub fn headless_with_limits(narrow: impl Fn(&mut wgpu::Limits)) -> Result<Self, GpuError> {
        let mut tried = Vec::new();
        for backends in backend_order() {
            tried.push(format!("{backends:?}"));
            let instance = new_instance(backends, None);
            if let Some(gpu) = Self::open(instance, None, &narrow)? {
                return Ok(gpu);
            }
        }
        Err(GpuError::NoAdapter {
            tried: tried.join(", "),
        })
    }

    /// Opens a device that can present to `window`.
    pub fn for_window<D>(
        window: Arc<winit::window::Window>,
        display: D,
    ) -> Result<(Self, wgpu::Surface<'static>), GpuError>
    where
        D: wgpu::wgt::WgpuHasDisplayHandle + Clone,
    {
        let mut tried = Vec::new();
        for backends in backend_order() {
            tried.push(format!("{backends:?}"));
            let instance = new_instance(backends, Some(Box::new(display.clone())));
            let Ok(surface) = instance.create_surface(window.clone()) else {
                continue;
            };
            if let Some(gpu) = Self::open(instance, Some(&surface), &|_| {})? {
                return Ok((gpu, surface));
            }
        }
        Err(GpuError::NoAdapter {
            tried: tried.join(", "),
        })
    }

    fn open(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
        narrow: &dyn Fn(&mut wgpu::Limits),
    ) -> Result<Option<Self>, GpuError> {
        let request = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: surface,
            apply_limit_buckets: false,
        };
        let Ok(adapter) = pollster::block_on(instance.request_adapter(&request)) else {
            return Ok(None);
        };
        // Ask for everything the adapter has: large heightmaps need large textures.
        let mut limits = adapter.limits();
        narrow(&mut limits);
        let desc = wgpu::DeviceDescriptor {
            label: Some("heritage-lod device"),
            required_features: adapter.features()
                & (wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::POLYGON_MODE_LINE),
            required_limits: limits,
            ..Default::default()
        };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&desc)).map_err(|source| {
                GpuError::Device {
                    adapter: adapter.get_info().name,
                    source,
                }
            })?;
        Ok(Some(Self {
            instance,
            adapter,
            device,
            queue,
        }))
    }

    /// Whether the device can draw triangles as lines (the wireframe view).
    pub fn supports_wireframe(&self) -> bool {
        self.device
            .features()
            .contains(wgpu::Features::POLYGON_MODE_LINE)
    }

    /// "name (backend, driver)", for logs, overlays and reports.
    pub fn describe(&self) -> String {
        let info = self.adapter.get_info();
        format!(
            "{} ({:?}, {} {})",
            info.name, info.backend, info.driver, info.driver_info
        )
    }
}
