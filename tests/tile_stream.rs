//! Streaming a tile set: the selection over what is loaded converges to the in-memory selection,
//! draws ancestors (and says what that costs) while tiles are missing, loads the most urgent first,
//! evicts the least recently used, and neither panics nor hangs when the budget is full or a tile
//! is broken.

use std::sync::{Arc, Condvar, Mutex};

use anyhow::Result;
use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::terrain::pyramid::Pyramid;
use heritage_lod::terrain::select::{select, SelectParams};
use heritage_lod::terrain::tiles::cache::{TileCache, TileStore};
use heritage_lod::terrain::tiles::read::TileSet;
use heritage_lod::terrain::tiles::stream::StreamedTerrain;
use heritage_lod::terrain::tiles::tile_grid::TileData;
use heritage_lod::terrain::tiles::TileId;

mod common;

use common::tile_sets::{jacksboro_set, low_camera, PATCH, TILE_BYTES};

#[test]
fn the_streamed_selection_converges_to_the_in_memory_one_reporting_what_waiting_costs() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let terrain = StreamedTerrain::open(dir.path(), 64 << 20, 2).unwrap();
    let camera = low_camera(&map);
    let params = SelectParams::default();
    let first = terrain.select(&camera, &params);
    assert!(
        first.nodes.is_empty(),
        "nothing is loaded on the first frame"
    );
    assert_eq!(first.waiting.len(), 1, "the root waits");
    let mut frames = 1;
    let mut errors = Vec::new();
    let streamed = loop {
        terrain.cache.wait_idle();
        let s = terrain.select(&camera, &params);
        frames += 1;
        errors.push(s.streaming_error_px);
        if s.waiting.is_empty() {
            break s;
        }
        assert!(s.streaming_error_px > params.tau_px, "{s:?}");
        assert!(s.max_error_px >= s.streaming_error_px);
        assert!(frames < 20, "converges within the pyramid's depth");
    };
    assert!(
        frames >= 4,
        "{frames} frames: the levels arrive one after another"
    );
    assert!(
        errors.windows(2).all(|w| w[1] <= w[0]),
        "the waiting error never grows as tiles arrive: {errors:?}"
    );
    assert_eq!(streamed.streaming_error_px, 0.0);
    let reference = select(
        &Pyramid::build_with_patch(&map, PATCH),
        &map,
        &camera,
        &params,
    );
    assert_eq!(
        streamed.nodes, reference.nodes,
        "the same nodes, errors and seams"
    );
    assert_eq!(streamed.max_error_px, reference.max_error_px);
    let stats = terrain.cache.stats();
    assert_eq!(stats.failed, 0);
    assert!(stats.bytes <= stats.budget_bytes);
    // Every drawn node finds its samples in its tile.
    for node in &streamed.nodes {
        let (samples, (x, z), step) = terrain.node_samples(node.id).expect("resident");
        let (nx, nz) = terrain.set.pyramid.origin_sample(node.id);
        let last = (x + PATCH * step, z + PATCH * step);
        assert!(last.0 <= 64 && last.1 <= 64, "{node:?} fits its tile");
        let h = samples[(z * 65 + x) as usize];
        match map.get(nx, nz) {
            Some(want) => assert_eq!(h, want, "{node:?}"),
            None => assert!(h.is_nan()),
        }
    }
}

#[test]
fn a_small_budget_never_panics_and_reports_the_error_it_costs() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let budget = 6 * TILE_BYTES;
    let terrain = StreamedTerrain::open(dir.path(), budget, 2).unwrap();
    let camera = low_camera(&map);
    let params = SelectParams::default();
    let selection = terrain.select_complete(&camera, &params);
    let stats = terrain.cache.stats();
    assert!(stats.bytes <= budget, "{stats:?}");
    assert!(stats.over_budget > 0, "{stats:?}");
    assert!(!selection.nodes.is_empty(), "the coarse levels draw");
    assert!(
        selection.streaming_error_px > params.tau_px,
        "{selection:?}"
    );
    // A camera that moves on makes room: the previous frame's tiles are evicted first.
    let elsewhere = Camera::new(
        camera.position_m + DVec3::new(-9000.0, 0.0, 0.0),
        270.0,
        -8.0,
        (640, 360),
    );
    terrain.select_complete(&elsewhere, &params);
    let after = terrain.cache.stats();
    assert!(after.evicted > 0 && after.bytes <= budget, "{after:?}");
}

