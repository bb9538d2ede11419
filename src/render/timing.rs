//! GPU time per pass from timestamp queries, where the adapter has them (`TIMESTAMP_QUERY`). Each pass
//! that runs writes a timestamp at its start and end; after the frame's submission has finished,
//! [`GpuTimer::read`] turns them into milliseconds. Without the feature, passes report no time and
//! [`PassTimes::source`] says so (the frame's submit-to-idle wall time is then the only GPU figure).

use super::gpu::{Gpu, WaitError};

/// The passes of a frame, in recording order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pass {
    /// Trees and buildings depth-only from the sun into the object shadow map's cascades.
    Shadow,
    /// Terrain, trees and buildings into the static layer (colour, ambient, Ds).
    Static,
    /// Movers over the copy of the static layer (their depth test resolves min(Ds, Dd)).
    Movers,
    Ao,
    AoBlur,
    /// colour + ambient · V into the target.
    Composite,
    Overlay,
}

impl Pass {
    pub const ALL: [Pass; 7] = [
        Pass::Shadow,
        Pass::Static,
        Pass::Movers,
        Pass::Ao,
        Pass::AoBlur,
        Pass::Composite,
        Pass::Overlay,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Pass::Shadow => "shadow map",
            Pass::Static => "static",
            Pass::Movers => "movers",
            Pass::Ao => "AO",
            Pass::AoBlur => "AO blur",
            Pass::Composite => "composite",
            Pass::Overlay => "overlay",
        }
    }

    fn slot(self) -> u32 {
        self as u32
    }
}

/// How pass times were measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TimingSource {
    /// GPU timestamp queries.
    Timestamps,
    /// The adapter has no timestamp queries: no per-pass split, only the whole frame from submit to
    /// the GPU going idle, timed on the CPU.
    CpuSubmitWait,
    /// No frame has finished yet (the overlay of a single headless frame).
    #[default]
    NoFrameYet,
}

impl TimingSource {
    pub fn describe(self) -> &'static str {
        match self {
            TimingSource::Timestamps => "GPU timestamp queries",
            TimingSource::CpuSubmitWait => {
                "no timestamp queries on this adapter: whole frame by CPU submit/wait"
            }
            TimingSource::NoFrameYet => "no frame has finished yet",
        }
    }
}

/// Milliseconds per pass; `None` for a pass that did not run (or could not be timed).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassTimes {
    pub source: TimingSource,
    pub ms: [Option<f64>; Pass::ALL.len()],
    /// With [`TimingSource::CpuSubmitWait`]: the whole frame, submit to idle, milliseconds.
    pub frame_wait_ms: Option<f64>,
}

impl PassTimes {
    pub fn get(&self, pass: Pass) -> Option<f64> {
        self.ms[pass.slot() as usize]
    }

    /// Sum of the passes that ran.
    pub fn total_ms(&self) -> f64 {
        self.ms.iter().flatten().sum()
    }

    /// The passes that ran, with their times.
    pub fn ran(&self) -> impl Iterator<Item = (Pass, f64)> + '_ {
        Pass::ALL
            .iter()
            .filter_map(|p| self.get(*p).map(|ms| (*p, ms)))
    }
}

/// Timestamp queries of one frame.
pub struct GpuTimer {
    queries: Option<Queries>,
    /// Passes given timestamp writes since [`GpuTimer::begin_frame`].
    used: [bool; Pass::ALL.len()],
    resolved: bool,
    /// When the frame was closed by [`GpuTimer::resolve`] (just before its submit).
    resolved_at: Option<std::time::Instant>,
}

struct Queries {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
    period_ns: f64,
}

const QUERY_COUNT: u32 = 2 * Pass::ALL.len() as u32;

