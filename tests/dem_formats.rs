//! Elevation files as users have them: GeoTIFF (every sample type, compression, predictor, strips
//! and tiles, BigTIFF, georeference and units), SRTM .hgt, Esri ASCII grids, Terrarium and
//! Terrain-RGB PNGs, and the two real lidar GeoTIFFs as their publisher ships them.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod dem_support;

use std::path::Path;

use dem_support::{
    geokeys, nodata, pixel_scale, tiepoint, write, Compression, Layout, SampleType, Value,
    GEOGRAPHIC_TYPE, MODEL_TYPE, PROJECTED_CS, PROJ_LINEAR_UNITS, RASTER_TYPE,
};
use glam::DVec2;
use heritage_lod::terrain::dem::ellipsoid::{cell_size_m, meridian_arc_m, parallel_radius_m};
use heritage_lod::terrain::heightmap::{
    HeightSource, Heightmap, HeightmapError, LoadOptions, RgbEncoding,
};

fn load(path: &Path) -> Result<Heightmap, HeightmapError> {
    Heightmap::load(
        &HeightSource::Image(path.to_path_buf()),
        &LoadOptions::default(),
    )
}

/// A value in the type's range at (x, y), exactly representable as f32.
fn pattern(sample: SampleType, x: u32, y: u32) -> f64 {
    let i = f64::from(x * 7 + y * 13);
    match sample {
        SampleType::U8 => i % 256.0,
        SampleType::I8 => i % 256.0 - 128.0,
        SampleType::U16 => (i * 97.0) % 65536.0,
        SampleType::I16 => (i * 97.0) % 65536.0 - 32767.0,
        SampleType::U32 => i * 40_000.0,
        SampleType::I32 => i * 40_000.0 - 8_000_000.0,
        SampleType::F32 | SampleType::F64 => i * 0.25 - 400.0,
    }
}

fn utm_tags() -> Vec<(u16, Value)> {
    vec![
        geokeys(&[
            (MODEL_TYPE, 1),
            (RASTER_TYPE, 1),
            (PROJECTED_CS, 26915),
            (PROJ_LINEAR_UNITS, 9001),
        ]),
        pixel_scale(2.0, 3.0),
        tiepoint(500_000.0, 4_000_000.0),
    ]
}

#[test]
fn every_sample_type_compression_predictor_and_layout_reads_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (37u32, 21u32);
    let mut files = 0;
    for sample in SampleType::ALL {
        let values: Vec<f64> = (0..w * h).map(|i| pattern(sample, i % w, i / w)).collect();
        let predictors = [1, if sample.is_float() { 3 } else { 2 }];
        for compression in Compression::ALL {
            for predictor in predictors {
                for tile in [None, Some((16, 16))] {
                    for big_tiff in [false, true] {
                        let layout = Layout {
                            compression,
                            predictor,
                            tile,
                            rows_per_strip: 4,
                            big_tiff,
                        };
                        let path = dir.path().join(format!("dem-{files}.tif"));
                        write(&path, w, h, &values, sample, &layout, &utm_tags());
                        let what = format!("{sample:?} {layout:?}");
                        let map = load(&path).unwrap_or_else(|e| panic!("{what}: {e}"));
                        assert_eq!(map.data_size(), (w, h), "{what}");
                        assert_eq!(map.spacing_m(), DVec2::new(2.0, 3.0), "{what}");
                        for (x, y) in [(0, 0), (36, 0), (5, 7), (36, 20), (17, 16)] {
                            assert_eq!(
                                map.get(x, y),
                                Some(pattern(sample, x, y) as f32),
                                "{what} at ({x}, {y})"
                            );
                        }
                        files += 1;
                    }
                }
            }
        }
    }
    assert_eq!(files, 8 * 4 * 2 * 2 * 2);
}

#[test]
fn large_lzw_tiles_with_partial_edge_tiles_read_exactly() {
    // Tiles bigger than the decoder's 32 KiB read buffer, and edge tiles mostly padding.
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (600u32, 300u32);
    for (sample, predictor) in [
        (SampleType::F32, 3),
        (SampleType::U16, 2),
        (SampleType::F64, 1),
    ] {
        let values: Vec<f64> = (0..w * h)
            .map(|i| {
                let (x, y) = (f64::from(i % w), f64::from(i / w));
                (300.0 + 40.0 * (x * 0.05).sin() * (y * 0.03).cos() + (x * 13.0 + y * 7.0) % 11.0)
                    .round()
            })
            .collect();
        let layout = Layout {
            compression: Compression::Lzw,
            predictor,
            tile: Some((256, 256)),
            rows_per_strip: 1,
            big_tiff: false,
        };
        let path = dir.path().join("large.tif");
        write(&path, w, h, &values, sample, &layout, &utm_tags());
        let map = load(&path).unwrap_or_else(|e| panic!("{sample:?}: {e}"));
        for (x, y) in [
            (0, 0),
            (599, 0),
            (255, 255),
            (256, 256),
            (599, 299),
            (300, 150),
            (511, 298),
        ] {
            assert_eq!(
                map.get(x, y),
                Some(values[(y * w + x) as usize] as f32),
                "{sample:?} ({x}, {y})"
            );
        }
    }
}

