//! Heightmap ingest: padding, null samples, value mapping, file formats and errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use heritage_lod::terrain::heightmap::{
    padded_side, HeightSource, Heightmap, HeightmapError, HeightmapSpec, RawFormat,
};

fn spec() -> HeightmapSpec {
    HeightmapSpec::default()
}

#[test]
fn pads_to_the_smallest_power_of_two_plus_one_with_nulls() {
    for (w, h, side) in [
        (1, 1, 2),
        (2, 2, 2),
        (3, 3, 3),
        (5, 5, 5),
        (6, 9, 9),
        (513, 513, 513),
        (1000, 700, 1025),
    ] {
        assert_eq!(padded_side(w, h), side, "{w}x{h}");
        let map = common::synthetic(w, h, 1.0, |x, z| (x + 2 * z) as f32);
        assert_eq!(map.side(), side as u32, "{w}x{h}");
        assert_eq!(map.data_size(), (w, h));
        for z in 0..side as u32 {
            for x in 0..side as u32 {
                let inside = x < w && z < h;
                assert_eq!(map.get(x, z).is_some(), inside, "{w}x{h} at ({x},{z})");
                if inside {
                    assert_eq!(map.get(x, z), Some((x + 2 * z) as f32));
                }
            }
        }
        assert_eq!(map.null_count(), side * side - u64::from(w) * u64::from(h));
    }
}

#[test]
fn non_finite_samples_are_null_and_do_not_enter_bounds() {
    let values = [
        1.0,
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        5.0,
        3.0,
        2.0,
        4.0,
        9.0,
    ];
    let map = Heightmap::from_samples(Path::new("t"), 3, 3, &values, &spec()).unwrap();
    assert_eq!(map.get(1, 0), None);
    assert_eq!(map.get(2, 0), None);
    assert_eq!(map.get(0, 1), None);
    assert_eq!(map.get(1, 1), Some(5.0));
    assert_eq!(map.height_range_m(), (1.0, 9.0));
    assert_eq!(map.null_count(), 3);
}

#[test]
fn vertical_scale_and_offset_apply_to_raw_values() {
    let s = HeightmapSpec {
        vertical_scale: 0.5,
        vertical_offset_m: -100.0,
        ..spec()
    };
    let map = Heightmap::from_samples(Path::new("t"), 2, 1, &[0.0, 1000.0], &s).unwrap();
    assert_eq!(map.get(0, 0), Some(-100.0));
    assert_eq!(map.get(1, 0), Some(400.0));
}

#[test]
fn eight_and_sixteen_bit_pngs_map_raw_values_the_same_way() {
    let dir = tempfile::tempdir().unwrap();
    let p8 = dir.path().join("h8.png");
    let p16 = dir.path().join("h16.png");
    let raw: Vec<u8> = (0..12).map(|i| (i * 20) as u8).collect();
    image::GrayImage::from_raw(4, 3, raw.clone())
        .unwrap()
        .save(&p8)
        .unwrap();
    let raw16: Vec<u16> = raw.iter().map(|v| u16::from(*v)).collect();
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(4, 3, raw16)
        .unwrap()
        .save(&p16)
        .unwrap();
    let big: Vec<u16> = vec![0, 65535];
    let p16b = dir.path().join("h16b.png");
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(2, 1, big)
        .unwrap()
        .save(&p16b)
        .unwrap();
    let s = HeightmapSpec {
        vertical_scale: 2.0,
        ..spec()
    };
    let m8 = Heightmap::load(&HeightSource::Image(p8), &s.into()).unwrap();
    let m16 = Heightmap::load(&HeightSource::Image(p16), &s.into()).unwrap();
    for z in 0..3 {
        for x in 0..4 {
            let expected = 2.0 * f32::from(raw[(z * 4 + x) as usize]);
            assert_eq!(m8.get(x, z), Some(expected));
            assert_eq!(m16.get(x, z), Some(expected));
        }
    }
    let m16b = Heightmap::load(&HeightSource::Image(p16b), &s.into()).unwrap();
    assert_eq!(
        m16b.get(1, 0),
        Some(131070.0),
        "16-bit values are not truncated to 8 bits"
    );
}

