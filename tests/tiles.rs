//! The tiled pyramid on disk (`heritage-lod tile`): the same node bounds and samples as the
//! in-memory pyramid, tiles any GeoTIFF reader places, unfinished runs that resume to the same set,
//! and folders never overwritten unasked.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::DVec2;
use heritage_lod::terrain::detail::{upsample_with_detail, DetailParams, DetailSampler};
use heritage_lod::terrain::heightmap::{HeightSource, Heightmap, HeightmapSpec, LoadOptions};
use heritage_lod::terrain::pyramid::SampleGrid;
use heritage_lod::terrain::pyramid::{NodeId, Pyramid};
use heritage_lod::terrain::tiles::read::TileSet;
use heritage_lod::terrain::tiles::tile_grid::TileGrid;
use heritage_lod::terrain::tiles::write::{write_tileset, TileOptions};

/// A 300×200 map (padded to 513²) with a hole of nulls and a single null, rough enough that every
/// level has error.
fn holed_map() -> Heightmap {
    let (w, h) = (300u32, 200u32);
    let samples: Vec<f32> = (0..w * h)
        .map(|i| {
            let (x, z) = (f64::from(i % w), f64::from(i / w));
            let hole = (x - 120.0).powi(2) + (z - 80.0).powi(2) < 400.0 || (x, z) == (7.0, 190.0);
            if hole {
                f32::NAN
            } else {
                (300.0 + 40.0 * (x * 0.07).sin() * (z * 0.05).cos() + 3.0 * (x * 1.3 + z).sin())
                    as f32
            }
        })
        .collect();
    let spec = HeightmapSpec {
        spacing_m: DVec2::new(2.0, 3.0),
        ..HeightmapSpec::default()
    };
    Heightmap::from_samples(Path::new("holed"), w, h, &samples, &spec).expect("a valid map")
}

fn options(tile_cells: u32, patch_cells: u32) -> TileOptions {
    TileOptions {
        tile_cells,
        patch_cells,
        ..TileOptions::default()
    }
}

/// Every file under `dir` with its bytes, by relative path.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("readable").flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let bytes = std::fs::read(&path).expect("readable");
                out.insert(path.strip_prefix(dir).expect("inside").to_path_buf(), bytes);
            }
        }
    }
    out
}