#[test]
fn the_georeference_describes_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("utm.tif");
    write(
        &path,
        4,
        3,
        &[1.0; 12],
        SampleType::F32,
        &Layout::default(),
        &utm_tags(),
    );
    let map = load(&path).unwrap();
    let p = map.provenance();
    let g = p.georef.unwrap();
    assert_eq!(
        g.sample0,
        DVec2::new(500_001.0, 3_999_998.5),
        "PixelIsArea: the centre of the first cell"
    );
    assert_eq!(p.info.format, "GeoTIFF");
    assert!(
        p.spacing_from.contains("EPSG:26915 (projected, metre)"),
        "{}",
        p.spacing_from
    );
    assert!(
        map.summary().contains("spacing 2.000 × 3.000 m"),
        "{}",
        map.summary()
    );
}

#[test]
fn feet_are_converted_and_explicit_spacing_still_wins() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("feet.tif");
    let tags = vec![
        geokeys(&[
            (MODEL_TYPE, 1),
            (PROJECTED_CS, 2227),
            (PROJ_LINEAR_UNITS, 9002),
        ]),
        pixel_scale(10.0, 10.0),
        tiepoint(6_000_000.0, 2_000_000.0),
    ];
    write(
        &path,
        3,
        3,
        &[5.0; 9],
        SampleType::F32,
        &Layout::default(),
        &tags,
    );
    let map = load(&path).unwrap();
    assert!(
        (map.spacing_m() - DVec2::splat(3.048)).abs().max_element() < 1e-12,
        "{:?}",
        map.spacing_m()
    );
    let notes = map.provenance().notes.join("\n");
    assert!(
        notes.contains("heights read as metres"),
        "the unstated height unit is said: {notes}"
    );
    let given = Heightmap::load(
        &HeightSource::Image(path.clone()),
        &LoadOptions {
            spacing_m: Some(DVec2::splat(7.0)),
            vertical_scale: Some(0.3048),
            ..LoadOptions::default()
        },
    )
    .unwrap();
    assert_eq!(given.spacing_m(), DVec2::splat(7.0));
    assert!((given.get(1, 1).unwrap() - 1.524).abs() < 1e-6);
}

#[test]
fn int16_voids_and_gdal_nodata_are_null_samples() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("srtm.tif");
    let values = [100.0, -32768.0, 300.0, 400.0, 500.0, -32768.0];
    let mut tags = utm_tags();
    tags.push(nodata("-32768"));
    write(
        &path,
        3,
        2,
        &values,
        SampleType::I16,
        &Layout::default(),
        &tags,
    );
    let map = load(&path).unwrap();
    assert_eq!(map.get(0, 0), Some(100.0));
    assert_eq!(map.get(1, 0), None);
    assert_eq!(map.get(2, 1), None);
    assert_eq!(map.provenance().info.null_samples, 2);
    assert_eq!(map.provenance().info.nodata, Some(-32768.0));
    // Padding (3×2 → 3×3) plus the two voids.
    assert_eq!(map.null_count(), 3 + 2);
}

