//! Tiles in memory under a byte budget, loaded by background threads in the order the frame asks
//! for them; the render loop never waits on a read (`render`, whose output must be final, waits
//! with [`TileCache::wait_idle`]).
//!
//! Each frame hands over the tiles it lacks, most urgent first ([`TileCache::request`]); that list
//! replaces the previous frame's queue (a tile the camera has left behind is never read). Tiles the
//! current frame used are never evicted; otherwise the least recently used goes first. A tile that
//! does not fit even after eviction is dropped and counted (`over_budget`), never a panic: its node
//! keeps drawing an ancestor, and the selection reports the error that costs. A tile that fails to
//! load is remembered with its error and not asked for again.

use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use anyhow::Result;

use super::tile_grid::TileData;
use super::TileId;

/// Where tiles come from (a folder; later an HTTP base URL).
pub trait TileStore: Send + Sync {
    /// A tile's samples (and apron), `None` for a tile without data.
    fn read(&self, id: TileId) -> Result<Option<TileData>>;
}

impl TileStore for super::read::TileSet {
    fn read(&self, id: TileId) -> Result<Option<TileData>> {
        self.read_tile_with_apron(id)
    }
}

/// A loaded tile's samples, shared with whoever draws it.
pub type TileSamples = Arc<TileData>;

/// What the cache holds and has done, for the overlay and the bench.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheStats {
    pub resident: usize,
    pub bytes: u64,
    pub budget_bytes: u64,
    pub queued: usize,
    pub in_flight: usize,
    pub loaded: u64,
    pub evicted: u64,
    /// Tiles read but dropped: the budget was full of tiles the current frame uses.
    pub over_budget: u64,
    pub failed: usize,
}

struct Entry {
    samples: TileSamples,
    last_used: u64,
}

#[derive(Default)]
struct State {
    resident: HashMap<TileId, Entry>,
    /// Most urgent last (popped first).
    queue: Vec<TileId>,
    in_flight: HashSet<TileId>,
    failed: HashMap<TileId, String>,
    frame: u64,
    stats: CacheStats,
    stop: bool,
}

struct Shared {
    state: Mutex<State>,
    /// Wakes loaders when work is queued, and waiters when a load ends.
    changed: Condvar,
}

/// The cache and its loader threads (stopped when it is dropped).
pub struct TileCache {
    shared: Arc<Shared>,
    loaders: Vec<std::thread::JoinHandle<()>>,
}

impl TileCache {
    /// A cache of at most `budget_bytes` of samples, read by `threads` loader threads.
    pub fn new(store: Arc<dyn TileStore>, budget_bytes: u64, threads: usize) -> Self {
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                stats: CacheStats {
                    budget_bytes,
                    ..CacheStats::default()
                },
                ..State::default()
            }),
            changed: Condvar::new(),
        });
        let loaders = (0..threads.max(1))
            .map(|_| {
                let (shared, store) = (shared.clone(), store.clone());
                std::thread::spawn(move || load_loop(&shared, store.as_ref()))
            })
            .collect();
        Self { shared, loaders }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        lock(&self.shared)
    }

    /// Starts a frame: tiles fetched with [`TileCache::get`] from now on are this frame's (never
    /// evicted until the next one starts).
    pub fn begin_frame(&self) {
        self.lock().frame += 1;
    }

    /// A resident tile's samples (marking it used this frame).
    pub fn get(&self, id: TileId) -> Option<TileSamples> {
        let mut state = self.lock();
        let frame = state.frame;
        state.resident.get_mut(&id).map(|e| {
            e.last_used = frame;
            e.samples.clone()
        })
    }

    /// Whether a tile is resident (without marking it used).
    pub fn is_resident(&self, id: TileId) -> bool {
        self.lock().resident.contains_key(&id)
    }

    /// Every resident tile (without marking any used).
    pub fn resident(&self) -> Vec<TileId> {
        self.lock().resident.keys().copied().collect()
    }

    /// Caps the samples held at `bytes` from the next tile loaded on (the GPU atlas has room for
    /// no more).
    pub fn limit_budget_bytes(&self, bytes: u64) {
        let mut state = self.lock();
        state.stats.budget_bytes = state.stats.budget_bytes.min(bytes);
    }

    /// Why a tile failed to load, if it did.
    pub fn failure(&self, id: TileId) -> Option<String> {
        self.lock().failed.get(&id).cloned()
    }

    /// The tiles this frame lacks, most urgent first: replaces the queue (resident, loading and
    /// failed tiles are skipped).
    pub fn request(&self, wanted: &[TileId]) {
        let mut state = self.lock();
        let mut seen = HashSet::new();
        let queue: Vec<TileId> = wanted
            .iter()
            .filter(|id| seen.insert(**id))
            .filter(|id| {
                !state.resident.contains_key(id)
                    && !state.in_flight.contains(id)
                    && !state.failed.contains_key(id)
            })
            .copied()
            .collect();
        state.queue = queue.into_iter().rev().collect();
        state.stats.queued = state.queue.len();
        drop(state);
        self.shared.changed.notify_all();
    }

    /// Waits until nothing is queued or loading (headless renders, whose output must be final).
    pub fn wait_idle(&self) {
        let mut state = self.lock();
        while !state.queue.is_empty() || !state.in_flight.is_empty() {
            state = self
                .shared
                .changed
                .wait(state)
                .unwrap_or_else(|e| e.into_inner());
        }
    }

    pub fn stats(&self) -> CacheStats {
        let state = self.lock();
        CacheStats {
            resident: state.resident.len(),
            queued: state.queue.len(),
            in_flight: state.in_flight.len(),
            failed: state.failed.len(),
            ..state.stats
        }
    }
}

