//! One tile as a float32 GeoTIFF: Deflate-compressed, NaN for null (declared in `GDAL_NODATA`),
//! pixel scale and tie point in the map's own metres (x east, rows southward; PixelIsArea, the
//! default), so any GeoTIFF reader places it; no coordinate system is declared (the index says where the map came from).

use std::io::Cursor;

use anyhow::{Context, Result};
use glam::DVec2;
use tiff::decoder::{Decoder, DecodingResult};
use tiff::encoder::{colortype, compression::DeflateLevel, Compression, TiffEncoder};
use tiff::tags::Tag;

/// Encodes `side × side` row-major samples; `origin_m` is the ground position (x, z) of the first,
/// `step_m` the distance between samples.
pub fn encode(samples: &[f32], side: u32, origin_m: DVec2, step_m: DVec2) -> Result<Vec<u8>> {
    let mut bytes = Cursor::new(Vec::new());
    let mut encoder =
        TiffEncoder::new(&mut bytes)?.with_compression(Compression::Deflate(DeflateLevel::Fast));
    let mut image = encoder.new_image::<colortype::Gray32Float>(side, side)?;
    image
        .encoder()
        .write_tag(Tag::ModelPixelScaleTag, &[step_m.x, step_m.y, 0.0][..])?;
    // GeoTIFF's default raster type is PixelIsArea: the tie point is the first cell's outer
    // corner, half a step before its sample. Model y grows northward; our rows run south (+z).
    let corner = origin_m - 0.5 * step_m;
    image.encoder().write_tag(
        Tag::ModelTiepointTag,
        &[0.0, 0.0, 0.0, corner.x, -corner.y, 0.0][..],
    )?;
    image.encoder().write_tag(Tag::GdalNodata, "nan")?;
    image.write_data(samples)?;
    Ok(bytes.into_inner())
}

/// Decodes a tile written by [`encode`] (`name`, its path or URL, goes into errors), checking it
/// is `side × side` float samples.
pub fn decode(bytes: Vec<u8>, name: &str, side: u32) -> Result<Vec<f32>> {
    let mut decoder =
        Decoder::new(Cursor::new(bytes)).with_context(|| format!("{name}: not a TIFF tile"))?;
    let size = decoder
        .dimensions()
        .with_context(|| format!("{name}: unreadable tile"))?;
    if size != (side, side) {
        anyhow::bail!(
            "{name}: tile is {}×{} samples, the index says {side}×{side}",
            size.0,
            size.1
        );
    }
    match decoder
        .read_image()
        .with_context(|| format!("{name}: unreadable tile"))?
    {
        DecodingResult::F32(samples) => Ok(samples),
        _ => anyhow::bail!("{name}: tile samples are not float32"),
    }
}