/// Vincenty's inverse formula on WGS84: the geodesic distance between two points, metres.
fn vincenty_m(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    let (a, f) = (6_378_137.0f64, 1.0 / 298.257_223_563);
    let b = a * (1.0 - f);
    let u1 = ((1.0 - f) * lat1.to_radians().tan()).atan();
    let u2 = ((1.0 - f) * lat2.to_radians().tan()).atan();
    let l = (lon2 - lon1).to_radians();
    let mut lambda = l;
    for _ in 0..200 {
        let (sl, cl) = lambda.sin_cos();
        let sin_sigma = ((u2.cos() * sl).powi(2)
            + (u1.cos() * u2.sin() - u1.sin() * u2.cos() * cl).powi(2))
        .sqrt();
        let cos_sigma = u1.sin() * u2.sin() + u1.cos() * u2.cos() * cl;
        let sigma = sin_sigma.atan2(cos_sigma);
        let sin_alpha = u1.cos() * u2.cos() * sl / sin_sigma;
        let cos2_alpha = 1.0 - sin_alpha * sin_alpha;
        let cos_2sm = if cos2_alpha == 0.0 {
            0.0
        } else {
            cos_sigma - 2.0 * u1.sin() * u2.sin() / cos2_alpha
        };
        let c = f / 16.0 * cos2_alpha * (4.0 + f * (4.0 - 3.0 * cos2_alpha));
        let next = l
            + (1.0 - c)
                * f
                * sin_alpha
                * (sigma
                    + c * sin_sigma * (cos_2sm + c * cos_sigma * (-1.0 + 2.0 * cos_2sm * cos_2sm)));
        let done = (next - lambda).abs() < 1e-13;
        lambda = next;
        if done {
            let u_sq = cos2_alpha * (a * a - b * b) / (b * b);
            let big_a =
                1.0 + u_sq / 16384.0 * (4096.0 + u_sq * (-768.0 + u_sq * (320.0 - 175.0 * u_sq)));
            let big_b = u_sq / 1024.0 * (256.0 + u_sq * (-128.0 + u_sq * (74.0 - 47.0 * u_sq)));
            let ds = big_b
                * sin_sigma
                * (cos_2sm
                    + big_b / 4.0
                        * (cos_sigma * (-1.0 + 2.0 * cos_2sm * cos_2sm)
                            - big_b / 6.0
                                * cos_2sm
                                * (-3.0 + 4.0 * sin_sigma * sin_sigma)
                                * (-3.0 + 4.0 * cos_2sm * cos_2sm)));
            return b * big_a * (sigma - ds);
        }
    }
    panic!("Vincenty did not converge");
}

#[test]
fn geographic_cell_sizes_match_geodesic_distances() {
    for cell in [1.0 / 3600.0, 3.0 / 3600.0, 1.0 / 120.0] {
        for lat in [0.0, 45.0, 60.0, 80.0] {
            let (east, north) = cell_size_m(lat, cell, cell);
            let geo_east = vincenty_m(lat, 10.0, lat, 10.0 + cell);
            let geo_north = vincenty_m(lat - cell / 2.0, 10.0, lat + cell / 2.0, 10.0);
            assert!(
                (east / geo_east - 1.0).abs() < 1e-3,
                "east at {lat}°: {east} vs {geo_east}"
            );
            assert!(
                (north / geo_north - 1.0).abs() < 1e-3,
                "north at {lat}°: {north} vs {geo_north}"
            );
        }
    }
}

/// A geographic grid of `side`² samples from (lon0, lat0 + 1°) south-east, 1° across, with `height`.
fn geographic_tiff(path: &Path, side: u32, lon0: f64, lat0: f64, height: impl Fn(f64, f64) -> f64) {
    let step = 1.0 / f64::from(side - 1);
    let values: Vec<f64> = (0..side * side)
        .map(|i| {
            height(
                lon0 + f64::from(i % side) * step,
                lat0 + 1.0 - f64::from(i / side) * step,
            )
        })
        .collect();
    let tags = vec![
        geokeys(&[(MODEL_TYPE, 2), (RASTER_TYPE, 2), (GEOGRAPHIC_TYPE, 4326)]),
        pixel_scale(step, step),
        tiepoint(lon0, lat0 + 1.0),
    ];
    write(
        path,
        side,
        side,
        &values,
        SampleType::F32,
        &Layout::default(),
        &tags,
    );
}

