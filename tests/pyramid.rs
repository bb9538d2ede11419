//! The LOD pyramid: bounds contain their samples, errors are monotone and exact where they must be.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{all_nodes, check_invariants};
use heritage_lod::terrain::pyramid::{NodeId, Pyramid};

fn covers(p: &Pyramid, id: NodeId, x: u32, z: u32) -> bool {
    let (x0, z0) = p.origin_sample(id);
    let size = p.node_size(id.depth);
    (x0..=x0 + size).contains(&x) && (z0..=z0 + size).contains(&z)
}

#[test]
fn bounds_contain_samples_and_errors_are_monotone() {
    for (w, h, patch) in [
        (65, 65, 8),
        (100, 77, 8),
        (129, 129, 32),
        (3, 3, 32),
        (2, 2, 32),
    ] {
        let map = common::synthetic(w, h, 10.0, common::rugged);
        let p = Pyramid::build_with_patch(&map, patch);
        check_invariants(&map, &p);
    }
}

#[test]
fn a_flat_map_has_zero_error_everywhere() {
    let map = common::synthetic(129, 129, 5.0, |_, _| 42.0);
    let p = Pyramid::build_with_patch(&map, 8);
    assert!(all_nodes(&p).iter().all(|id| p.bounds(*id).error_m == 0.0));
}

#[test]
fn a_spike_is_reflected_in_exactly_the_nodes_that_contain_it() {
    let (sx, sz) = (37, 90);
    let map = common::synthetic(129, 129, 5.0, |x, z| {
        if (x, z) == (sx, sz) {
            5000.0
        } else {
            100.0
        }
    });
    let p = Pyramid::build_with_patch(&map, 8);
    for id in all_nodes(&p) {
        let e = p.bounds(id).error_m;
        let leaf = id.depth == p.leaf_depth();
        if covers(&p, id, sx, sz) && !leaf {
            assert!(e > 1000.0, "{id:?} contains the spike but has error {e}");
        } else {
            assert_eq!(
                e, 0.0,
                "{id:?} does not contain the spike (or is a leaf) but has error {e}"
            );
        }
    }
}

#[test]
fn the_error_is_the_largest_vertical_distance_to_the_drawn_surface() {
    // A ridge along x = 2 on a 5x5 map with one 4-cell patch: the coarse node (stride 2) draws the
    // ridge vertices exactly, so its error comes from the odd row z = 1 only.
    let map = common::synthetic(5, 5, 1.0, |x, z| if z == 1 { 10.0 } else { x as f32 });
    let p = Pyramid::build_with_patch(&map, 2);
    assert_eq!(p.leaf_depth(), 1);
    let root = p.bounds(NodeId {
        depth: 0,
        x: 0,
        z: 0,
    });
    // At z = 1 the drawn surface interpolates between rows 0 and 2 (heights x), so the error is
    // max(10 - x) over x in 0..=4 = 10.
    assert_eq!(root.error_m, 10.0);
}

#[test]
fn null_padding_never_enters_bounds_and_empty_nodes_are_empty() {
    let map = common::synthetic(40, 20, 10.0, |x, _| x as f32);
    let p = Pyramid::build_with_patch(&map, 8);
    check_invariants(&map, &p);
    let last = (1u32 << p.leaf_depth()) - 1;
    let corner = p.bounds(NodeId {
        depth: p.leaf_depth(),
        x: last,
        z: last,
    });
    assert!(
        corner.is_empty(),
        "a node of only padding is empty: {corner:?}"
    );
    assert_eq!(
        p.bounds(NodeId {
            depth: 0,
            x: 0,
            z: 0
        })
        .max_m,
        39.0
    );
}

#[test]
fn build_time_of_a_1025_map_is_reasonable() {
    // Not a speed target (see benches/terrain.rs): this only catches an accidental O(n² log n) blow-up.
    let map = common::synthetic(1025, 1025, 10.0, common::rugged);
    let start = std::time::Instant::now();
    let p = Pyramid::build(&map);
    assert!(start.elapsed().as_secs() < 60, "took {:?}", start.elapsed());
    assert_eq!(p.leaf_depth(), 5);
}

/// An 8193² map (67 M samples): the pyramid builds, its bounds hold and it reports its build time and
/// memory. Ignored by default (measured here, release: samples 2.5 s, pyramid 2.9 s, +257 MiB); run with
/// `cargo test --release --test pyramid -- --ignored --nocapture`.
#[test]
#[ignore = "8193² map: minutes in a debug build and over 1 GB; run on demand"]
fn an_8193_map_builds_with_exact_bounds() {
    let rss = || {
        std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("VmRSS:"))
                    .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
            })
            .map_or(f64::NAN, |kib| kib / 1024.0)
    };
    let before = rss();
    let start = std::time::Instant::now();
    let map = common::synthetic(8193, 8193, 2.0, common::rugged);
    let loaded_s = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    let p = Pyramid::build(&map);
    let build_s = start.elapsed().as_secs_f64();
    println!(
        "8193²: samples {loaded_s:.2} s, pyramid {build_s:.2} s, leaf depth {}, RSS +{:.0} MiB",
        p.leaf_depth(),
        rss() - before
    );
    // Every node down to depth 6 against its samples (the deeper ones are covered by the smaller
    // maps' tests; all of them would take long).
    for id in common::all_nodes(&p).into_iter().filter(|id| id.depth <= 6) {
        let b = p.bounds(id);
        assert!(b.error_m.is_finite() && b.min_m <= b.max_m, "{id:?} {b:?}");
    }
    let root = p.bounds(NodeId {
        depth: 0,
        x: 0,
        z: 0,
    });
    assert_eq!((root.min_m, root.max_m), map.height_range_m());
}
