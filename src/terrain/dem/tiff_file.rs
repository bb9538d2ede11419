//! TIFF and GeoTIFF DEMs: every integer and float sample type, every compression the `tiff` crate
//! decodes (none, LZW, Deflate, PackBits; predictors 2 and 3), strips or tiles, classic or BigTIFF,
//! with GDAL_NODATA and the GeoTIFF georeference.

use std::io::{BufReader, Read};
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

use super::geokeys::{georef, GeoTags};
use super::{check_dimensions, count_nulls, io_err, DemGrid, DemInfo, HeightmapError};

fn decode_err(path: &Path, detail: impl std::fmt::Display) -> HeightmapError {
    HeightmapError::Decode {
        path: path.to_path_buf(),
        format: "TIFF",
        detail: detail.to_string(),
    }
}

/// Bytes 2–3 of the header: 42 classic, 43 BigTIFF.
fn is_big_tiff(path: &Path) -> Result<bool, HeightmapError> {
    let mut head = [0u8; 4];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .map_err(io_err(path))?;
    let version = match &head[..2] {
        b"MM" => u16::from_be_bytes([head[2], head[3]]),
        _ => u16::from_le_bytes([head[2], head[3]]),
    };
    Ok(version == 43)
}

/// Values as f32 with the file's nodata (compared in the file's own type, via f64) made NaN.
fn to_heights<T: Copy>(values: Vec<T>, nodata: Option<f64>, as_f64: impl Fn(T) -> f64) -> Vec<f32> {
    values
        .into_iter()
        .map(|v| {
            let x = as_f64(v);
            if nodata == Some(x) {
                f32::NAN
            } else {
                x as f32
            }
        })
        .collect()
}

fn samples_of(result: DecodingResult, nodata: Option<f64>) -> (Vec<f32>, &'static str) {
    match result {
        DecodingResult::U8(v) => (to_heights(v, nodata, f64::from), "uint8"),
        DecodingResult::I8(v) => (to_heights(v, nodata, f64::from), "int8"),
        DecodingResult::U16(v) => (to_heights(v, nodata, f64::from), "uint16"),
        DecodingResult::I16(v) => (to_heights(v, nodata, f64::from), "int16"),
        DecodingResult::U32(v) => (to_heights(v, nodata, f64::from), "uint32"),
        DecodingResult::I32(v) => (to_heights(v, nodata, f64::from), "int32"),
        DecodingResult::U64(v) => (to_heights(v, nodata, |x| x as f64), "uint64"),
        DecodingResult::I64(v) => (to_heights(v, nodata, |x| x as f64), "int64"),
        DecodingResult::F16(v) => (to_heights(v, nodata, |x| f64::from(x.to_f32())), "float16"),
        DecodingResult::F32(v) => (to_heights(v, nodata, f64::from), "float32"),
        DecodingResult::F64(v) => (to_heights(v, nodata, |x| x), "float64"),
    }
}

fn f64_tag<R: std::io::Read + std::io::Seek>(
    decoder: &mut Decoder<R>,
    tag: Tag,
) -> Option<Vec<f64>> {
    decoder
        .find_tag(tag)
        .ok()
        .flatten()
        .and_then(|v| v.into_f64_vec().ok())
}

fn unsigned_tag<R: std::io::Read + std::io::Seek>(
    decoder: &mut Decoder<R>,
    tag: Tag,
) -> Option<u32> {
    decoder.find_tag_unsigned::<u32>(tag).ok().flatten()
}

/// The GeoTIFF tags of the decoder's current image.
pub fn geo_tags<R: std::io::Read + std::io::Seek>(decoder: &mut Decoder<R>) -> GeoTags {
    GeoTags {
        pixel_scale: f64_tag(decoder, Tag::ModelPixelScaleTag),
        tiepoints: f64_tag(decoder, Tag::ModelTiepointTag),
        transformation: f64_tag(decoder, Tag::ModelTransformationTag),
        key_directory: decoder
            .find_tag(Tag::GeoKeyDirectoryTag)
            .ok()
            .flatten()
            .and_then(|v| v.into_u16_vec().ok()),
        double_params: f64_tag(decoder, Tag::GeoDoubleParamsTag).unwrap_or_default(),
    }
}

fn layout<R: std::io::Read + std::io::Seek>(decoder: &mut Decoder<R>, big: bool) -> String {
    let compression = match unsigned_tag(decoder, Tag::Compression).unwrap_or(1) {
        1 => "uncompressed".to_string(),
        5 => "LZW".into(),
        8 | 32946 => "Deflate".into(),
        32773 => "PackBits".into(),
        7 => "JPEG".into(),
        50000 => "ZSTD".into(),
        other => format!("compression {other}"),
    };
    let mut parts = vec![compression];
    if let Some(p @ 2..) = unsigned_tag(decoder, Tag::Predictor) {
        parts.push(format!("predictor {p}"));
    }
    match (
        unsigned_tag(decoder, Tag::TileWidth),
        unsigned_tag(decoder, Tag::TileLength),
    ) {
        (Some(w), Some(h)) => parts.push(format!("tiles {w}×{h}")),
        _ => {
            let rows = unsigned_tag(decoder, Tag::RowsPerStrip);
            parts.push(rows.map_or("one strip".into(), |r| format!("strips of {r} rows")));
        }
    }
    if big {
        parts.push("BigTIFF".into());
    }
    parts.join(", ")
}