/// The latitude `s` metres south of `north_deg` along the meridian (bisection).
fn latitude_at_arc(north_deg: f64, s: f64) -> f64 {
    let (mut lo, mut hi) = (north_deg - 2.0, north_deg);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if meridian_arc_m(north_deg) - meridian_arc_m(mid) > s {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn a_geographic_grid_is_reprojected_with_each_row_at_its_true_length() {
    let dir = tempfile::tempdir().unwrap();
    for lat0 in [0.0, 45.0, 60.0] {
        let path = dir.path().join(format!("geo-{lat0}.tif"));
        let side = 121;
        // Heights that record latitude, so a row's latitude can be read back.
        geographic_tiff(&path, side, 10.0, lat0, |_, lat| 1000.0 * (lat - lat0));
        let map = load(&path).unwrap();
        let step = 1.0 / f64::from(side - 1);
        let mid = lat0 + 0.5;
        let dx = parallel_radius_m(mid) * step.to_radians();
        let dz = (meridian_arc_m(lat0 + 1.0) - meridian_arc_m(lat0)) / f64::from(side - 1);
        assert!(
            (map.spacing_m().x / dx - 1.0).abs() < 1e-9,
            "{lat0}: {:?}",
            map.spacing_m()
        );
        assert!(
            (map.spacing_m().y / dz - 1.0).abs() < 1e-9,
            "{lat0}: {:?}",
            map.spacing_m()
        );
        let (w, h) = map.data_size();
        assert_eq!(h, side);
        // Each row's data covers its parallel's true length (1° of longitude there).
        for row in [0, side - 1] {
            let lat = lat0 + 1.0 - f64::from(row) * step;
            let cells = (0..w).filter(|&x| map.get(x, row).is_some()).count() as f64 - 1.0;
            let metres = cells * map.spacing_m().x;
            let truth = parallel_radius_m(lat) * 1f64.to_radians();
            assert!(
                (metres - truth).abs() <= 2.0 * map.spacing_m().x,
                "{lat0} row {row}: {metres} m vs {truth} m"
            );
        }
        // A row's heights say its latitude: rows are where the meridian arc puts them.
        let centre = w / 2;
        for row in [0, 30, 60, 120] {
            let s = f64::from(row) * map.spacing_m().y;
            let lat = latitude_at_arc(lat0 + 1.0, s);
            let expected = 1000.0 * (lat - lat0);
            let got = f64::from(map.get(centre, row).unwrap());
            assert!(
                (got - expected).abs() < 0.002,
                "{lat0} row {row}: {got} vs {expected}"
            );
        }
        let notes = map.provenance().notes.join("\n");
        assert!(notes.contains("reprojected"), "{notes}");
    }
}

#[test]
fn a_geographic_grid_reaching_a_pole_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pole.tif");
    geographic_tiff(&path, 11, 0.0, 89.0, |_, _| 1.0);
    let err = load(&path).unwrap_err().to_string();
    assert!(
        err.contains("pole.tif") && err.contains("reach a pole"),
        "{err}"
    );
    // Reprojection widens a grid (at most 2×: its widest row against its middle one); the file's
    // 9² fits a budget of 81 samples, the reprojected 11 × 9 (padded 17²) does not, and that is
    // checked before anything is allocated.
    let wide = dir.path().join("wide.tif");
    geographic_tiff(&wide, 9, 0.0, 60.0, |_, _| 1.0);
    let small = LoadOptions {
        max_samples: 81,
        ..LoadOptions::default()
    };
    let err = Heightmap::load(&HeightSource::Image(wide), &small)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("wide.tif") && err.contains("over the budget"),
        "{err}"
    );
}

#[test]
fn reprojected_distances_agree_with_geodesics_within_the_stated_bound() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("geo-60.tif");
    let (side, lon0, lat0) = (61u32, 10.0, 60.0);
    geographic_tiff(&path, side, lon0, lat0, |_, _| 0.0);
    let map = load(&path).unwrap();
    let s = map.spacing_m();
    let (w, h) = map.data_size();
    let bound = heritage_lod::terrain::dem::metric::sinusoidal_scale_error(0.5, lat0 + 1.0);
    assert!(map
        .provenance()
        .notes
        .join(" ")
        .contains(&format!("{:.4} %", 100.0 * bound)));
    // The ground position of output sample (c, r), from the ellipsoid alone.
    let lon_lat = |c: u32, r: u32| {
        let lat = latitude_at_arc(lat0 + 1.0, f64::from(r) * s.y);
        let x = (f64::from(c) - f64::from(w / 2)) * s.x;
        (lon0 + 0.5 + (x / parallel_radius_m(lat)).to_degrees(), lat)
    };
    let mut worst: f64 = 0.0;
    for (a, b) in [
        ((w / 2, 0), (w / 2, h - 1)),
        ((w / 2 - 20, 5), (w / 2 + 20, 5)),
        ((w / 2 - 25, 0), (w / 2 + 5, h - 1)),
        ((w / 2, 30), (w / 2 + 28, 50)),
        ((2, h - 1), (w - 3, h - 1)),
    ] {
        let ((la, pa), (lb, pb)) = (lon_lat(a.0, a.1), lon_lat(b.0, b.1));
        let grid = (DVec2::new(
            f64::from(b.0) - f64::from(a.0),
            f64::from(b.1) - f64::from(a.1),
        ) * s)
            .length();
        let truth = vincenty_m(pa, la, pb, lb);
        let err = (grid / truth - 1.0).abs();
        assert!(
            err <= bound * 1.05 + 1e-6,
            "{a:?}→{b:?}: {grid} m on the grid, {truth} m geodesic ({err:.2e} > {bound:.2e})"
        );
        worst = worst.max(err);
    }
    assert!(worst > 0.0 && worst < 0.01, "worst {worst}");
}

