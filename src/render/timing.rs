//! GPU time per pass from timestamp queries, where the adapter has them (`TIMESTAMP_QUERY`). Each pass
//! that runs writes a timestamp at its start and end; after the frame's submission has finished,
//! [`GpuTimer::poll`] (without waiting, frames later) or [`GpuTimer::read`] (waiting) turns them into
//! milliseconds. Without the feature, passes report no time and
//! [`PassTimes::source`] says so (the frame's submit-to-idle wall time is then the only GPU figure).

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

use super::gpu::{Gpu, WaitError};

/// The passes of a frame, in recording order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pass {
    /// Trees and buildings depth-only from the sun into the object shadow map's cascades.
    Shadow,
    /// Terrain, trees and buildings into the static layer (colour, ambient, Ds).
    Static,
    /// The first pass's depth reduced for the frame-depth test's read-back (behind that pass, in
    /// its submit).
    DepthReduceFirst,
    /// The static layer's second pass: the terrain nodes and trees the frame-depth test could not
    /// hide.
    StaticLate,
    /// The frame's final depth reduced for the next frame's first pass (behind the second pass).
    DepthReduce,
    /// Movers over the copy of the static layer (their depth test resolves min(Ds, Dd)).
    Movers,
    Ao,
    AoBlur,
    /// colour + ambient · V into the target.
    Composite,
    /// The frame drawn at a render scale below 1, onto the target (the viewer's frame budget).
    Upscale,
    /// The viewer's exposure meter (`fs_meter`) and the copy of its target.
    Meter,
    Overlay,
}

