//! Criterion benches of the CPU terrain stages: pyramid build and per-frame selection.
//! Input: the bundled real DEM, bilinearly up-sampled (no synthetic detail) to the bench size.

use criterion::{criterion_group, criterion_main, Criterion};
use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::terrain::heightmap::Heightmap;
use heritage_lod::terrain::pyramid::Pyramid;
use heritage_lod::terrain::resample::bilinear_upsample;
use heritage_lod::terrain::select::{select, SelectParams};
use heritage_lod::terrain::Terrain;

fn upsampled_dem(side: u32) -> Heightmap {
    let scene = heritage_lod::scene::load_scene(&heritage_lod::scene::real_dem_scene_path())
        .expect("bundled scene");
    bilinear_upsample(&scene.terrain.heightmap, side).expect("valid map")
}

fn benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("pyramid_build");
    group.sample_size(10);
    for side in [1025u32, 4097] {
        let map = upsampled_dem(side);
        group.bench_function(format!("{side}x{side}"), |b| {
            b.iter(|| Pyramid::build(&map))
        });
    }
    group.finish();

    let mut terrain = Terrain::new(upsampled_dem(4097), "DEM up-sampled to 4097²");
    let ext = terrain.heightmap.data_extent_m();
    let (_, hi) = terrain.heightmap.height_range_m();
    let camera = Camera::new(
        DVec3::new(0.3 * ext.x, f64::from(hi) + 150.0, 0.7 * ext.y),
        45.0,
        -12.0,
        (1280, 720),
    );
    // 32-cell patches (a GPU's), then 8 (a CPU rasteriser's: about seven times the nodes).
    for patch in [32, 8] {
        terrain.use_patch_cells(patch);
        c.bench_function(&format!("select_4097_tau1_1280x720_patch{patch}"), |b| {
            b.iter(|| {
                select(
                    &terrain.pyramid,
                    &terrain.heightmap,
                    &camera,
                    &SelectParams::default(),
                )
            })
        });
    }
}

criterion_group!(terrain_benches, benches);
criterion_main!(terrain_benches);