#[test]
fn a_broken_tile_is_drawn_from_its_ancestor_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let camera = low_camera(&map);
    let params = SelectParams::default();
    let whole = StreamedTerrain::open(dir.path(), 64 << 20, 2).unwrap();
    let reference = whole.select_complete(&camera, &params);
    assert!(reference.waiting.is_empty());
    let finest = reference
        .nodes
        .iter()
        .map(|n| whole.tile_of(n.id))
        .max_by_key(|t| t.level)
        .expect("nodes drawn");
    let path = dir
        .path()
        .join(format!("{}/{}/{}.tif", finest.level, finest.x, finest.y));
    std::fs::write(&path, b"truncated").unwrap();
    let broken = StreamedTerrain::open(dir.path(), 64 << 20, 2).unwrap();
    let selection = broken.select_complete(&camera, &params);
    let failure = broken.cache.failure(finest).expect("the tile failed");
    assert!(failure.contains(&format!("{}.tif", finest.y)), "{failure}");
    assert!(selection.streaming_error_px > 0.0);
    assert!(selection
        .nodes
        .iter()
        .all(|n| broken.tile_of(n.id) != finest));
    assert!(selection.nodes.len() < reference.nodes.len());
}

/// A tile set read through a gate: each read waits until the test opens it, and reads are logged.
struct GatedStore {
    set: TileSet,
    log: Mutex<Vec<TileId>>,
    gate: (Mutex<bool>, Condvar),
}

impl TileStore for GatedStore {
    fn read(&self, id: TileId) -> Result<Option<TileData>> {
        self.log.lock().expect("log").push(id);
        let mut open = self.gate.0.lock().expect("gate");
        while !*open {
            open = self.gate.1.wait(open).expect("gate");
        }
        drop(open);
        self.set.read_tile_with_apron(id)
    }
}

#[test]
fn the_latest_frame_decides_what_loads_next_and_the_least_recently_used_goes_first() {
    let dir = tempfile::tempdir().unwrap();
    jacksboro_set(dir.path());
    let store = Arc::new(GatedStore {
        set: TileSet::open(dir.path()).unwrap(),
        log: Mutex::new(Vec::new()),
        gate: (Mutex::new(false), Condvar::new()),
    });
    let cache = TileCache::new(store.clone(), 2 * TILE_BYTES, 1);
    let tile = |x, y| TileId { level: 2, x, y };
    let (a, b, c) = (tile(0, 0), tile(1, 0), tile(2, 0));
    cache.begin_frame();
    cache.request(&[a, b, c]);
    while store.log.lock().unwrap().is_empty() {
        std::thread::yield_now();
    }
    // The next frame no longer wants b.
    cache.request(&[c]);
    *store.gate.0.lock().unwrap() = true;
    store.gate.1.notify_all();
    cache.wait_idle();
    assert_eq!(
        *store.log.lock().unwrap(),
        vec![a, c],
        "b was dropped from the queue"
    );
    assert!(cache.is_resident(a) && cache.is_resident(c));
    // Next frame uses c only; a new tile evicts a (least recently used), not c.
    cache.begin_frame();
    cache.get(c);
    cache.request(&[b]);
    cache.wait_idle();
    assert!(cache.is_resident(b) && cache.is_resident(c) && !cache.is_resident(a));
    assert_eq!(cache.stats().evicted, 1);
}

#[test]
fn the_ground_under_a_point_comes_from_the_finest_loaded_tile() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let terrain = StreamedTerrain::open(dir.path(), 64 << 20, 2).unwrap();
    let extent = map.data_extent_m();
    let (x, z) = (extent.x * 0.37, extent.y * 0.61);
    assert_eq!(terrain.height_at(x, z), None, "nothing loaded yet");
    terrain.select_complete(&low_camera(&map), &SelectParams::default());
    // Every loaded tile holds the map's own samples: at a sample of the finest level loaded there
    // the height is the map's exactly, and between samples never outside their range.
    let got = terrain.height_at(x, z).expect("a tile over it is loaded");
    let want = map.height_at_world(x, z).unwrap();
    let (lo, hi) = (
        f64::from(map.height_range_m().0),
        f64::from(map.height_range_m().1),
    );
    assert!((lo..=hi).contains(&got), "{got} outside {lo}..{hi}");
    assert!((got - want).abs() < 60.0, "{got} vs {want}");
    // A sample on every level's grid (a multiple of the root's stride): exactly the map's, whichever
    // level serves it.
    let root = terrain.set.layout.stride(0);
    let (gx, gz) = (root * 20, root * 37);
    let spacing = map.spacing_m();
    let at = terrain.height_at(f64::from(gx) * spacing.x, f64::from(gz) * spacing.y);
    let sample = f64::from(map.get(gx, gz).unwrap());
    assert!((at.unwrap() - sample).abs() < 1e-3, "{at:?} vs {sample}");
    assert_eq!(terrain.height_at(-1.0, z), None, "off the map");
}
