//! The texture and quads of a billboard cloud's planes (see [`super::billboard_cloud`]).
//!
//! Each plane is cut into square cells of 28 × 28 texels on a grid of its own; a cell that some card
//! reaches gets a 32 × 32 slot of an atlas layer (the 2-texel border holds the neighbouring cells'
//! texels, so bilinear filtering and the first mips never mix in another slot's), and one quad
//! clipped to the texels its leaves cover. Cards are projected onto the plane and rasterised with
//! 4 × 4 samples a texel, alpha-tested against their own texture as the mesh shader would; a texel
//! is opaque where any sample is leaf, its colour their mean (linear, texture × vertex colour), and
//! its normal the mean of the leaves it holds, in a layer of its own after the colour
//! (`BAKED_NORMALS`): a crown's light and dark leaves come from the cards' own normals, so it keeps
//! the speckle of its leaves rather than one flat tone per quad. The shader lights these quads by
//! that layer alone, so their vertex normal is just the plane's.

use std::collections::HashMap;

use glam::{Vec2, Vec3};
use image::RgbaImage;

use super::{material_word, AlphaMode, Mesh, Vertex, BAKED_NORMALS, FOLIAGE_NORMALS};

/// One connected piece of the foliage: its triangles, corners, facing and area.
pub(super) struct Card {
    pub triangles: Vec<u32>,
    pub corners: Vec<Vec3>,
    /// Unit geometric normal of the card's plane (area-weighted over its triangles).
    pub normal: Vec3,
    pub area: f32,
}

/// A plane of the cloud: points `p` with `p · normal = offset`, and the cards projected onto it.
pub(super) struct CardPlane {
    pub normal: Vec3,
    pub offset: f32,
    /// The farthest any of its cards' corners lies from it.
    pub half_extent: f32,
    pub cards: Vec<usize>,
}

pub(super) struct Baked {
    pub mesh: Mesh,
    pub textures: Vec<RgbaImage>,
}

pub(super) const LAYER_SIDE: u32 = 512;
const SLOT: u32 = 32;
const GUTTER: u32 = 2;
const INTERIOR: u32 = SLOT - 2 * GUTTER;
const SLOTS_PER_ROW: u32 = LAYER_SIDE / SLOT;
const SLOTS_PER_LAYER: u32 = SLOTS_PER_ROW * SLOTS_PER_ROW;
const ALPHA_CUTOFF: u8 = 128;

/// Samples per texel side (so 16 a texel).
const SAMPLES: u32 = 4;

/// One texel of a layer being baked: which of its 16 samples a leaf covers, and their colour sum.
#[derive(Clone, Copy, Default)]
struct Texel {
    mask: u16,
    linear: [f32; 3],
    /// Sum of the covered samples' model-space normals.
    normal: Vec3,
}

/// A cell of one plane: its slot and the covered interior texels' bounds.
struct Cell {
    slot: u32,
    covered: Option<[u32; 4]>,
}

struct PlaneFrame {
    tangent: Vec3,
    bitangent: Vec3,
    normal: Vec3,
    offset: f32,
}

impl PlaneFrame {
    fn of(plane: &CardPlane) -> Self {
        let n = plane.normal;
        let helper = if n.y.abs() < 0.9 { Vec3::Y } else { Vec3::X };
        let tangent = n.cross(helper).normalize();
        Self {
            tangent,
            bitangent: n.cross(tangent),
            normal: n,
            offset: plane.offset,
        }
    }
    fn project(&self, p: Vec3) -> Vec2 {
        Vec2::new(p.dot(self.tangent), p.dot(self.bitangent))
    }
    fn point(&self, uv: Vec2) -> Vec3 {
        self.normal * self.offset + self.tangent * uv.x + self.bitangent * uv.y
    }
}