impl GpuTimer {
    pub fn new(gpu: &Gpu) -> Self {
        let has = gpu
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY);
        Self::with_timestamps(gpu, has)
    }

    /// A timer that uses timestamp queries only when `timestamps` (and the device has them); without,
    /// it falls back to CPU submit/wait timing of the whole frame.
    pub fn with_timestamps(gpu: &Gpu, timestamps: bool) -> Self {
        let queries = (timestamps
            && gpu
                .device
                .features()
                .contains(wgpu::Features::TIMESTAMP_QUERY))
        .then(|| {
            let bytes = u64::from(QUERY_COUNT) * 8;
            Queries {
                set: gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("GpuTimer::set"),
                    ty: wgpu::QueryType::Timestamp,
                    count: QUERY_COUNT,
                }),
                resolve: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("GpuTimer::resolve"),
                    size: bytes,
                    usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                }),
                readback: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("GpuTimer::readback"),
                    size: bytes,
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                    mapped_at_creation: false,
                }),
                period_ns: f64::from(gpu.queue.get_timestamp_period()),
            }
        });
        Self {
            queries,
            used: [false; Pass::ALL.len()],
            resolved: false,
            resolved_at: None,
        }
    }

    pub fn source(&self) -> TimingSource {
        if self.queries.is_some() {
            TimingSource::Timestamps
        } else {
            TimingSource::CpuSubmitWait
        }
    }

    pub fn begin_frame(&mut self) {
        self.used = [false; Pass::ALL.len()];
        self.resolved = false;
    }

    /// Timestamp writes for `pass`'s render pass descriptor (none without the feature).
    pub fn writes(&mut self, pass: Pass) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        let q = self.queries.as_ref()?;
        self.used[pass.slot() as usize] = true;
        Some(wgpu::RenderPassTimestampWrites {
            query_set: &q.set,
            beginning_of_pass_write_index: Some(2 * pass.slot()),
            end_of_pass_write_index: Some(2 * pass.slot() + 1),
        })
    }

    /// `pass` was given timestamp writes but did not run.
    pub fn forget(&mut self, pass: Pass) {
        self.used[pass.slot() as usize] = false;
    }

    /// Records the copy of this frame's timestamps to the CPU-readable buffer; call once, after the
    /// last timed pass.
    pub fn resolve(&mut self, encoder: &mut wgpu::CommandEncoder) {
        self.resolved_at = Some(std::time::Instant::now());
        let Some(q) = &self.queries else {
            return;
        };
        if !self.used.iter().any(|u| *u) {
            return;
        }
        encoder.resolve_query_set(&q.set, 0..QUERY_COUNT, &q.resolve, 0);
        encoder.copy_buffer_to_buffer(&q.resolve, 0, &q.readback, 0, u64::from(QUERY_COUNT) * 8);
        self.resolved = true;
    }

    /// This frame's pass times; waits for the GPU. Call after submitting the encoder given to
    /// [`GpuTimer::resolve`].
    pub fn read(&mut self, gpu: &Gpu) -> Result<PassTimes, WaitError> {
        let mut times = PassTimes {
            source: self.source(),
            ms: [None; Pass::ALL.len()],
            frame_wait_ms: None,
        };
        if self.queries.is_none() {
            if let Some(at) = self.resolved_at.take() {
                gpu.wait()?;
                times.frame_wait_ms = Some(at.elapsed().as_secs_f64() * 1e3);
            }
            return Ok(times);
        }
        let Some(q) = self.queries.as_ref().filter(|_| self.resolved) else {
            return Ok(times);
        };
        q.readback.map_async(wgpu::MapMode::Read, .., |_| {});
        gpu.wait()?;
        {
            // The map was waited for above; a failure here is a wgpu bug.
            #[allow(clippy::expect_used)]
            let view = q
                .readback
                .get_mapped_range(..)
                .expect("buffer mapped by the poll above");
            let ticks: &[u64] = bytemuck::cast_slice(&view);
            for pass in Pass::ALL {
                let s = pass.slot() as usize;
                if self.used[s] {
                    let (start, end) = (ticks[2 * s], ticks[2 * s + 1]);
                    times.ms[s] = Some(end.saturating_sub(start) as f64 * q.period_ns * 1e-6);
                }
            }
        }
        q.readback.unmap();
        self.resolved = false;
        Ok(times)
    }
}
