//! The GPU: instance, adapter, device and queue. Prefers Vulkan (lavapipe on a machine without a GPU)
//! and falls back to GL (EGL, e.g. llvmpipe) when no Vulkan driver exists.

use std::sync::{Arc, Mutex, PoisonError};

use crate::settings::UpscaleFilter;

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

/// An image size the adapter cannot render into, or that its targets would not fit in memory.
#[derive(Debug, thiserror::Error)]
pub enum TargetTooLarge {
    #[error("{width}x{height} is larger than this adapter's largest texture (max_texture_dimension_2d = {limit} on {adapter})")]
    OverLimit {
        width: u32,
        height: u32,
        limit: u32,
        adapter: String,
    },
    #[error("{width}x{height} needs about {need_mib} MiB of render targets and read-back ({TARGET_BYTES_PER_PIXEL} bytes a pixel), over the budget of {budget_mib} MiB (set {TARGET_BUDGET_ENV} to raise it)")]
    OverBudget {
        width: u32,
        height: u32,
        need_mib: u64,
        budget_mib: u64,
    },
}

/// Memory per output pixel: two layers (static and movers) of colour and ambient `Rgba16Float` and
/// `Depth32Float` (2 × 20 B), the AO and blur targets (`Rg16Float` at up to full resolution, 8 B),
/// the `Rgba8` output and overlay (8 B), the read-back buffer and the CPU image (8 B).
pub const TARGET_BYTES_PER_PIXEL: u64 = 64;

/// Render targets are refused above this unless [`TARGET_BUDGET_ENV`] says otherwise: 4 GiB, what a
/// modest GPU (or lavapipe in a modest machine's memory) can hold beside the scene.
pub const DEFAULT_TARGET_BUDGET_MIB: u64 = 4096;

/// Overrides [`DEFAULT_TARGET_BUDGET_MIB`], in MiB.
pub const TARGET_BUDGET_ENV: &str = "HERITAGE_LOD_TARGET_BUDGET_MIB";

/// The render-target budget in MiB: the environment's, else the default.
pub fn target_budget_mib() -> Result<u64, String> {
    match std::env::var(TARGET_BUDGET_ENV) {
        Err(_) => Ok(DEFAULT_TARGET_BUDGET_MIB),
        Ok(text) => text
            .trim()
            .parse::<u64>()
            .ok()
            .filter(|mib| *mib > 0)
            .ok_or_else(|| format!("{TARGET_BUDGET_ENV}={text:?} is not a positive number of MiB")),
    }
}

/// Whether `size` fits the render-target budget (no adapter needed, so it can be asked first).
pub fn check_target_budget(size: (u32, u32)) -> Result<(), String> {
    let budget_mib = target_budget_mib()?;
    let need = u64::from(size.0) * u64::from(size.1) * TARGET_BYTES_PER_PIXEL;
    let need_mib = need.div_ceil(1 << 20);
    if need_mib > budget_mib {
        return Err(TargetTooLarge::OverBudget {
            width: size.0,
            height: size.1,
            need_mib,
            budget_mib,
        }
        .to_string());
    }
    Ok(())
}