/// Bakes every plane's cells into atlas layers and makes their quads.
pub(super) fn bake(
    foliage: &Mesh,
    textures: &[RgbaImage],
    cards: &[Card],
    planes: &[CardPlane],
    texel: f32,
    layer_base: u32,
) -> Baked {
    let mut layers: Vec<Vec<Texel>> = Vec::new();
    let mut mesh = Mesh::default();
    let mut next_slot = 0u32;
    let decode = crate::srgb::to_linear_table();
    for plane in planes {
        let frame = PlaneFrame::of(plane);
        let mut cells = plane_cells(cards, plane, &frame, texel, &mut next_slot);
        while layers.len() < next_slot.div_ceil(SLOTS_PER_LAYER) as usize {
            layers.push(vec![Texel::default(); (LAYER_SIDE * LAYER_SIDE) as usize]);
        }
        for &c in &plane.cards {
            for &t in &cards[c].triangles {
                let tri: [u32; 3] = std::array::from_fn(|k| foliage.indices[t as usize * 3 + k]);
                let v = tri.map(|i| foliage.vertices[i as usize]);
                let source = Source::of(&v, textures, &decode);
                raster_triangle(&v, &frame, texel, &source, &mut cells, &mut layers);
            }
        }
        add_quads(&mut mesh, &cells, &frame, texel, layer_base);
    }
    let textures = layers
        .iter()
        .flat_map(|l| {
            let (colour, normals) = resolve_layer(l);
            [colour, normals]
        })
        .collect();
    Baked { mesh, textures }
}

/// Cell index of plane coordinate `x` (cells are `INTERIOR` texels wide, from 0).
fn cell_of(x: f32, texel: f32) -> i32 {
    (x / (texel * INTERIOR as f32)).floor() as i32
}

/// The cells the plane's cards reach, each with a fresh slot.
fn plane_cells(
    cards: &[Card],
    plane: &CardPlane,
    frame: &PlaneFrame,
    texel: f32,
    next_slot: &mut u32,
) -> HashMap<(i32, i32), Cell> {
    let mut cells: HashMap<(i32, i32), Cell> = HashMap::new();
    for &c in &plane.cards {
        let card = &cards[c];
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for &p in &card.corners {
            let q = frame.project(p);
            lo = lo.min(q);
            hi = hi.max(q);
        }
        for i in cell_of(lo.x, texel)..=cell_of(hi.x, texel) {
            for j in cell_of(lo.y, texel)..=cell_of(hi.y, texel) {
                cells.entry((i, j)).or_insert_with(|| {
                    *next_slot += 1;
                    Cell {
                        slot: *next_slot - 1,
                        covered: None,
                    }
                });
            }
        }
    }
    cells
}

/// Where a card's colour and alpha come from (a texture layer, sRGB, times its vertex colour), and
/// its shading normal.
struct Source<'a> {
    texture: Option<&'a RgbaImage>,
    tint: [f32; 4],
    normal: Vec3,
    decode: &'a [f32; 256],
}

impl<'a> Source<'a> {
    fn of(v: &[Vertex; 3], textures: &'a [RgbaImage], decode: &'a [f32; 256]) -> Self {
        let layer = v[0].material & 0xffff;
        Self {
            texture: (layer > 0)
                .then(|| textures.get(layer as usize - 1))
                .flatten(),
            tint: v[0].color.map(|c| f32::from(c) / 255.0),
            normal: v
                .iter()
                .map(|v| Vec3::from_array(v.normal))
                .sum::<Vec3>()
                .normalize_or(Vec3::Y),
            decode,
        }
    }
    /// Linear colour where the leaf passes the alpha test at `uv`, else `None`.
    fn sample(&self, uv: Vec2) -> Option<[f32; 3]> {
        let (rgb, alpha) = match self.texture {
            Some(t) => {
                let x = ((uv.x.rem_euclid(1.0) * t.width() as f32) as u32).min(t.width() - 1);
                let y = ((uv.y.rem_euclid(1.0) * t.height() as f32) as u32).min(t.height() - 1);
                let p = t.get_pixel(x, y);
                (
                    [0, 1, 2].map(|c| self.decode[p[c] as usize]),
                    f32::from(p[3]) / 255.0,
                )
            }
            None => ([1.0; 3], 1.0),
        };
        (alpha * self.tint[3] >= f32::from(ALPHA_CUTOFF) / 255.0)
            .then(|| [0, 1, 2].map(|c| rgb[c] * self.tint[c]))
    }
}