/// The file's GDAL_NODATA value, if it declares a number (or `nan`).
fn gdal_nodata<R: std::io::Read + std::io::Seek>(decoder: &mut Decoder<R>) -> Option<f64> {
    let text = decoder
        .find_tag(Tag::GdalNodata)
        .ok()
        .flatten()?
        .into_string()
        .ok()?;
    text.trim_matches(char::from(0)).trim().parse::<f64>().ok()
}

/// A zeroed buffer of `n` samples of the same type as `like`.
fn blank_like(like: &DecodingResult, n: usize) -> DecodingResult {
    use DecodingResult as D;
    match like {
        D::U8(_) => D::U8(vec![Default::default(); n]),
        D::I8(_) => D::I8(vec![Default::default(); n]),
        D::U16(_) => D::U16(vec![Default::default(); n]),
        D::I16(_) => D::I16(vec![Default::default(); n]),
        D::U32(_) => D::U32(vec![Default::default(); n]),
        D::I32(_) => D::I32(vec![Default::default(); n]),
        D::U64(_) => D::U64(vec![Default::default(); n]),
        D::I64(_) => D::I64(vec![Default::default(); n]),
        D::F16(_) => D::F16(vec![Default::default(); n]),
        D::F32(_) => D::F32(vec![Default::default(); n]),
        D::F64(_) => D::F64(vec![Default::default(); n]),
    }
}

/// The whole image. An LZW-tiled one is read one whole tile at a time: the crate reads a tile row
/// by row when it is narrower than the image, and its LZW stream then loses output (weezl 0.1.12
/// drops data when its output buffer fills mid-string: "no lzw end code found" on valid files); a
/// tile read at its own full width goes in one piece.
pub fn read_image<R: std::io::Read + std::io::Seek>(
    decoder: &mut Decoder<R>,
) -> tiff::TiffResult<DecodingResult> {
    let lzw_tiles = unsigned_tag(decoder, Tag::Compression) == Some(5)
        && unsigned_tag(decoder, Tag::TileWidth).is_some();
    if !lzw_tiles {
        return decoder.read_image();
    }
    let (width, height) = decoder.dimensions()?;
    let (tile_w, tile_h) = decoder.chunk_dimensions();
    let spp = unsigned_tag(decoder, Tag::SamplesPerPixel).unwrap_or(1) as usize;
    let bytes = unsigned_tag(decoder, Tag::BitsPerSample)
        .unwrap_or(8)
        .div_ceil(8) as usize;
    let pixel = spp * bytes;
    let across = width.div_ceil(tile_w.max(1));
    let mut out: Option<DecodingResult> = None;
    for i in 0..decoder.tile_count()? {
        let mut tile = DecodingResult::U8(Vec::new());
        decoder.read_chunk_to_buffer(&mut tile, i, tile_w as usize * pixel)?;
        let (data_w, data_h) = decoder.chunk_data_dimensions(i);
        let whole =
            out.get_or_insert_with(|| blank_like(&tile, width as usize * height as usize * spp));
        let (x0, y0) = ((i % across) * tile_w, (i / across) * tile_h);
        let tile_samples = tile.as_buffer(0);
        let src = tile_samples.as_bytes();
        let mut whole_samples = whole.as_buffer(0);
        let dst = whole_samples.as_bytes_mut();
        let row = data_w as usize * pixel;
        for r in 0..data_h as usize {
            let from = r * tile_w as usize * pixel;
            let to = ((y0 as usize + r) * width as usize + x0 as usize) * pixel;
            dst[to..to + row].copy_from_slice(&src[from..from + row]);
        }
    }
    out.ok_or(tiff::TiffError::FormatError(
        tiff::TiffFormatError::InconsistentSizesEncountered,
    ))
}

pub(super) fn read(path: &Path, max_samples: u64) -> Result<DemGrid, HeightmapError> {
    let mut window = TiffWindow::open(path)?;
    let (width, height) = (window.header.width, window.header.height);
    // The budget bounds memory (the crate's own 256 MiB default would refuse 16385² floats).
    check_dimensions(path, width, height, max_samples)?;
    let (samples, sample_type) = read_image(&mut window.decoder)
        .map(|r| samples_of(r, window.nodata))
        .map_err(|e| decode_err(path, e))?;
    if samples.len() != width as usize * height as usize {
        return Err(decode_err(
            path,
            format!(
                "decoded {} samples, expected {width}x{height}",
                samples.len()
            ),
        ));
    }
    let mut grid = window.header;
    grid.info.sample_type = sample_type.into();
    grid.info.null_samples = count_nulls(&samples);
    grid.samples = samples;
    Ok(grid)
}