#[test]
fn hgt_tiles_round_trip_with_voids_and_position_from_the_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("N45E010.hgt");
    let side = 1201usize;
    let mut bytes = Vec::with_capacity(side * side * 2);
    for i in 0..side * side {
        let (x, y) = (i % side, i / side);
        let h: i16 = if (x, y) == (600, 600) {
            -32768
        } else {
            (x as i16) - (y as i16)
        };
        bytes.extend(h.to_be_bytes());
    }
    std::fs::write(&path, &bytes).unwrap();
    let map = load(&path).unwrap();
    let g = map.provenance().georef.unwrap();
    assert_eq!(g.sample0, DVec2::new(10.0, 46.0));
    let dx = parallel_radius_m(45.5) * (1.0f64 / 1200.0).to_radians();
    assert!((map.spacing_m().x / dx - 1.0).abs() < 1e-9);
    let (w, _) = map.data_size();
    let c = w / 2;
    // The central meridian keeps its samples: height = column − row there.
    assert_eq!(map.get(c, 0), Some(600.0));
    assert!((map.get(c, 1200).unwrap() - (600.0 - 1200.0)).abs() < 1e-3);
    assert_eq!(map.get(c, 600), None, "the void is null");
    assert!(map.provenance().info.sample_type.contains("3″"));
    let misnamed = dir.path().join("tile.hgt");
    std::fs::write(&misnamed, &bytes).unwrap();
    let err = load(&misnamed).unwrap_err().to_string();
    assert!(err.contains("tile.hgt") && err.contains("N36W085"), "{err}");
}

#[test]
fn esri_ascii_grids_round_trip_and_bad_values_name_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dem.asc");
    std::fs::write(
        &path,
        "ncols 3\nnrows 2\nxllcorner 1000\nyllcorner 2000\ncellsize 30\nNODATA_value -9999\n1 2 3\n4 -9999 6\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("dem.prj"),
        r#"PROJCS["NAD83 / UTM zone 15N",GEOGCS["NAD83",DATUM["North_American_Datum_1983",SPHEROID["GRS 1980",6378137,298.257222101]],UNIT["degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],UNIT["metre",1]]"#,
    )
    .unwrap();
    let map = load(&path).unwrap();
    assert_eq!(map.spacing_m(), DVec2::splat(30.0));
    assert_eq!(map.get(0, 0), Some(1.0));
    assert_eq!(map.get(2, 1), Some(6.0));
    assert_eq!(map.get(1, 1), None, "NODATA_value is null");
    let g = map.provenance().georef.unwrap();
    assert_eq!(
        g.sample0,
        DVec2::new(1015.0, 2045.0),
        "top-left centre from the lower-left corner"
    );

    let bad = dir.path().join("bad.asc");
    std::fs::write(
        &bad,
        "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 x\n",
    )
    .unwrap();
    let err = load(&bad).unwrap_err().to_string();
    assert!(err.contains("bad.asc:7") && err.contains("`x`"), "{err}");

    let degrees = dir.path().join("degrees.asc");
    std::fs::write(
        &degrees,
        "ncols 2\nnrows 2\nxllcorner -85\nyllcorner 36\ncellsize 0.000833333\n1 2\n3 4\n",
    )
    .unwrap();
    let err = load(&degrees).unwrap_err().to_string();
    assert!(
        err.contains("degrees.asc") && err.contains("look like degrees"),
        "{err}"
    );
}

#[test]
fn terrarium_and_terrain_rgb_decode_known_pixels_and_need_to_be_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tile.png");
    // Terrarium 0 m, 1000.5 m; Mapbox 0 m = (1, 134, 160), 1000 m = (1, 173, 176).
    let pixels = [[128u8, 0, 0], [131, 232, 128], [1, 134, 160], [1, 173, 176]];
    let image = image::RgbImage::from_fn(4, 1, |x, _| image::Rgb(pixels[x as usize]));
    image.save(&path).unwrap();
    let read = |encoding| {
        Heightmap::load(
            &HeightSource::Encoded {
                path: path.clone(),
                encoding,
            },
            &LoadOptions::default(),
        )
        .unwrap()
    };
    let t = read(RgbEncoding::Terrarium);
    assert_eq!(t.get(0, 0), Some(0.0));
    assert_eq!(t.get(1, 0), Some(1000.5));
    let m = read(RgbEncoding::Mapbox);
    assert!(m.get(2, 0).unwrap().abs() < 1e-3);
    assert!((m.get(3, 0).unwrap() - 1000.0).abs() < 1e-3);
    let err = load(&path).unwrap_err().to_string();
    assert!(err.contains("--encoding terrarium|mapbox"), "{err}");
}