impl Pass {
    pub const ALL: [Pass; 12] = [
        Pass::Shadow,
        Pass::Static,
        Pass::DepthReduceFirst,
        Pass::StaticLate,
        Pass::DepthReduce,
        Pass::Movers,
        Pass::Ao,
        Pass::AoBlur,
        Pass::Composite,
        Pass::Upscale,
        Pass::Meter,
        Pass::Overlay,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Pass::Shadow => "shadow map",
            Pass::Static => "static",
            Pass::StaticLate => "static, second pass",
            Pass::DepthReduceFirst => "depth reduce, first pass",
            Pass::DepthReduce => "depth reduce, final",
            Pass::Movers => "movers",
            Pass::Ao => "AO",
            Pass::AoBlur => "AO blur",
            Pass::Composite => "composite",
            Pass::Upscale => "upscale",
            Pass::Meter => "exposure meter",
            Pass::Overlay => "overlay",
        }
    }

    pub(crate) fn slot(self) -> u32 {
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
    /// The adapter has no timestamp queries, and this caller does not wait for the GPU (the viewer):
    /// nothing is timed.
    NotTimed,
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
            TimingSource::NotTimed => {
                "no timestamp queries on this adapter: the viewer does not wait for the GPU to time it"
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

/// Timestamp queries, read back without stalling: each frame's timestamps are copied into one of
/// [`READBACK_SLOTS`] buffers, mapped after its submit and read when the GPU has got there
/// ([`GpuTimer::poll`], a few frames later, what the viewer does), or at once by waiting
/// ([`GpuTimer::read`], what `render`, `bench` and the tests do).
pub struct GpuTimer {
    queries: Option<Queries>,
    /// Passes given timestamp writes since [`GpuTimer::begin_frame`].
    used: [bool; Pass::ALL.len()],
    /// When the frame was closed by [`GpuTimer::resolve`] (just before its submit).
    resolved_at: Option<std::time::Instant>,
    /// Frames closed by [`GpuTimer::resolve`]; numbers the readbacks.
    frame: u64,
}

/// Frames whose timestamps can be in flight at once; a frame that finds every slot busy goes
/// untimed (the overlay keeps the last times it had).
pub const READBACK_SLOTS: usize = 4;

struct Queries {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    slots: Vec<Readback>,
    period_ns: f64,
}

/// One frame's timestamps on their way to the CPU.
struct Readback {
    buffer: wgpu::Buffer,
    state: ReadbackState,
    /// The passes that wrote timestamps into it.
    used: [bool; Pass::ALL.len()],
    frame: u64,
}

enum ReadbackState {
    Free,
    /// The copy is recorded; the buffer may be mapped once its encoder is submitted.
    Recorded,
    /// Mapping requested; the callback sets [`MAPPED`] or [`MAP_FAILED`] (a lost device).
    Mapping(Arc<AtomicU8>),
}

const MAPPED: u8 = 1;
const MAP_FAILED: u8 = 2;

const QUERY_COUNT: u32 = 2 * Pass::ALL.len() as u32;
const QUERY_BYTES: u64 = QUERY_COUNT as u64 * 8;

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
        .then(|| Queries {
            set: gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("GpuTimer::set"),
                ty: wgpu::QueryType::Timestamp,
                count: QUERY_COUNT,
            }),
            resolve: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("GpuTimer::resolve"),
                size: QUERY_BYTES,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            slots: (0..READBACK_SLOTS)
                .map(|_| Readback {
                    buffer: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("GpuTimer::readback"),
                        size: QUERY_BYTES,
                        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                        mapped_at_creation: false,
                    }),
                    state: ReadbackState::Free,
                    used: [false; Pass::ALL.len()],
                    frame: 0,
                })
                .collect(),
            period_ns: f64::from(gpu.queue.get_timestamp_period()),
        });
        Self {
            queries,
            used: [false; Pass::ALL.len()],
            resolved_at: None,
            frame: 0,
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

    /// Timestamp writes for a pass that spans several render passes: the beginning only (`start`)
    /// for the first of them, the end only for the last.
    pub fn writes_part(
        &mut self,
        pass: Pass,
        start: bool,
    ) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        let q = self.queries.as_ref()?;
        self.used[pass.slot() as usize] = true;
        Some(wgpu::RenderPassTimestampWrites {
            query_set: &q.set,
            beginning_of_pass_write_index: start.then_some(2 * pass.slot()),
            end_of_pass_write_index: (!start).then_some(2 * pass.slot() + 1),
        })
    }

    /// `pass` was given timestamp writes but did not run.
    pub fn forget(&mut self, pass: Pass) {
        self.used[pass.slot() as usize] = false;
    }

    /// Records the copy of this frame's timestamps to a free readback buffer; call once, after the
    /// last timed pass. (The query set and resolve buffer are reused every frame: the GPU runs the
    /// next frame's writes after this frame's copy.)
    pub fn resolve(&mut self, encoder: &mut wgpu::CommandEncoder) {
        self.resolved_at = Some(std::time::Instant::now());
        self.frame += 1;
        let Some(q) = &mut self.queries else {
            return;
        };
        if !self.used.iter().any(|u| *u) {
            return;
        }
        let Some(slot) = q
            .slots
            .iter_mut()
            .find(|s| matches!(s.state, ReadbackState::Free))
        else {
            return;
        };
        encoder.resolve_query_set(&q.set, 0..QUERY_COUNT, &q.resolve, 0);
        encoder.copy_buffer_to_buffer(&q.resolve, 0, &slot.buffer, 0, QUERY_BYTES);
        slot.state = ReadbackState::Recorded;
        slot.used = self.used;
        slot.frame = self.frame;
    }

    /// The newest pass times the GPU has finished, without waiting: `None` while none has arrived
    /// since the last call. Call after submitting the encoder given to [`GpuTimer::resolve`]. Without
    /// timestamp queries nothing is timed here (timing the frame would mean waiting for it).
    pub fn poll(&mut self, gpu: &Gpu) -> Option<PassTimes> {
        if self.queries.is_none() {
            return Some(PassTimes {
                source: TimingSource::NotTimed,
                ..self.empty_times()
            });
        }
        self.request_maps();
        let _ = gpu.device.poll(wgpu::PollType::Poll);
        self.take_newest_ready().map(|(_, times)| times)
    }

    /// This frame's pass times; waits for the GPU. Call after submitting the encoder given to
    /// [`GpuTimer::resolve`].
    pub fn read(&mut self, gpu: &Gpu) -> Result<PassTimes, WaitError> {
        if self.queries.is_none() {
            let mut times = self.empty_times();
            if let Some(at) = self.resolved_at.take() {
                gpu.wait()?;
                times.frame_wait_ms = Some(at.elapsed().as_secs_f64() * 1e3);
            }
            return Ok(times);
        }
        self.request_maps();
        gpu.wait()?;
        let frame = self.frame;
        Ok(self
            .take_newest_ready()
            .filter(|(at, _)| *at == frame)
            .map_or_else(|| self.empty_times(), |(_, t)| t))
    }

    fn empty_times(&self) -> PassTimes {
        PassTimes {
            source: self.source(),
            ms: [None; Pass::ALL.len()],
            frame_wait_ms: None,
        }
    }

    /// Maps every buffer whose copy has been submitted.
    fn request_maps(&mut self) {
        let Some(q) = &mut self.queries else {
            return;
        };
        for slot in &mut q.slots {
            if matches!(slot.state, ReadbackState::Recorded) {
                let done = Arc::new(AtomicU8::new(0));
                let flag = done.clone();
                slot.buffer.map_async(wgpu::MapMode::Read, .., move |r| {
                    flag.store(
                        if r.is_ok() { MAPPED } else { MAP_FAILED },
                        Ordering::Release,
                    );
                });
                slot.state = ReadbackState::Mapping(done);
            }
        }
    }

    /// Reads and frees every mapped buffer; returns the newest one's times, with its frame number.
    fn take_newest_ready(&mut self) -> Option<(u64, PassTimes)> {
        let empty = self.empty_times();
        let q = self.queries.as_mut()?;
        let mut newest: Option<(u64, PassTimes)> = None;
        for slot in &mut q.slots {
            let ReadbackState::Mapping(done) = &slot.state else {
                continue;
            };
            match done.load(Ordering::Acquire) {
                MAPPED => {}
                MAP_FAILED => {
                    slot.state = ReadbackState::Free;
                    continue;
                }
                _ => continue,
            }
            let mut times = empty;
            {
                // The map callback reported success; a failure here is a wgpu bug.
                #[allow(clippy::expect_used)]
                let view = slot
                    .buffer
                    .get_mapped_range(..)
                    .expect("buffer whose map succeeded");
                let ticks: &[u64] = bytemuck::cast_slice(&view);
                for pass in Pass::ALL {
                    let s = pass.slot() as usize;
                    if slot.used[s] {
                        let (start, end) = (ticks[2 * s], ticks[2 * s + 1]);
                        times.ms[s] = Some(end.saturating_sub(start) as f64 * q.period_ns * 1e-6);
                    }
                }
            }
            slot.buffer.unmap();
            slot.state = ReadbackState::Free;
            if newest.as_ref().is_none_or(|(f, _)| *f < slot.frame) {
                newest = Some((slot.frame, times));
            }
        }
        newest
    }
}