/// A TIFF DEM read one row of chunks at a time (a strip, or a row of tiles), for grids too large
/// to hold whole (`heritage-lod tile`): memory is one chunk row, whatever the image's size.
pub struct TiffWindow {
    decoder: Decoder<BufReader<std::fs::File>>,
    path: std::path::PathBuf,
    /// The file's size, georeference and description; its samples are left empty.
    pub header: DemGrid,
    nodata: Option<f64>,
    /// Chunk width and height, and chunks across the image.
    chunk: (u32, u32),
    across: u32,
    tiled: bool,
    /// Bytes a sample.
    sample_bytes: usize,
}

impl TiffWindow {
    /// Opens `path` and reads its tags (no samples yet).
    pub fn open(path: &Path) -> Result<Self, HeightmapError> {
        let big = is_big_tiff(path)?;
        let file = std::fs::File::open(path).map_err(io_err(path))?;
        let decoder = Decoder::new(BufReader::new(file)).map_err(|e| decode_err(path, e))?;
        let mut decoder = decoder.with_limits(Limits::unlimited());
        let (width, height) = decoder.dimensions().map_err(|e| decode_err(path, e))?;
        let samples_per_pixel = unsigned_tag(&mut decoder, Tag::SamplesPerPixel).unwrap_or(1);
        if samples_per_pixel != 1 {
            let colortype = decoder.colortype().map_err(|e| decode_err(path, e))?;
            return Err(HeightmapError::NotGrayscale {
                path: path.to_path_buf(),
                detail: format!("TIFF has {samples_per_pixel} samples per pixel ({colortype:?}); a DEM has one band"),
            });
        }
        let tags = geo_tags(&mut decoder);
        let georef = georef(&tags).map_err(|detail| HeightmapError::Georef {
            path: path.to_path_buf(),
            detail,
        })?;
        let nodata = gdal_nodata(&mut decoder);
        let layout = layout(&mut decoder, big);
        let chunk = decoder.chunk_dimensions();
        let tiled = decoder.get_chunk_type() == tiff::decoder::ChunkType::Tile;
        let bits = unsigned_tag(&mut decoder, Tag::BitsPerSample).unwrap_or(8);
        // As `samples_of` names them: SampleFormat 1 unsigned, 2 signed, 3 float.
        let kind = match unsigned_tag(&mut decoder, Tag::SampleFormat).unwrap_or(1) {
            2 => "int",
            3 => "float",
            _ => "uint",
        };
        let sample_type = format!("{kind}{bits}");
        let sample_bytes = bits.div_ceil(8) as usize;
        Ok(Self {
            decoder,
            path: path.to_path_buf(),
            header: DemGrid {
                width,
                height,
                samples: Vec::new(),
                georef,
                info: DemInfo {
                    format: if tags.key_directory.is_some() {
                        "GeoTIFF"
                    } else {
                        "TIFF"
                    },
                    sample_type,
                    layout,
                    nodata,
                    null_samples: 0,
                },
            },
            nodata,
            across: if tiled {
                width.div_ceil(chunk.0.max(1))
            } else {
                1
            },
            chunk,
            tiled,
            sample_bytes,
        })
    }

    /// Rows in one chunk row.
    pub fn rows_per_chunk(&self) -> u32 {
        self.chunk.1.max(1)
    }

    /// Chunk row `r` as stored: `rows × width` samples (fewer rows at the image's end), the file's
    /// nodata made NaN.
    pub fn read_chunk_row(&mut self, r: u32) -> Result<Vec<f32>, HeightmapError> {
        let width = self.header.width as usize;
        let (chunk_w, chunk_h) = (self.chunk.0 as usize, self.rows_per_chunk());
        let rows = chunk_h.min(self.header.height - r * chunk_h) as usize;
        let mut out = vec![f32::NAN; rows * width];
        for c in 0..self.across {
            let index = r * self.across + c;
            // A chunk is read at its own full width (see `read_image` on LZW tiles).
            let mut chunk = DecodingResult::U8(Vec::new());
            let stride = if self.tiled { chunk_w } else { width };
            self.decoder
                .read_chunk_to_buffer(&mut chunk, index, stride * self.sample_bytes)
                .map_err(|e| decode_err(&self.path, format!("chunk {index}: {e}")))?;
            let (data_w, data_h) = self.decoder.chunk_data_dimensions(index);
            let (samples, _) = samples_of(chunk, self.nodata);
            let x0 = c as usize * chunk_w;
            for row in 0..(data_h as usize).min(rows) {
                let from = &samples[row * stride..row * stride + data_w as usize];
                out[row * width + x0..row * width + x0 + data_w as usize].copy_from_slice(from);
            }
        }
        Ok(out)
    }
}