/// Rasterises one card triangle, projected onto the plane, into every cell slot it reaches
/// (interior and border texels).
fn raster_triangle(
    v: &[Vertex; 3],
    frame: &PlaneFrame,
    texel: f32,
    source: &Source,
    cells: &mut HashMap<(i32, i32), Cell>,
    layers: &mut [Vec<Texel>],
) {
    let q = v.map(|v| frame.project(Vec3::from_array(v.position)) / texel);
    let uv = v.map(|v| Vec2::from_array(v.uv));
    let area = (q[1] - q[0]).perp_dot(q[2] - q[0]);
    if area.abs() < 1e-12 {
        return;
    }
    let (lo, hi) = (q[0].min(q[1]).min(q[2]), q[0].max(q[1]).max(q[2]));
    let n = INTERIOR as f32;
    let g = GUTTER as f32;
    let (ci0, ci1) = (
        ((lo.x - g) / n).floor() as i32,
        ((hi.x + g) / n).floor() as i32,
    );
    let (cj0, cj1) = (
        ((lo.y - g) / n).floor() as i32,
        ((hi.y + g) / n).floor() as i32,
    );
    for ci in ci0..=ci1 {
        for cj in cj0..=cj1 {
            let Some(cell) = cells.get_mut(&(ci, cj)) else {
                continue;
            };
            // Slot texel (x, y) covers plane texels [ci·n + x − g, +1).
            let origin = Vec2::new(ci as f32 * n - g, cj as f32 * n - g);
            let x0 = ((lo - origin).floor().max(Vec2::ZERO)).as_uvec2();
            let x1 = ((hi - origin).ceil().min(Vec2::splat(SLOT as f32))).as_uvec2();
            let layer = &mut layers[(cell.slot / SLOTS_PER_LAYER) as usize];
            let within = cell.slot % SLOTS_PER_LAYER;
            let (sx, sy) = (
                (within % SLOTS_PER_ROW) * SLOT,
                (within / SLOTS_PER_ROW) * SLOT,
            );
            for y in x0.y..x1.y {
                for x in x0.x..x1.x {
                    let texel_index = ((sy + y) * LAYER_SIDE + sx + x) as usize;
                    let mut hit = false;
                    for s in 0..SAMPLES * SAMPLES {
                        if layer[texel_index].mask & (1 << s) != 0 {
                            continue;
                        }
                        let step = 1.0 / SAMPLES as f32;
                        let p = origin
                            + Vec2::new(x as f32, y as f32)
                            + Vec2::new(
                                ((s % SAMPLES) as f32 + 0.5) * step,
                                ((s / SAMPLES) as f32 + 0.5) * step,
                            );
                        let w1 = (p - q[0]).perp_dot(q[2] - q[0]) / -area;
                        let w2 = (q[1] - q[0]).perp_dot(p - q[0]) / area;
                        let w0 = 1.0 - w1 - w2;
                        if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                            continue;
                        }
                        let Some(rgb) = source.sample(uv[0] * w0 + uv[1] * w1 + uv[2] * w2) else {
                            continue;
                        };
                        let t = &mut layer[texel_index];
                        t.mask |= 1 << s;
                        for (sum, c) in t.linear.iter_mut().zip(rgb) {
                            *sum += c;
                        }
                        t.normal += source.normal;
                        hit = true;
                    }
                    let interior = (GUTTER..GUTTER + INTERIOR).contains(&x)
                        && (GUTTER..GUTTER + INTERIOR).contains(&y);
                    if hit && interior {
                        let (ix, iy) = (x - GUTTER, y - GUTTER);
                        let c = cell.covered.get_or_insert([ix, iy, ix, iy]);
                        *c = [c[0].min(ix), c[1].min(iy), c[2].max(ix), c[3].max(iy)];
                    }
                }
            }
        }
    }
}