#[test]
fn rotated_transforms_and_ground_control_points_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let rotated = dir.path().join("rotated.tif");
    let matrix = vec![
        2.0, 0.3, 0.0, 10.0, 0.3, -2.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ];
    let tags = vec![
        geokeys(&[(MODEL_TYPE, 1), (PROJECTED_CS, 26915)]),
        (34264, Value::Doubles(matrix)),
    ];
    write(
        &rotated,
        2,
        2,
        &[0.0; 4],
        SampleType::F32,
        &Layout::default(),
        &tags,
    );
    let err = load(&rotated).unwrap_err().to_string();
    assert!(
        err.contains("rotated.tif") && err.contains("rotated or sheared"),
        "{err}"
    );
    let unit = dir.path().join("unit.tif");
    let tags = vec![
        geokeys(&[
            (MODEL_TYPE, 1),
            (PROJECTED_CS, 26915),
            (PROJ_LINEAR_UNITS, 9123),
        ]),
        pixel_scale(1.0, 1.0),
        tiepoint(0.0, 0.0),
    ];
    write(
        &unit,
        2,
        2,
        &[0.0; 4],
        SampleType::F32,
        &Layout::default(),
        &tags,
    );
    let err = load(&unit).unwrap_err().to_string();
    assert!(
        err.contains("unit.tif") && err.contains("unknown linear unit EPSG:9123"),
        "{err}"
    );
}

#[test]
fn a_sidecar_may_give_one_cell_size() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("h.png");
    image::GrayImage::from_pixel(3, 3, image::Luma([7]))
        .save(&png)
        .unwrap();
    std::fs::write(dir.path().join("h.json"), r#"{"cell_size_m_approx": 2430}"#).unwrap();
    let source = heritage_lod::scene::WorldSource::Heightmap {
        path: png,
        overrides: Default::default(),
    };
    let scene = source.load().unwrap();
    assert_eq!(scene.terrain.heightmap.spacing_m(), DVec2::splat(2430.0));
}

fn real(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/terrain")
        .join(name)
}

#[test]
fn the_real_lidar_geotiffs_read_at_their_true_scale() {
    for (name, layout) in [
        ("lidar_dem_1m_utm15n_tiled.tif", "tiles"),
        ("lidar_dsm_1m_utm15n_strips.tif", "strips"),
    ] {
        let map = load(&real(name)).unwrap_or_else(|e| panic!("{e}"));
        let p = map.provenance();
        assert_eq!(map.spacing_m(), DVec2::ONE, "{name}: 1 m lidar");
        assert!(
            p.spacing_from.contains("EPSG:26915"),
            "{name}: {}",
            p.spacing_from
        );
        assert!(p.info.layout.contains(layout), "{name}: {}", p.info.layout);
        assert_eq!(p.info.sample_type, "float32");
        assert!(p.info.nodata.is_some(), "{name} declares GDAL nodata");
        let (lo, hi) = map.height_range_m();
        assert!(
            lo >= 50.0 && hi < 600.0 && hi - lo > 5.0,
            "{name}: heights {lo}–{hi} m"
        );
    }
}