#[test]
fn tiff_16_bit_and_float_with_nodata() {
    use tiff::encoder::{colortype, TiffEncoder};
    let dir = tempfile::tempdir().unwrap();
    let p16 = dir.path().join("h16.tif");
    let mut enc = TiffEncoder::new(std::fs::File::create(&p16).unwrap()).unwrap();
    enc.write_image::<colortype::Gray16>(3, 2, &[0, 1, 2, 300, 400, 65535])
        .unwrap();
    let m = Heightmap::load(&HeightSource::Image(p16), &spec().into()).unwrap();
    assert_eq!(m.get(2, 1), Some(65535.0));
    assert_eq!(m.side(), 3);

    let pf = dir.path().join("hf.tiff");
    let mut enc = TiffEncoder::new(std::fs::File::create(&pf).unwrap()).unwrap();
    let mut image = enc.new_image::<colortype::Gray32Float>(3, 2).unwrap();
    image
        .encoder()
        .write_tag(tiff::tags::Tag::GdalNodata, "-9999")
        .unwrap();
    image
        .write_data(&[-10994.5, 8848.9, f32::NAN, -9999.0, 0.25, 1.0])
        .unwrap();
    let m = Heightmap::load(&HeightSource::Image(pf), &spec().into()).unwrap();
    assert_eq!(m.get(0, 0), Some(-10994.5));
    assert_eq!(m.get(1, 0), Some(8848.9));
    assert_eq!(m.get(2, 0), None, "NaN is null");
    assert_eq!(m.get(0, 1), None, "GDAL nodata is null");
    assert_eq!(m.height_range_m(), (-10994.5, 8848.9));
}

#[test]
fn raw_files_load_and_wrong_sizes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("h.r32");
    let values: Vec<u8> = [1.5f32, 2.5, 3.5, 4.5, 5.5, 6.5]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    std::fs::write(&p, &values).unwrap();
    let ok = HeightSource::Raw {
        path: p.clone(),
        format: RawFormat::F32,
        width: 3,
        height: 2,
    };
    let m = Heightmap::load(&ok, &spec().into()).unwrap();
    assert_eq!(m.get(2, 1), Some(6.5));
    let bad = HeightSource::Raw {
        path: p.clone(),
        format: RawFormat::F32,
        width: 4,
        height: 2,
    };
    let err = Heightmap::load(&bad, &spec().into()).unwrap_err();
    assert!(
        matches!(
            err,
            HeightmapError::RawSize {
                expected: 32,
                actual: 24,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("h.r32"), "{err}");

    let p16 = dir.path().join("h.r16");
    std::fs::write(&p16, [0x10, 0x27, 0xff, 0xff]).unwrap();
    let m = Heightmap::load(
        &HeightSource::Raw {
            path: p16,
            format: RawFormat::U16,
            width: 2,
            height: 1,
        },
        &spec().into(),
    )
    .unwrap();
    assert_eq!(m.get(0, 0), Some(10000.0));
    assert_eq!(m.get(1, 0), Some(65535.0));
}

#[test]
fn colour_truncated_and_oversized_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let rgb = dir.path().join("colour.png");
    image::RgbImage::new(4, 4).save(&rgb).unwrap();
    let err = Heightmap::load(&HeightSource::Image(rgb), &spec().into()).unwrap_err();
    assert!(matches!(err, HeightmapError::NotGrayscale { .. }), "{err}");
    assert!(err.to_string().contains("colour.png"), "{err}");

    let good = dir.path().join("good.png");
    image::GrayImage::new(64, 64).save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.png");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = Heightmap::load(&HeightSource::Image(cut), &spec().into()).unwrap_err();
    assert!(matches!(err, HeightmapError::Decode { .. }), "{err}");
    assert!(err.to_string().contains("cut.png"), "{err}");

    let small_budget = HeightmapSpec {
        max_samples: 1000,
        ..spec()
    };
    let err = Heightmap::load(&HeightSource::Image(good), &small_budget.into()).unwrap_err();
    assert!(
        matches!(
            err,
            HeightmapError::TooLarge {
                side: 65,
                samples: 4225,
                ..
            }
        ),
        "{err}"
    );

    let err = Heightmap::from_samples(Path::new("empty"), 0, 0, &[], &spec()).unwrap_err();
    assert!(matches!(err, HeightmapError::Empty { .. }), "{err}");
}

#[test]
fn the_bundled_dem_loads_with_its_sidecar() {
    let terrain = common::default_terrain();
    let map = &terrain.heightmap;
    assert_eq!(map.data_size(), (403, 344));
    assert_eq!(map.side(), 513);
    assert_eq!(map.height_range_m(), (236.0, 1076.0));
    assert_eq!(map.spacing_m(), glam::DVec2::new(74.4, 92.6));
    assert_eq!(map.null_count(), 513 * 513 - 403 * 344);
}