impl Drop for TileCache {
    fn drop(&mut self) {
        self.lock().stop = true;
        self.shared.changed.notify_all();
        for loader in self.loaders.drain(..) {
            let _ = loader.join();
        }
    }
}

fn lock(shared: &Shared) -> MutexGuard<'_, State> {
    // A loader that panicked mid-update leaves counts, never broken maps: go on with them.
    shared.state.lock().unwrap_or_else(|e| e.into_inner())
}

/// One loader: takes the most urgent queued tile, reads it without the lock, then stores it.
fn load_loop(shared: &Shared, store: &dyn TileStore) {
    loop {
        let id = {
            let mut state = lock(shared);
            loop {
                if state.stop {
                    return;
                }
                if let Some(id) = state.queue.pop() {
                    state.in_flight.insert(id);
                    state.stats.queued = state.queue.len();
                    break id;
                }
                state = shared
                    .changed
                    .wait(state)
                    .unwrap_or_else(|e| e.into_inner());
            }
        };
        let result = store.read(id);
        let mut state = lock(shared);
        state.in_flight.remove(&id);
        match result {
            Ok(samples) => insert(&mut state, id, samples.unwrap_or_default()),
            Err(e) => {
                log::warn!("tile {}/{}/{}: {e:#}", id.level, id.x, id.y);
                state.failed.insert(id, format!("{e:#}"));
            }
        }
        drop(state);
        shared.changed.notify_all();
    }
}

/// Stores a tile, evicting least recently used tiles of earlier frames to make room; drops it
/// when the current frame's tiles fill the budget.
fn insert(state: &mut State, id: TileId, samples: TileData) {
    let bytes = samples.bytes();
    while state.stats.bytes + bytes > state.stats.budget_bytes {
        let frame = state.frame;
        let oldest = state
            .resident
            .iter()
            .filter(|(_, e)| e.last_used < frame)
            .min_by_key(|(_, e)| e.last_used)
            .map(|(id, _)| *id);
        let Some(victim) = oldest else {
            state.stats.over_budget += 1;
            return;
        };
        if let Some(e) = state.resident.remove(&victim) {
            state.stats.bytes -= e.samples.bytes();
            state.stats.evicted += 1;
        }
    }
    state.stats.bytes += bytes;
    state.stats.loaded += 1;
    let last_used = state.frame;
    state.resident.insert(
        id,
        Entry {
            samples: Arc::new(samples),
            last_used,
        },
    );
}