#[test]
fn scene_positions_may_be_given_in_the_dems_crs() {
    let dir = tempfile::tempdir().unwrap();
    let dem = real("lidar_dem_1m_utm15n_tiled.tif");
    let map = load(&dem).unwrap();
    // The first sample's centre in UTM, and a point 100 m east and 120 m south of it.
    let s0 = map.provenance().georef.unwrap().sample0;
    let (e, n) = (s0.x + 100.0, s0.y - 120.0);
    let scene = dir.path().join("site.toml");
    let text = |coordinates: &str, ground: [f64; 2]| {
        format!(
            "coordinates = \"{coordinates}\"\n[terrain]\nheightmap = {dem:?}\n[camera]\nground_m = [{}, {}]\nabove_ground_m = 2.0\nyaw_deg = 0.0\npitch_deg = 0.0\n",
            ground[0], ground[1]
        )
    };
    std::fs::write(&scene, text("crs", [e, n])).unwrap();
    let crs = heritage_lod::scene::load_scene(&scene).unwrap();
    let at = crs.start_camera.unwrap().position_m;
    assert!(
        (at.x - 100.0).abs() < 1e-6 && (at.z - 120.0).abs() < 1e-6,
        "{at:?}"
    );
    let ground = map.height_at_world(100.0, 120.0).unwrap();
    assert!((at.y - ground - 2.0).abs() < 1e-3, "{at:?} over {ground}");
    // The same point in local metres gives the same camera.
    std::fs::write(&scene, text("local", [100.0, 120.0])).unwrap();
    let local = heritage_lod::scene::load_scene(&scene).unwrap();
    assert_eq!(local.start_camera.unwrap().position_m, at);
    // A camera path file may say the same for itself.
    let path_file = dir.path().join("path.toml");
    std::fs::write(
        &path_file,
        format!("coordinates = \"crs\"\n[[key]]\nt_s = 0.0\nposition_m = [{e}, 450.0, {n}]\nyaw_deg = 0.0\npitch_deg = 0.0\n[[key]]\nt_s = 1.0\nposition_m = [{}, 450.0, {n}]\nyaw_deg = 0.0\npitch_deg = 0.0\n", e + 10.0),
    )
    .unwrap();
    let path = heritage_lod::scene::camera_path::CameraPath::load(&path_file, &map).unwrap();
    let eye = path.camera_at(0.0, (640, 360)).position_m;
    assert!(
        (eye.x - 100.0).abs() < 1e-6 && (eye.z - 120.0).abs() < 1e-6 && eye.y == 450.0,
        "{eye:?}"
    );
    // A DEM with no georeference cannot take CRS positions.
    let png = dir.path().join("plain.png");
    image::GrayImage::from_pixel(9, 9, image::Luma([3]))
        .save(&png)
        .unwrap();
    std::fs::write(
        &scene,
        text("crs", [e, n]).replace(&format!("{dem:?}"), &format!("{png:?}")),
    )
    .unwrap();
    let Err(err) = heritage_lod::scene::load_scene(&scene) else {
        panic!("CRS positions over a DEM without a georeference were accepted");
    };
    let err = err.to_string();
    assert!(err.contains("needs a georeferenced DEM"), "{err}");
}

#[test]
fn damaged_files_of_every_format_give_errors_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    // Valid seeds: a tiled LZW GeoTIFF, an ASCII grid, an .hgt tile.
    let tif = dir.path().join("seed.tif");
    let values: Vec<f64> = (0..40 * 30).map(|i| f64::from(i % 97)).collect();
    let layout = Layout {
        compression: Compression::Lzw,
        predictor: 2,
        tile: Some((16, 16)),
        rows_per_strip: 4,
        big_tiff: false,
    };
    write(&tif, 40, 30, &values, SampleType::I16, &layout, &utm_tags());
    let asc = dir.path().join("seed.asc");
    std::fs::write(&asc, "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 30\nNODATA_value -9999\n1 2 3\n4 -9999 6\n").unwrap();
    let hgt = dir.path().join("N10E010.hgt");
    std::fs::write(&hgt, vec![0x01u8; 1201 * 1201 * 2]).unwrap();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for seed in [tif, asc, hgt] {
        let original = std::fs::read(&seed).unwrap();
        let damaged = dir.path().join(format!(
            "damaged.{}",
            seed.extension().unwrap().to_string_lossy()
        ));
        let damaged = if seed.extension().unwrap() == "hgt" {
            dir.path().join("N20E020.hgt")
        } else {
            damaged
        };
        for round in 0..150 {
            let mut bytes = original.clone();
            let header = bytes.len().min(512);
            for _ in 0..1 + next() % 6 {
                // Mostly the header and tag area, where structure lives.
                let at = (next() as usize) % if round % 3 == 0 { bytes.len() } else { header };
                bytes[at] = next() as u8;
            }
            if round % 5 == 0 {
                bytes.truncate((next() as usize) % bytes.len());
            }
            std::fs::write(&damaged, &bytes).unwrap();
            let result = std::panic::catch_unwind(|| {
                let _ = Heightmap::load(
                    &HeightSource::Image(damaged.clone()),
                    &LoadOptions {
                        max_samples: 1 << 22,
                        ..LoadOptions::default()
                    },
                );
            });
            assert!(result.is_ok(), "{} round {round} panicked", seed.display());
        }
    }
}