/// One quad per covered cell, a texel wider than its leaves each side (within the cell).
fn add_quads(
    mesh: &mut Mesh,
    cells: &HashMap<(i32, i32), Cell>,
    frame: &PlaneFrame,
    texel: f32,
    layer_base: u32,
) {
    let n = INTERIOR as f32;
    let mut keys: Vec<_> = cells.keys().copied().collect();
    keys.sort_unstable();
    for (ci, cj) in keys {
        let cell = &cells[&(ci, cj)];
        let Some([x0, y0, x1, y1]) = cell.covered else {
            continue;
        };
        let (x0, y0) = (x0.saturating_sub(1), y0.saturating_sub(1));
        let (x1, y1) = ((x1 + 2).min(INTERIOR), (y1 + 2).min(INTERIOR));
        let within = cell.slot % SLOTS_PER_LAYER;
        let (sx, sy) = (
            (within % SLOTS_PER_ROW) * SLOT,
            (within / SLOTS_PER_ROW) * SLOT,
        );
        // Each atlas layer is a colour layer and, after it, its normals.
        let layer = layer_base + 2 * (cell.slot / SLOTS_PER_LAYER);
        let material =
            material_word(Some(layer), AlphaMode::Mask) | FOLIAGE_NORMALS | BAKED_NORMALS;
        let base = mesh.vertices.len() as u32;
        for (x, y) in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] {
            let plane_uv =
                (Vec2::new(ci as f32 * n, cj as f32 * n) + Vec2::new(x as f32, y as f32)) * texel;
            let atlas = Vec2::new(
                (sx + GUTTER + x) as f32 / LAYER_SIDE as f32,
                (sy + GUTTER + y) as f32 / LAYER_SIDE as f32,
            );
            mesh.vertices.push(Vertex {
                position: frame.point(plane_uv).to_array(),
                normal: frame.normal.to_array(),
                uv: atlas.to_array(),
                color: [255; 4],
                material,
            });
        }
        mesh.indices
            .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
}

/// A baked layer as sRGB RGBA8: colour = the covered samples' mean; opaque wherever any sample is
/// covered. That keeps the error bound both ways (a leaf narrower than a texel still has an opaque
/// texel within a texel's diagonal, and an opaque texel a leaf as near), and, like level 0's cards
/// at a distance, it errs towards covering more rather than letting thin leaves vanish.
fn resolve_layer(texels: &[Texel]) -> (RgbaImage, RgbaImage) {
    let mut image = RgbaImage::new(LAYER_SIDE, LAYER_SIDE);
    for (p, t) in image.pixels_mut().zip(texels) {
        let n = t.mask.count_ones();
        if n == 0 {
            continue;
        }
        let rgb = t.linear.map(|c| crate::srgb::from_linear(c / n as f32));
        *p = image::Rgba([rgb[0], rgb[1], rgb[2], 255]);
    }
    (image, normal_layer(texels))
}

/// The texels' mean normals, sRGB-encoded `(n + 1) / 2`; a texel no leaf covers takes its slot's
/// mean, so filtering and mips blend towards the same leaves' normals.
fn normal_layer(texels: &[Texel]) -> RgbaImage {
    let encode = |n: Vec3| {
        let c = (n.normalize_or(Vec3::Y) + 1.0) * 0.5;
        image::Rgba([
            crate::srgb::from_linear(c.x),
            crate::srgb::from_linear(c.y),
            crate::srgb::from_linear(c.z),
            255,
        ])
    };
    let mut image = RgbaImage::new(LAYER_SIDE, LAYER_SIDE);
    for slot in 0..SLOTS_PER_LAYER {
        let (sx, sy) = ((slot % SLOTS_PER_ROW) * SLOT, (slot / SLOTS_PER_ROW) * SLOT);
        let at = |x: u32, y: u32| &texels[((sy + y) * LAYER_SIDE + sx + x) as usize];
        let mut mean = Vec3::ZERO;
        for y in 0..SLOT {
            for x in 0..SLOT {
                mean += at(x, y).normal;
            }
        }
        for y in 0..SLOT {
            for x in 0..SLOT {
                let t = at(x, y);
                let n = if t.mask == 0 { mean } else { t.normal };
                image.put_pixel(sx + x, sy + y, encode(n));
            }
        }
    }
    image
}