#[test]
fn a_tile_set_holds_the_in_memory_pyramid_and_samples_exactly() {
    let map = holed_map();
    let dir = tempfile::tempdir().unwrap();
    let report = write_tileset(&map, dir.path(), &options(64, 16)).unwrap();
    assert!(report.index.is_some(), "the run finished");
    let set = TileSet::open(dir.path()).unwrap();
    let reference = Pyramid::build_with_patch(&map, 16);
    assert_eq!(set.pyramid.node_count(), reference.node_count());
    for (i, (got, want)) in set
        .pyramid
        .nodes()
        .iter()
        .zip(reference.nodes())
        .enumerate()
    {
        assert_eq!(got, want, "node {i}");
    }
    assert_eq!(
        set.layout.levels(),
        4,
        "513² in 64-cell tiles: strides 8, 4, 2, 1"
    );
    let mut tiles_read = 0;
    for level in 0..set.layout.levels() {
        let stride = set.layout.stride(level);
        for id in set.layout.tiles(level) {
            let file = dir
                .path()
                .join(format!("{}/{}/{}.tif", id.level, id.x, id.y));
            let node = NodeId {
                depth: level,
                x: id.x,
                z: id.y,
            };
            assert_eq!(
                file.exists(),
                !reference.bounds(node).is_empty(),
                "{id:?}: a file exactly where the node has data"
            );
            let Some(tile) = set.read_tile_with_apron(id).unwrap() else {
                continue;
            };
            tiles_read += 1;
            let (x0, z0) = set.layout.origin_sample(id);
            // The tile's samples and its apron (one more row and column each side, null off the
            // grid), through the grid the normals are computed on.
            let grid = TileGrid::new(&set.layout, id, map.spacing_m(), &tile);
            for j in 0..67u32 {
                for i in 0..67u32 {
                    let got = grid.get(i, j);
                    let at = |c: u32, o: u32| (o + c * stride).checked_sub(stride);
                    let want = at(i, x0).zip(at(j, z0)).and_then(|(x, z)| map.get(x, z));
                    assert_eq!(got, want, "{id:?} grid sample ({i}, {j})");
                }
            }
            let core = set.read_tile(id).unwrap().unwrap();
            assert!(core
                .iter()
                .zip(&tile.samples)
                .all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
    let index = &set.index;
    let written: u32 = index.levels.iter().map(|l| l.tiles_written).sum();
    assert_eq!(written as usize, tiles_read);
    assert_eq!(report.tiles_written as usize, tiles_read);
    // The padding below and right of the data has no tiles at the finest level.
    assert!(index.levels[3].tiles_written < 64);
    assert!(index.levels[0].max_error_m >= index.levels[2].max_error_m);
    assert!(index.levels[2].max_error_m > 0.0);
    assert_eq!(index.levels[3].max_error_m, 0.0, "stride 1 is exact");
}

#[test]
fn a_tile_is_a_geotiff_placed_in_the_maps_metres() {
    let map = holed_map();
    let dir = tempfile::tempdir().unwrap();
    write_tileset(&map, dir.path(), &options(64, 16)).unwrap();
    // Level 1 (stride 4), tile (1, 0): samples 256.. along x, 0.. along z.
    let path = dir.path().join("1/1/0.tif");
    let tile = Heightmap::load(&HeightSource::Image(path.clone()), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // 65² samples and the apron around them (the neighbours' next row and column).
    assert_eq!(tile.data_size(), (67, 67));
    assert_eq!(tile.spacing_m(), DVec2::new(8.0, 12.0), "spacing × stride");
    for (i, j) in [(0u32, 0u32), (10, 20), (11, 49), (64, 64)] {
        assert_eq!(
            tile.get(i + 1, j + 1),
            map.get(256 + 4 * i, 4 * j),
            "sample ({i}, {j})"
        );
    }
    assert_eq!(
        tile.get(0, 5),
        map.get(256 - 4, 16),
        "the apron to the west"
    );
    assert_eq!(
        tile.get(5, 0),
        None,
        "the apron above the grid's first row is null"
    );
}

#[test]
fn an_upsampled_set_equals_the_set_of_the_upsampled_map() {
    let dem = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/terrain/jacksboro_fault_dem_403x344.png");
    let source = Heightmap::load(&HeightSource::Image(dem), &LoadOptions::default()).unwrap();
    let params = DetailParams {
        side: 1025,
        seed: 7,
        ..DetailParams::default()
    };
    let (streamed, held) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let on_demand = DetailSampler::new(&source, &params);
    write_tileset(&on_demand, streamed.path(), &options(128, 32)).unwrap();
    let whole = upsample_with_detail(&source, &params).unwrap();
    write_tileset(&whole, held.path(), &options(128, 32)).unwrap();
    let (a, b) = (files(streamed.path()), files(held.path()));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the same files"
    );
    for (name, bytes) in &a {
        if name.as_os_str() != "tileset.json" {
            assert!(bytes == &b[name], "{}: the same bytes", name.display());
        }
    }
    assert!(a.len() > 20, "tiles at every level ({} files)", a.len());
}

#[test]
fn an_interrupted_run_is_refused_when_read_and_resumes_to_the_same_set() {
    let map = holed_map();
    let (resumed, fresh) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    // 16-cell patches on 513²: bands of 256 rows, two of them.
    let first = write_tileset(
        &map,
        resumed.path(),
        &TileOptions {
            max_bands: Some(1),
            ..options(64, 16)
        },
    )
    .unwrap();
    assert!(first.index.is_none());
    assert_eq!((first.bands_done, first.bands), (1, 2));
    assert!(
        first.tiles_written > 0,
        "the first band's finest tiles are written"
    );
    let err = TileSet::open(resumed.path()).unwrap_err().to_string();
    assert!(err.contains("unfinished"), "{err}");
    // Other data into the unfinished folder is refused.
    let other = DetailSampler::new(&map, &DetailParams::default());
    let err = write_tileset(&other, resumed.path(), &options(64, 16))
        .unwrap_err()
        .to_string();
    assert!(err.contains("unfinished tile set of other data"), "{err}");
    let second = write_tileset(&map, resumed.path(), &options(64, 16)).unwrap();
    assert!(second.index.is_some());
    assert_eq!(second.tiles_kept, first.tiles_written);
    write_tileset(&map, fresh.path(), &options(64, 16)).unwrap();
    assert_eq!(files(resumed.path()), files(fresh.path()));
}

#[test]
fn folders_are_not_overwritten_unasked() {
    let map = holed_map();
    let dir = tempfile::tempdir().unwrap();
    write_tileset(&map, dir.path(), &options(64, 16)).unwrap();
    let err = write_tileset(&map, dir.path(), &options(64, 16))
        .unwrap_err()
        .to_string();
    assert!(err.contains("already holds a finished tile set"), "{err}");
    let replaced = write_tileset(
        &map,
        dir.path(),
        &TileOptions {
            overwrite: true,
            ..options(128, 16)
        },
    )
    .unwrap();
    assert_eq!(replaced.tiles_kept, 0);
    let set = TileSet::open(dir.path()).unwrap();
    assert_eq!(set.layout.tile_cells, 128);
    assert!(
        !dir.path().join("3").exists(),
        "the old set's finer level is gone"
    );

    let foreign = tempfile::tempdir().unwrap();
    std::fs::write(foreign.path().join("notes.txt"), "mine").unwrap();
    let err = write_tileset(&map, foreign.path(), &options(64, 16))
        .unwrap_err()
        .to_string();
    assert!(err.contains("holds no tile set"), "{err}");
    assert_eq!(
        std::fs::read_to_string(foreign.path().join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn a_damaged_set_is_refused_naming_the_file() {
    let map = holed_map();
    let dir = tempfile::tempdir().unwrap();
    write_tileset(&map, dir.path(), &options(64, 16)).unwrap();
    let nodes = dir.path().join("nodes.bin");
    let bytes = std::fs::read(&nodes).unwrap();
    std::fs::write(&nodes, &bytes[..bytes.len() - 12]).unwrap();
    let err = TileSet::open(dir.path()).unwrap_err().to_string();
    assert!(err.contains("nodes.bin") && err.contains("nodes"), "{err}");
    std::fs::write(&nodes, &bytes).unwrap();
    let set = TileSet::open(dir.path()).unwrap();
    std::fs::write(dir.path().join("0/0/0.tif"), b"not a tiff").unwrap();
    let id = heritage_lod::terrain::tiles::TileId {
        level: 0,
        x: 0,
        y: 0,
    };
    let err = format!("{:#}", set.read_tile(id).unwrap_err());
    assert!(err.contains("0.tif"), "{err}");
    let empty = tempfile::tempdir().unwrap();
    let err = TileSet::open(empty.path()).unwrap_err().to_string();
    assert!(err.contains("not a tile set"), "{err}");
}

#[test]
fn a_level_assembles_into_the_map_it_was_cut_from() {
    let map = holed_map();
    let dir = tempfile::tempdir().unwrap();
    write_tileset(&map, dir.path(), &options(64, 16)).unwrap();
    let set = TileSet::open(dir.path()).unwrap();
    assert_eq!(
        set.finest_level_within(1 << 20),
        3,
        "513² fits a 2^20 budget"
    );
    assert_eq!(
        set.finest_level_within(300 * 300),
        2,
        "257² does, 513² does not"
    );
    let finest = set.assemble_level(3).unwrap();
    assert_eq!(finest.data_size(), map.data_size());
    assert_eq!(
        (finest.spacing_m(), finest.origin_m()),
        (map.spacing_m(), map.origin_m())
    );
    let same = finest
        .raw_heights()
        .iter()
        .zip(map.raw_heights())
        .all(|(a, b)| a == b || (a.is_nan() && b.is_nan()));
    assert!(same, "the finest level is the original, sample for sample");
    let coarse = set.assemble_level(1).unwrap();
    assert_eq!(coarse.data_size(), (75, 50));
    assert_eq!(coarse.spacing_m(), map.spacing_m() * 4.0);
    for (x, z) in [(0u32, 0u32), (74, 49), (30, 20), (1, 47)] {
        assert_eq!(coarse.get(x, z), map.get(4 * x, 4 * z), "sample ({x}, {z})");
    }
    assert!(
        coarse
            .load_report()
            .iter()
            .any(|l| l.contains("level 1 of 0–3 (stride 4)")),
        "{:?}",
        coarse.load_report()
    );
}

/// A scene on a tile set finer than the level the CPU holds whole (8193 samples wide: held at
/// 2049): its trees stand on the full-resolution surface, not on the held level, and a building
/// that would level its site is refused (a streamed set's ground cannot be edited).
#[test]
fn objects_on_a_tile_set_stand_on_its_full_resolution_surface() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (8193u32, 65u32);
    let samples: Vec<f32> = (0..w * h)
        .map(|i| {
            let (x, z) = (f64::from(i % w), f64::from(i / w));
            (100.0 + 20.0 * (x * 0.9).sin() + 8.0 * (z * 0.7).cos()) as f32
        })
        .collect();
    let spec = HeightmapSpec {
        spacing_m: DVec2::splat(1.0),
        ..HeightmapSpec::default()
    };
    let map = Heightmap::from_samples(Path::new("strip"), w, h, &samples, &spec).unwrap();
    let set = dir.path().join("set");
    let options = TileOptions {
        tile_cells: 64,
        ..TileOptions::default()
    };
    write_tileset(&map, &set, &options).unwrap();
    let scene_text = |building: &str| {
        format!(
            "[terrain]\ntiles = {:?}\n\n[[forest]]\nprocedural = {{ kind = \"broadleaf\", seed = 3, triangles = 500 }}\ncount = 40\nseed = 5\ncentre_m = [2000.0, 32.0]\nradius_m = 30.0\nmax_slope_deg = 89.0\nmin_spacing_m = 1.0\n{building}",
            set.display().to_string()
        )
    };
    let house = std::fs::canonicalize("assets/models/FZK-Haus.glb").unwrap();
    let building = |level: bool| {
        format!(
            "\n[[building]]\nmodel = {house:?}\nground_m = [1000.0, 30.0]\nlevel_site = {level}\n"
        )
    };
    let file = dir.path().join("on-tiles.toml");
    std::fs::write(&file, scene_text(&building(false))).unwrap();
    let scene = heritage_lod::scene::load_scene(&file).unwrap_or_else(|e| panic!("{e}"));
    let held = &scene.terrain.heightmap;
    assert!(held.side() < 8193, "the CPU holds a coarser level");
    assert!(scene.terrain.stream.is_some());
    assert_eq!(scene.objects.trees.len(), 40);
    assert_eq!(scene.objects.buildings.len(), 1);
    let mut off_held = 0.0f64;
    for tree in &scene.objects.trees {
        let p = tree.position_m;
        let exact = map.height_at_world(p.x, p.z).unwrap();
        assert!(
            (p.y - exact).abs() < 1e-3,
            "a tree at ({:.1}, {:.1}) stands at {:.3} m, the surface is at {exact:.3}",
            p.x,
            p.z,
            p.y
        );
        off_held = off_held.max((held.height_at_world(p.x, p.z).unwrap() - exact).abs());
    }
    assert!(
        off_held > 1.0,
        "the held level is this far off: {off_held} m"
    );

    std::fs::write(&file, scene_text(&building(true))).unwrap();
    let e = heritage_lod::scene::load_scene(&file)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("level_site") && e.contains("on-tiles.toml"),
        "{e}"
    );
}

/// A tile's normals, computed from its samples and apron alone, are the whole map's at every
/// sample of the finest level, its border included (without the apron they were one-sided there).
#[test]
fn tile_normals_across_their_border_are_the_whole_maps() {
    use heritage_lod::terrain::normals::{normal_at, pack_normal};
    let map = holed_map();
    let dir = tempfile::tempdir().unwrap();
    write_tileset(&map, dir.path(), &options(64, 16)).unwrap();
    let set = TileSet::open(dir.path()).unwrap();
    let finest = set.layout.levels() - 1;
    let mut compared = 0;
    for id in set.layout.tiles(finest) {
        let Some(tile) = set.read_tile_with_apron(id).unwrap() else {
            continue;
        };
        let normals = TileGrid::new(&set.layout, id, map.spacing_m(), &tile).packed_normals();
        let (x0, z0) = set.layout.origin_sample(id);
        for j in 0..65u32 {
            for i in 0..65u32 {
                let (x, z) = (x0 + i, z0 + j);
                if map.get(x, z).is_none() {
                    continue;
                }
                let want = pack_normal(normal_at(&map, x, z), 0.0);
                assert_eq!(
                    normals[(j * 65 + i) as usize],
                    want,
                    "{id:?} sample ({i}, {j})"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 60_000, "{compared}");
}