/// Waiting for the GPU failed: nothing it drew can be read.
#[derive(Debug, thiserror::Error)]
pub enum WaitError {
    #[error(transparent)]
    Poll(#[from] wgpu::PollError),
    #[error("the GPU device was lost ({0}); nothing drawn on it can be read")]
    DeviceLost(String),
}

/// An open device and what it is.
pub struct Gpu {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// Why the device was lost, once it has been (a driver reset, a GPU unplugged, `destroy`).
    lost: Arc<Mutex<Option<String>>>,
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
        let lost = Arc::new(Mutex::new(None));
        let on_lost = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            log::warn!("GPU device lost ({reason:?}): {message}");
            let why = if message.is_empty() {
                format!("{reason:?}")
            } else {
                format!("{reason:?}: {message}")
            };
            *on_lost.lock().unwrap_or_else(PoisonError::into_inner) = Some(why);
        });
        // Errors are bugs and stay fatal (as wgpu's default handler makes them), except those of a
        // lost device: every call fails until its owner opens a new one.
        let errors_lost = lost.clone();
        device.on_uncaptured_error(Arc::new(move |error: wgpu::Error| {
            if errors_lost
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .is_some()
            {
                log::warn!("on the lost device: {error}");
            } else {
                panic!("wgpu error: {error}");
            }
        }));
        Ok(Some(Self {
            instance,
            adapter,
            device,
            queue,
            lost,
        }))
    }

    /// Why the device was lost, if it has been: nothing drawn on it shows any more, and a new
    /// [`Gpu`] (with everything made on this one) is needed. Polls the device without waiting, since
    /// wgpu reports a loss only from a poll.
    pub fn check_lost(&self) -> Option<String> {
        // A poll error is the loss itself, or a timeout that cannot happen without waiting.
        let _ = self.device.poll(wgpu::PollType::Poll);
        self.lost
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Waits until the GPU has done all submitted work, and fails if the device was lost (its
    /// results, and any buffer mapped for them, would not exist).
    pub fn wait(&self) -> Result<(), WaitError> {
        self.device.poll(wgpu::PollType::wait_indefinitely())?;
        match self.check_lost() {
            Some(why) => Err(WaitError::DeviceLost(why)),
            None => Ok(()),
        }
    }

    /// Waits until the GPU has run `submission` (and the map callbacks it completes), not the work
    /// submitted after it; fails as [`Gpu::wait`] does.
    pub fn wait_for(&self, submission: wgpu::SubmissionIndex) -> Result<(), WaitError> {
        self.device.poll(wgpu::PollType::Wait {
            submission_index: Some(submission),
            timeout: None,
        })?;
        match self.check_lost() {
            Some(why) => Err(WaitError::DeviceLost(why)),
            None => Ok(()),
        }
    }

    /// Whether the device can draw triangles as lines (the wireframe view).
    pub fn supports_wireframe(&self) -> bool {
        self.device
            .features()
            .contains(wgpu::Features::POLYGON_MODE_LINE)
    }

    /// Whether the device can copy a depth texture to another (`copy_texture_to_texture`): not on
    /// wgpu's GL backend, which copies through a framebuffer and cannot attach depth as colour.
    pub fn copies_depth_textures(&self) -> bool {
        self.adapter.get_info().backend != wgpu::Backend::Gl
    }

    /// Whether a point rebuilt from the depth buffer is as precise as the projection (the
    /// terrain's deferred shading relies on it): not on wgpu's GL backend, which maps clip z to
    /// GL's −1..1 as `2z − w`, so with reversed-Z a far point's depth keeps only w's rounding
    /// (30 m of error at 30 km).
    pub fn depth_is_precise(&self) -> bool {
        self.adapter.get_info().backend != wgpu::Backend::Gl
    }

    /// Cells per terrain patch side for this adapter, where the user leaves it to us. A CPU
    /// rasteriser (lavapipe, llvmpipe, SwiftShader) pays for every triangle it sets up, so small
    /// patches, which let the selection stop refining exactly where the error allows, are cheaper
    /// there (the terrain scene at τ = 1 px: 467 k triangles with 32-cell patches, 203 k with 8, its
    /// frame about −15 %; see the README's "Texel loads, gathers and patch size"). A GPU sets
    /// triangles up for next to nothing and pays per instance, so there 32 keeps the node count and
    /// the CPU's selection small.
    pub fn terrain_patch_cells(&self) -> u32 {
        if self.is_cpu_rasteriser() {
            crate::terrain::pyramid::CPU_RASTERISER_PATCH_CELLS
        } else {
            crate::terrain::pyramid::DEFAULT_PATCH_CELLS
        }
    }

    /// A CPU rasteriser (lavapipe, llvmpipe, SwiftShader): it pays for every triangle set up and
    /// every texel fetched, where a GPU pays next to nothing for either.
    pub fn is_cpu_rasteriser(&self) -> bool {
        self.adapter.get_info().device_type == wgpu::DeviceType::Cpu
    }

    /// The upscale filter for this adapter, where the user leaves it to us: bilinear on a CPU
    /// rasteriser, where Catmull-Rom's five taps cost about twice one bilinear tap for a picture
    /// little closer to full resolution (README, "Frame budget": the times and FLIP measured),
    /// Catmull-Rom on a GPU, where either costs next to nothing.
    pub fn upscale_filter(&self, asked: UpscaleFilter) -> UpscaleFilter {
        match asked {
            UpscaleFilter::Auto if self.is_cpu_rasteriser() => UpscaleFilter::Bilinear,
            UpscaleFilter::Auto => UpscaleFilter::CatmullRom,
            other => other,
        }
    }

    /// The format the overlay draws in over a target of sRGB `format` (`surface`: a window's): its
    /// linear twin where the device can view a texture in another format (egui blends in gamma
    /// space, as it prefers), else `format` itself (GL without view formats; egui then decodes its
    /// colours and blends in linear space, a slightly different edge on translucent panels).
    pub fn overlay_format(
        &self,
        format: wgpu::TextureFormat,
        surface: bool,
    ) -> wgpu::TextureFormat {
        let flag = if surface {
            wgpu::DownlevelFlags::SURFACE_VIEW_FORMATS
        } else {
            wgpu::DownlevelFlags::VIEW_FORMATS
        };
        if self
            .adapter
            .get_downlevel_capabilities()
            .flags
            .contains(flag)
        {
            format.remove_srgb_suffix()
        } else {
            format
        }
    }

    /// The view formats a texture of `format` needs for the overlay's view of it: its linear twin,
    /// or none where the overlay draws in `format` itself (see [`Gpu::overlay_format`]).
    pub fn overlay_view_formats(
        &self,
        format: wgpu::TextureFormat,
        surface: bool,
    ) -> Vec<wgpu::TextureFormat> {
        let overlay = self.overlay_format(format, surface);
        if overlay == format {
            Vec::new()
        } else {
            vec![overlay]
        }
    }

    /// Refuses a render-target size over the device's 2D texture limit (rather than a wgpu
    /// validation panic when the first texture of that size is made).
    pub fn check_target_size(&self, size: (u32, u32)) -> Result<(), TargetTooLarge> {
        let limit = self.device.limits().max_texture_dimension_2d;
        if size.0 > limit || size.1 > limit {
            return Err(TargetTooLarge::OverLimit {
                width: size.0,
                height: size.1,
                limit,
                adapter: self.describe(),
            });
        }
        Ok(())
    }

    /// What this adapter lacks that the renderer would use, each with what it turns off, probed
    /// once from the device; empty on a full adapter. Printed at start (`adapter_lines`) and shown
    /// in the overlay.
    pub fn limitations(&self) -> Vec<String> {
        let features = self.device.features();
        let flags = self.adapter.get_downlevel_capabilities().flags;
        let mut lacks = Vec::new();
        if !features.contains(wgpu::Features::TIMESTAMP_QUERY) {
            lacks.push("timestamp queries (no GPU time per pass)".to_string());
        }
        if !features.contains(wgpu::Features::POLYGON_MODE_LINE) {
            lacks.push("line polygon mode (no wireframe view)".to_string());
        }
        if !flags.contains(wgpu::DownlevelFlags::VIEW_FORMATS) {
            lacks.push(
                "texture view formats (the overlay blends in linear light, its edges a shade lighter)"
                    .to_string(),
            );
        }
        lacks
    }

    /// "adapter: …" and, where it lacks something, a second line saying what, for the start of a
    /// command's output.
    pub fn adapter_lines(&self) -> String {
        let lacks = self.limitations();
        let mut lines = format!(
            "adapter: {} (textures up to {} px)",
            self.describe(),
            self.device.limits().max_texture_dimension_2d
        );
        if !lacks.is_empty() {
            lines.push_str(&format!("\nadapter lacks: {}", lacks.join("; ")));
        }
        lines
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
