//! Any bytes as a heightmap file (PNG, TIFF or raw f32/u16, chosen by the first byte): the loader
//! returns a map or an error, never panics, and a map's bounds hold no NaN.
#![no_main]

use heritage_lod::terrain::heightmap::{HeightSource, Heightmap, HeightmapSpec, RawFormat};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, bytes)) = data.split_first() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("heritage-lod-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let spec = HeightmapSpec {
        // Keep the fuzzer's maps small: the budget check itself is under test.
        max_samples: 1 << 20,
        ..HeightmapSpec::default()
    };
    let (name, source) = match kind % 4 {
        0 => ("map.png", None),
        1 => ("map.tif", None),
        k => {
            let width = u32::from(bytes.first().copied().unwrap_or(1));
            let height = u32::from(bytes.get(1).copied().unwrap_or(1));
            let format = if k == 2 {
                RawFormat::F32
            } else {
                RawFormat::U16
            };
            ("map.raw", Some((format, width, height)))
        }
    };
    let path = dir.join(name);
    if std::fs::write(&path, bytes).is_err() {
        return;
    }
    let source = match source {
        None => HeightSource::Image(path),
        Some((format, width, height)) => HeightSource::Raw {
            path,
            format,
            width,
            height,
        },
    };
    if let Ok(map) = Heightmap::load(&source, &spec) {
        let (lo, hi) = map.height_range_m();
        assert!(!lo.is_nan() && !hi.is_nan());
        let terrain = heritage_lod::terrain::Terrain::new(map, "fuzz");
        assert!(terrain.full_resolution_triangles() < 1 << 40);
    }
});