/// `tile` reads a TIFF a chunk row at a time (`WindowedDem`): the set it writes is the set of the
/// same file held whole, file for file — for the two real lidar GeoTIFFs (tiles, strips of 5 rows)
/// and an LZW-tiled int16 grid with nodata whose last tiles are partial.
#[test]
fn a_tiff_tiled_in_windows_gives_the_set_of_the_tiff_held_whole() {
    use heritage_lod::terrain::heightmap::HeightSource;
    use heritage_lod::terrain::tiles::windowed::WindowedDem;
    use heritage_lod::terrain::tiles::write::{write_tileset, TileOptions};

    let dir = tempfile::tempdir().unwrap();
    let lzw = dir.path().join("lzw-tiles.tif");
    let (w, h) = (300u32, 210u32);
    let values: Vec<f64> = (0..w * h)
        .map(|i| {
            let (x, z) = (f64::from(i % w), f64::from(i / w));
            if (x - 100.0).powi(2) + (z - 60.0).powi(2) < 90.0 {
                -9999.0
            } else {
                200.0 + 40.0 * (x * 0.05).sin() + 25.0 * (z * 0.07).cos()
            }
        })
        .collect();
    let layout = Layout {
        compression: Compression::Lzw,
        predictor: 2,
        tile: Some((64, 48)),
        ..Layout::default()
    };
    let mut tags = utm_tags();
    tags.push(nodata("-9999"));
    write(&lzw, w, h, &values, SampleType::I16, &layout, &tags);
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/terrain");
    for file in [
        assets.join("lidar_dem_1m_utm15n_tiled.tif"),
        assets.join("lidar_dsm_1m_utm15n_strips.tif"),
        lzw,
    ] {
        let options = LoadOptions::default();
        let windowed = WindowedDem::open(&file, &options)
            .unwrap()
            .expect("a projected grid is read in windows");
        let whole = Heightmap::load(&HeightSource::Image(file.clone()), &options).unwrap();
        let tiles = TileOptions {
            tile_cells: 64,
            ..TileOptions::default()
        };
        let (a, b) = (dir.path().join("windowed"), dir.path().join("whole"));
        for out in [&a, &b] {
            let _ = std::fs::remove_dir_all(out);
        }
        write_tileset(&windowed, &a, &tiles).unwrap();
        write_tileset(&whole, &b, &tiles).unwrap();
        let mut compared = 0;
        for entry in walk(&b) {
            let rel = entry.strip_prefix(&b).unwrap();
            if rel == Path::new("tileset.json") {
                continue; // its `source` line says how the file was read
            }
            let (x, y) = (
                std::fs::read(a.join(rel)).unwrap(),
                std::fs::read(&entry).unwrap(),
            );
            assert!(x == y, "{}: {} differs", file.display(), rel.display());
            compared += 1;
        }
        assert!(compared > 10, "{compared} files");
        assert_eq!(walk(&a).len(), walk(&b).len());
    }
}

/// Every file below `dir`.
fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(walk(&path));
        } else {
            out.push(path);
        }
    }
    out
}

/// A TIFF tiled in windows is checked as the whole-file path checks it: an undeclared sentinel
/// (-3.4e38 with no GDAL_NODATA) stops the run with the file, the row and what to do, and leaves no
/// set that looks finished.
#[test]
fn a_windowed_tiff_with_impossible_heights_is_refused_and_leaves_no_finished_set() {
    use heritage_lod::terrain::tiles::windowed::WindowedDem;
    use heritage_lod::terrain::tiles::write::{write_tileset, TileOptions};

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("sentinel.tif");
    let (w, h) = (200u32, 150u32);
    let values: Vec<f64> = (0..w * h)
        .map(|i| {
            if i == 140 * w + 7 {
                -3.402_823e38
            } else {
                250.0
            }
        })
        .collect();
    let layout = Layout {
        rows_per_strip: 8,
        ..Layout::default()
    };
    write(&file, w, h, &values, SampleType::F32, &layout, &utm_tags());
    let windowed = WindowedDem::open(&file, &LoadOptions::default())
        .unwrap()
        .expect("read in windows");
    let out = dir.path().join("set");
    let tiles = TileOptions {
        tile_cells: 64,
        ..TileOptions::default()
    };
    let e = format!("{:#}", write_tileset(&windowed, &out, &tiles).unwrap_err());
    assert!(
        e.contains("sentinel.tif") && e.contains("row 140") && e.contains("nodata"),
        "{e}"
    );
    assert!(!out.join("tileset.json").exists(), "no finished set");
}
