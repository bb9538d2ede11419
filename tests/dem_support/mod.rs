//! A small TIFF writer for the DEM tests, independent of the reader under test: every sample type,
//! none/LZW/Deflate/PackBits, predictors 1–3, strips or tiles, classic or BigTIFF, and the
//! GeoTIFF tags. Written from the TIFF 6.0 spec, Adobe's Technical Note 3 (floating-point
//! predictor) and the BigTIFF proposal.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::io::Write;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SampleType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    F64,
}

impl SampleType {
    pub const ALL: [SampleType; 8] = [
        SampleType::U8,
        SampleType::I8,
        SampleType::U16,
        SampleType::I16,
        SampleType::U32,
        SampleType::I32,
        SampleType::F32,
        SampleType::F64,
    ];
    fn bytes(self) -> usize {
        match self {
            SampleType::U8 | SampleType::I8 => 1,
            SampleType::U16 | SampleType::I16 => 2,
            SampleType::U32 | SampleType::I32 | SampleType::F32 => 4,
            SampleType::F64 => 8,
        }
    }
    /// TIFF SampleFormat: 1 unsigned, 2 signed, 3 float.
    fn format(self) -> u16 {
        match self {
            SampleType::U8 | SampleType::U16 | SampleType::U32 => 1,
            SampleType::I8 | SampleType::I16 | SampleType::I32 => 2,
            SampleType::F32 | SampleType::F64 => 3,
        }
    }
    pub fn is_float(self) -> bool {
        self.format() == 3
    }
    /// Little-endian bytes of `v` in this type (integers rounded, wrapping like a cast).
    fn encode(self, v: f64, out: &mut Vec<u8>) {
        match self {
            SampleType::U8 => out.push(v as u8),
            SampleType::I8 => out.push(v as i8 as u8),
            SampleType::U16 => out.extend((v as u16).to_le_bytes()),
            SampleType::I16 => out.extend((v as i16).to_le_bytes()),
            SampleType::U32 => out.extend((v as u32).to_le_bytes()),
            SampleType::I32 => out.extend((v as i32).to_le_bytes()),
            SampleType::F32 => out.extend((v as f32).to_le_bytes()),
            SampleType::F64 => out.extend(v.to_le_bytes()),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Compression {
    None,
    Lzw,
    Deflate,
    PackBits,
}

impl Compression {
    pub const ALL: [Compression; 4] = [
        Compression::None,
        Compression::Lzw,
        Compression::Deflate,
        Compression::PackBits,
    ];
    fn code(self) -> u16 {
        match self {
            Compression::None => 1,
            Compression::Lzw => 5,
            Compression::Deflate => 8,
            Compression::PackBits => 32773,
        }
    }
    fn compress(self, data: &[u8]) -> Vec<u8> {
        match self {
            Compression::None => data.to_vec(),
            Compression::Lzw => {
                weezl::encode::Encoder::with_tiff_size_switch(weezl::BitOrder::Msb, 8)
                    .encode(data)
                    .unwrap()
            }
            Compression::Deflate => {
                let mut e =
                    flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                e.write_all(data).unwrap();
                e.finish().unwrap()
            }
            Compression::PackBits => packbits(data),
        }
    }
}

/// PackBits: runs of 3+ equal bytes as (1 − n, byte), the rest as literal runs of at most 128.
fn packbits(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < data.len() {
        let mut run = 1;
        while i + run < data.len() && run < 128 && data[i + run] == data[i] {
            run += 1;
        }
        if run >= 3 {
            out.push((1i16 - run as i16) as i8 as u8);
            out.push(data[i]);
            i += run;
            continue;
        }
        let start = i;
        while i < data.len() && i - start < 128 {
            if i + 2 < data.len() && data[i] == data[i + 1] && data[i] == data[i + 2] {
                break;
            }
            i += 1;
        }
        out.push((i - start - 1) as u8);
        out.extend_from_slice(&data[start..i]);
    }
    out
}

/// One extra tag: its number and value.
#[derive(Clone, Debug)]
pub enum Value {
    Shorts(Vec<u16>),
    Doubles(Vec<f64>),
    Ascii(String),
}

#[derive(Clone, Debug)]
pub struct Layout {
    pub compression: Compression,
    /// 1 none, 2 horizontal differencing, 3 floating point.
    pub predictor: u16,
    /// Tiles of this size (multiples of 16), else strips of `rows_per_strip` rows.
    pub tile: Option<(u32, u32)>,
    pub rows_per_strip: u32,
    pub big_tiff: bool,
}

impl Default for Layout {
    fn default() -> Self {
        Self {
            compression: Compression::None,
            predictor: 1,
            tile: None,
            rows_per_strip: 2,
            big_tiff: false,
        }
    }
}

/// Applies the predictor to one row of little-endian samples in place.
fn predict(row: &mut Vec<u8>, sample: SampleType, predictor: u16) {
    let b = sample.bytes();
    match predictor {
        1 => {}
        2 => {
            // Differences of whole samples, wrapping in their integer width.
            let n = row.len() / b;
            for i in (1..n).rev() {
                let cur = read_uint(&row[i * b..(i + 1) * b]);
                let prev = read_uint(&row[(i - 1) * b..i * b]);
                let diff = cur.wrapping_sub(prev);
                row[i * b..(i + 1) * b].copy_from_slice(&diff.to_le_bytes()[..b]);
            }
        }
        3 => {
            // Byte planes, most significant first, then byte differences.
            let n = row.len() / b;
            let mut planes = vec![0u8; row.len()];
            for i in 0..n {
                for k in 0..b {
                    planes[k * n + i] = row[i * b + (b - 1 - k)];
                }
            }
            for i in (1..planes.len()).rev() {
                planes[i] = planes[i].wrapping_sub(planes[i - 1]);
            }
            *row = planes;
        }
        other => panic!("predictor {other}"),
    }
}

fn read_uint(bytes: &[u8]) -> u64 {
    let mut v = [0u8; 8];
    v[..bytes.len()].copy_from_slice(bytes);
    u64::from_le_bytes(v)
}

/// Writes a one-band TIFF of `width × height` values (row-major) with `tags` added.
pub fn write(
    path: &Path,
    width: u32,
    height: u32,
    values: &[f64],
    sample: SampleType,
    layout: &Layout,
    tags: &[(u16, Value)],
) {
    assert_eq!(values.len(), (width * height) as usize);
    let b = sample.bytes();
    let (cw, ch) = layout
        .tile
        .unwrap_or((width, layout.rows_per_strip.min(height)));
    let across = width.div_ceil(cw);
    let down = height.div_ceil(ch);
    let mut chunks = Vec::new();
    for cy in 0..down {
        for cx in 0..across {
            let mut chunk = Vec::new();
            // Strips end at the image's last row; tiles are always full, padded with zeros.
            let rows = if layout.tile.is_some() {
                ch
            } else {
                ch.min(height - cy * ch)
            };
            for r in 0..rows {
                let mut row = Vec::with_capacity(cw as usize * b);
                for c in 0..cw {
                    let (x, y) = (cx * cw + c, cy * ch + r);
                    let v = if x < width && y < height {
                        values[(y * width + x) as usize]
                    } else {
                        0.0
                    };
                    sample.encode(v, &mut row);
                }
                predict(&mut row, sample, layout.predictor);
                chunk.extend(row);
            }
            chunks.push(layout.compression.compress(&chunk));
        }
    }
    let big = layout.big_tiff;
    let mut file: Vec<u8> = Vec::new();
    file.extend_from_slice(b"II");
    if big {
        file.extend(43u16.to_le_bytes());
        file.extend(8u16.to_le_bytes());
        file.extend(0u16.to_le_bytes());
        file.extend(0u64.to_le_bytes());
    } else {
        file.extend(42u16.to_le_bytes());
        file.extend(0u32.to_le_bytes());
    }
    let mut offsets = Vec::new();
    for c in &chunks {
        offsets.push(file.len() as u64);
        file.extend(c);
        if file.len() % 2 == 1 {
            file.push(0);
        }
    }
    let counts: Vec<u64> = chunks.iter().map(|c| c.len() as u64).collect();
    enum Entry {
        Short(Vec<u16>),
        Long(Vec<u64>),
        Double(Vec<f64>),
        Ascii(Vec<u8>),
    }
    let mut entries: Vec<(u16, Entry)> = vec![
        (256, Entry::Long(vec![u64::from(width)])),
        (257, Entry::Long(vec![u64::from(height)])),
        (258, Entry::Short(vec![(b * 8) as u16])),
        (259, Entry::Short(vec![layout.compression.code()])),
        (262, Entry::Short(vec![1])),
        (277, Entry::Short(vec![1])),
        (284, Entry::Short(vec![1])),
        (339, Entry::Short(vec![sample.format()])),
    ];
    if layout.predictor != 1 {
        entries.push((317, Entry::Short(vec![layout.predictor])));
    }
    if layout.tile.is_some() {
        entries.push((322, Entry::Long(vec![u64::from(cw)])));
        entries.push((323, Entry::Long(vec![u64::from(ch)])));
        entries.push((324, Entry::Long(offsets)));
        entries.push((325, Entry::Long(counts)));
    } else {
        entries.push((273, Entry::Long(offsets)));
        entries.push((278, Entry::Long(vec![u64::from(ch)])));
        entries.push((279, Entry::Long(counts)));
    }
    for (tag, v) in tags {
        entries.push((
            *tag,
            match v {
                Value::Shorts(s) => Entry::Short(s.clone()),
                Value::Doubles(d) => Entry::Double(d.clone()),
                Value::Ascii(a) => {
                    let mut bytes = a.as_bytes().to_vec();
                    bytes.push(0);
                    Entry::Ascii(bytes)
                }
            },
        ));
    }
    entries.sort_by_key(|(tag, _)| *tag);
    // Each entry's type, count and bytes; long values become LONG8 in BigTIFF.
    let encoded: Vec<(u16, u16, u64, Vec<u8>)> = entries
        .into_iter()
        .map(|(tag, e)| match e {
            Entry::Short(v) => (
                tag,
                3,
                v.len() as u64,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Entry::Long(v) if big => (
                tag,
                16,
                v.len() as u64,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Entry::Long(v) => (
                tag,
                4,
                v.len() as u64,
                v.iter().flat_map(|x| (*x as u32).to_le_bytes()).collect(),
            ),
            Entry::Double(v) => (
                tag,
                12,
                v.len() as u64,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Entry::Ascii(v) => (tag, 2, v.len() as u64, v),
        })
        .collect();
    let inline = if big { 8 } else { 4 };
    // Out-of-line values go first, then the IFD that points at them.
    let mut placed = Vec::new();
    for (_, _, _, bytes) in &encoded {
        if bytes.len() > inline {
            placed.push(Some(file.len() as u64));
            file.extend(bytes);
            if file.len() % 2 == 1 {
                file.push(0);
            }
        } else {
            placed.push(None);
        }
    }
    let ifd = file.len() as u64;
    if big {
        file[8..16].copy_from_slice(&ifd.to_le_bytes());
        file.extend((encoded.len() as u64).to_le_bytes());
    } else {
        file[4..8].copy_from_slice(&(ifd as u32).to_le_bytes());
        file.extend((encoded.len() as u16).to_le_bytes());
    }
    for ((tag, kind, count, bytes), at) in encoded.iter().zip(&placed) {
        file.extend(tag.to_le_bytes());
        file.extend(kind.to_le_bytes());
        let mut field = vec![0u8; inline];
        match at {
            Some(offset) => field.copy_from_slice(&offset.to_le_bytes()[..inline]),
            None => field[..bytes.len()].copy_from_slice(bytes),
        }
        if big {
            file.extend(count.to_le_bytes());
        } else {
            file.extend((*count as u32).to_le_bytes());
        }
        file.extend(field);
    }
    file.extend(vec![0u8; inline]);
    std::fs::write(path, file).unwrap();
}

/// GeoKeys: a directory of (key, value) shorts.
pub fn geokeys(keys: &[(u16, u16)]) -> (u16, Value) {
    let mut v = vec![1, 1, 0, keys.len() as u16];
    for (k, val) in keys {
        v.extend([*k, 0, 1, *val]);
    }
    (34735, Value::Shorts(v))
}

pub fn pixel_scale(x: f64, y: f64) -> (u16, Value) {
    (33550, Value::Doubles(vec![x, y, 0.0]))
}

pub fn tiepoint(x: f64, y: f64) -> (u16, Value) {
    (33922, Value::Doubles(vec![0.0, 0.0, 0.0, x, y, 0.0]))
}

pub fn nodata(text: &str) -> (u16, Value) {
    (42113, Value::Ascii(text.into()))
}

/// GeoKey ids used by the tests.
pub const MODEL_TYPE: u16 = 1024;
pub const RASTER_TYPE: u16 = 1025;
pub const GEOGRAPHIC_TYPE: u16 = 2048;
pub const PROJECTED_CS: u16 = 3072;
pub const PROJ_LINEAR_UNITS: u16 = 3076;
