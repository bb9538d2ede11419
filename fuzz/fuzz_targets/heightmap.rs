//! Any bytes as a heightmap file (PNG, TIFF, SRTM .hgt, Esri ASCII grid, Terrarium PNG or raw
//! f32/u16, chosen by the first byte): the loader returns a map or an error, never panics, and a
//! map's bounds hold no NaN.
#![no_main]

use heritage_lod::terrain::heightmap::{
    HeightSource, Heightmap, LoadOptions, RawFormat, RgbEncoding,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, bytes)) = data.split_first() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("heritage-lod-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let options = LoadOptions {
        // Keep the fuzzer's maps small: the budget check itself is under test.
        max_samples: 1 << 20,
        ..LoadOptions::default()
    };
    let name = ["map.png", "map.tif", "N45E010.hgt", "map.asc", "tile.png", "map.raw", "map.raw"];
    let kind = usize::from(kind) % name.len();
    let path = dir.join(name[kind]);
    if std::fs::write(&path, bytes).is_err() {
        return;
    }
    let source = match kind {
        4 => HeightSource::Encoded {
            path,
            encoding: RgbEncoding::Terrarium,
        },
        5 | 6 => HeightSource::Raw {
            path,
            format: if kind == 5 { RawFormat::F32 } else { RawFormat::U16 },
            width: u32::from(bytes.first().copied().unwrap_or(1)),
            height: u32::from(bytes.get(1).copied().unwrap_or(1)),
        },
        _ => HeightSource::Image(path),
    };
    if let Ok(map) = Heightmap::load(&source, &options) {
        let (lo, hi) = map.height_range_m();
        assert!(!lo.is_nan() && !hi.is_nan());
        let terrain = heritage_lod::terrain::Terrain::new(map, "fuzz");
        assert!(terrain.full_resolution_triangles() < 1 << 40);
    }
});
