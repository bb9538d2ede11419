//! Billboard clouds (Décoret, Durand, Sillion & Dorsey 2003) for leaf cards: a coarser foliage level
//! made of a few planes, each carrying a re-baked texture of the cards it absorbed.
//!
//! Why not fewer cards: thinning keeps a share of the cards and grows them, so a crown keeps its area
//! but not *which* pixels its leaves cover, and its error (the grown cards' corners) is large: the
//! broadleaf's thinned levels moved leaves by 0.34, 0.86 and 2.0 m. A plane keeps every leaf, only
//! flattened onto it: each card whose corners all lie within `ε` of the plane is projected onto it,
//! and the plane is then centred in its cards' extent, so every leaf point moves by at most that
//! half-extent `h ≤ ε`, and every opaque texel came from a leaf point at most `h` plus a texel's
//! diagonal away (a texel is opaque where any of its samples is leaf). That two-sided bound, the
//! largest over the planes, is the level's error, exact by construction;
//! `tests/billboard_clouds.rs` measures it on sampled points.
//!
//! Planes are chosen greedily: among 96 normal directions (and the axes) and offsets in steps of `ε / 2`, the plane
//! that can absorb the most projected card area (a card whose normal is within 60° of the plane's) is
//! taken, its cards removed, and so on until no plane absorbs more than a few cards; those left are
//! kept as they are. The texture is baked by [`super::cloud_bake`].

use glam::Vec3;

use super::cloud_bake::{bake, Card, CardPlane};
use super::foliage::cards;
use super::Mesh;

/// A foliage level built as a billboard cloud.
pub struct BillboardCloud {
    /// The planes' quads and the cards no plane took; material words name layers from the
    /// `layer_base` given to [`billboard_cloud`].
    pub mesh: Mesh,
    /// The planes' baked textures (sRGB RGBA8, alpha-masked), one per layer.
    pub textures: Vec<image::RgbaImage>,
    /// Largest distance, model metres, between a leaf point and the level's surface either way: the
    /// farthest any card's corner lies from its plane (at most `ε`) plus a texel's diagonal.
    pub error_m: f32,
    pub planes: usize,
    /// Cards copied unchanged (no plane worth making held them).
    pub kept_cards: usize,
}

/// Plane normals tried: this many directions over a hemisphere (about 12° apart), and the axes.
const DIRECTIONS: usize = 96;
/// A card joins a plane only if its normal is within 60° of the plane's: flatter, and the card
/// would shrink to a sliver seen from the plane's side.
const MIN_FACING: f32 = 0.5;
/// A plane must absorb at least this many cards' worth of projected area to be made.
const MIN_CARDS_PER_PLANE: f32 = 3.0;
/// Texel size as a fraction of `ε`.
pub const TEXEL_PER_EPSILON: f32 = 0.5;

/// Builds a billboard cloud of `foliage` (alpha-masked cards whose material words name layers of
/// `textures`) with planes within `epsilon_m` of their cards.
pub fn billboard_cloud(
    foliage: &Mesh,
    textures: &[image::RgbaImage],
    epsilon_m: f32,
    layer_base: u32,
) -> BillboardCloud {
    let cards = describe_cards(foliage);
    let planes = choose_planes(&cards, epsilon_m);
    let assigned: Vec<bool> = {
        let mut a = vec![false; cards.len()];
        for plane in &planes {
            for &c in &plane.cards {
                a[c] = true;
            }
        }
        a
    };
    let texel = epsilon_m * TEXEL_PER_EPSILON;
    let flattening = planes.iter().map(|p| p.half_extent).fold(0.0f32, f32::max);
    let baked = bake(foliage, textures, &cards, &planes, texel, layer_base);
    let mut mesh = baked.mesh;
    let mut kept_cards = 0;
    let mut kept = Mesh {
        vertices: foliage.vertices.clone(),
        ..Mesh::default()
    };
    for (card, _) in cards.iter().zip(&assigned).filter(|(_, &a)| !a) {
        kept_cards += 1;
        for &t in &card.triangles {
            kept.indices
                .extend_from_slice(&foliage.indices[t as usize * 3..t as usize * 3 + 3]);
        }
    }
    kept.compact();
    mesh.append(&kept);
    BillboardCloud {
        mesh,
        textures: baked.textures,
        error_m: if planes.is_empty() {
            0.0
        } else {
            flattening + texel * std::f32::consts::SQRT_2
        },
        planes: planes.len(),
        kept_cards,
    }
}

fn describe_cards(foliage: &Mesh) -> Vec<Card> {
    cards(foliage)
        .into_iter()
        .map(|triangles| {
            let (mut normal, mut area) = (Vec3::ZERO, 0.0);
            let mut corners = Vec::new();
            for &t in &triangles {
                let tri: [u32; 3] = std::array::from_fn(|k| foliage.indices[t as usize * 3 + k]);
                let p = tri.map(|i| Vec3::from_array(foliage.vertices[i as usize].position));
                let cross = (p[1] - p[0]).cross(p[2] - p[0]);
                normal += cross;
                area += cross.length() * 0.5;
                corners.extend_from_slice(&p);
            }
            Card {
                triangles,
                corners,
                normal: normal.normalize_or(Vec3::Y),
                area,
            }
        })
        .collect()
}

/// The three axes (flat-lying and upright cards are common in authored foliage) and unit vectors
/// over the hemisphere z > 0 on a Fibonacci spiral (a plane's normal and its opposite are the same
/// plane).
fn directions() -> Vec<Vec3> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let spiral = (0..DIRECTIONS).map(|i| {
        let z = (i as f32 + 0.5) / DIRECTIONS as f32;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let a = golden * i as f32;
        Vec3::new(r * a.cos(), r * a.sin(), z)
    });
    [Vec3::X, Vec3::Y, Vec3::Z]
        .into_iter()
        .chain(spiral)
        .collect()
}

/// The offsets tried along each direction: bins `step` wide over `[-reach, reach]`.
struct Bins {
    reach: f32,
    step: f32,
    count: usize,
}

impl Bins {
    fn centre(&self, b: usize) -> f32 {
        -self.reach + (b as f32 + 0.5) * self.step
    }
    /// The bins whose centre lies in `[lo, hi]`.
    fn within(&self, lo: f32, hi: f32) -> std::ops::Range<usize> {
        let first = ((lo + self.reach) / self.step - 0.5).ceil().max(0.0) as usize;
        let last = ((hi + self.reach) / self.step - 0.5).floor();
        if last < 0.0 {
            return 0..0;
        }
        first..(last as usize + 1).min(self.count)
    }
}

/// The offsets of planes along `d` (relative to `centre`) that hold every corner of `card` within `ε`,
/// or `None` when it faces `d` too obliquely or is too thick along it.
fn valid_offsets(card: &Card, d: Vec3, centre: Vec3, epsilon: f32) -> Option<(f32, f32)> {
    if card.normal.dot(d).abs() < MIN_FACING {
        return None;
    }
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for &p in &card.corners {
        let s = (p - centre).dot(d);
        lo = lo.min(s);
        hi = hi.max(s);
    }
    (hi - lo <= 2.0 * epsilon).then_some((hi - epsilon, lo + epsilon))
}

/// Greedy plane choice (see the module's comment). Planes come back with offsets relative to the
/// origin of model space.
fn choose_planes(cards: &[Card], epsilon: f32) -> Vec<CardPlane> {
    if cards.is_empty() || epsilon <= 0.0 {
        return Vec::new();
    }
    let dirs = directions();
    let mut bounds = super::Aabb::EMPTY;
    for p in cards.iter().flat_map(|c| &c.corners) {
        bounds.include(*p);
    }
    let centre = bounds.centre();
    let step = epsilon * 0.5;
    let reach = bounds.size().length() * 0.5 + epsilon;
    let bins = Bins {
        reach,
        step,
        count: (2.0 * reach / step).ceil() as usize + 1,
    };
    let mut weight = vec![0f64; dirs.len() * bins.count];
    let add = |weight: &mut [f64], card: &Card, sign: f64| {
        for (k, &d) in dirs.iter().enumerate() {
            if let Some((lo, hi)) = valid_offsets(card, d, centre, epsilon) {
                let w = f64::from(card.area * card.normal.dot(d).abs()) * sign;
                for b in bins.within(lo, hi) {
                    weight[k * bins.count + b] += w;
                }
            }
        }
    };
    for card in cards {
        add(&mut weight, card, 1.0);
    }
    let mean_area = cards.iter().map(|c| c.area).sum::<f32>() / cards.len() as f32;
    let min_weight = f64::from(mean_area * MIN_CARDS_PER_PLANE * 0.7);
    let mut taken = vec![false; cards.len()];
    let mut planes = Vec::new();
    loop {
        let (best, &w) = weight
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .expect("at least one bin");
        if w < min_weight {
            break;
        }
        let (k, b) = (best / bins.count, best % bins.count);
        let (d, offset) = (dirs[k], bins.centre(b));
        let mut members = Vec::new();
        for (c, card) in cards.iter().enumerate() {
            if !taken[c]
                && valid_offsets(card, d, centre, epsilon)
                    .is_some_and(|(lo, hi)| lo <= offset && offset <= hi)
            {
                taken[c] = true;
                members.push(c);
                add(&mut weight, card, -1.0);
            }
        }
        if members.is_empty() {
            // Rounding left weight in a bin no card now holds.
            weight[best] = 0.0;
            continue;
        }
        // Centre the plane in its cards' extent along d: they all lie within ε of the bin's offset,
        // so within half their extent of the middle, which is never more.
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for p in members.iter().flat_map(|&c| &cards[c].corners) {
            let s = p.dot(d);
            lo = lo.min(s);
            hi = hi.max(s);
        }
        planes.push(CardPlane {
            normal: d,
            offset: 0.5 * (lo + hi),
            half_extent: 0.5 * (hi - lo),
            cards: members,
        });
    }
    planes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{material_word, AlphaMode, Vertex};

    /// `n` square cards 0.4 m wide, turned about y, at height `y(i)`, in a 10 m square.
    fn cards_at(n: u32, y: impl Fn(u32) -> f32) -> Mesh {
        let mut mesh = Mesh::default();
        let word = material_word(None, AlphaMode::Mask);
        for i in 0..n {
            let centre = Vec3::new((i % 10) as f32, y(i), (i / 10) as f32);
            let spin = i as f32 * 0.7;
            let (ex, ez) = (
                Vec3::new(spin.cos(), 0.0, spin.sin()) * 0.2,
                Vec3::new(-spin.sin(), 0.0, spin.cos()) * 0.2,
            );
            let base = mesh.vertices.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                mesh.vertices.push(Vertex {
                    position: (centre + ex * a + ez * b).to_array(),
                    normal: [0.0, 1.0, 0.0],
                    uv: [0.5 + 0.5 * a, 0.5 + 0.5 * b],
                    color: [255; 4],
                    material: word,
                });
            }
            mesh.indices
                .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
        }
        mesh
    }

    #[test]
    fn cards_in_one_plane_make_one_plane_and_cards_far_apart_in_depth_two() {
        let flat = billboard_cloud(&cards_at(100, |_| 2.0), &[], 0.5, 0);
        assert_eq!((flat.planes, flat.kept_cards), (1, 0));
        // Flat cards on their plane: only the texels' own error remains.
        let texel = 0.5 * TEXEL_PER_EPSILON;
        assert!((flat.error_m - texel * std::f32::consts::SQRT_2).abs() < 1e-4);
        // Untextured cards are wholly opaque: every 7 m cell they reach has a quad, far fewer
        // than the 100 cards' 200 triangles.
        assert!(flat.mesh.triangle_count() > 0 && flat.mesh.triangle_count() < 100);
        let layered = billboard_cloud(
            &cards_at(100, |i| if i % 2 == 0 { 2.0 } else { 5.0 }),
            &[],
            0.05,
            0,
        );
        assert_eq!((layered.planes, layered.kept_cards), (2, 0));
        // A card on its own: not worth a plane, kept as it is.
        let lone = billboard_cloud(&cards_at(1, |_| 2.0), &[], 0.05, 0);
        assert_eq!((lone.planes, lone.kept_cards), (0, 1));
        assert_eq!(lone.mesh.triangle_count(), 2);
    }

    #[test]
    fn the_cloud_quads_lie_on_their_planes_and_carry_the_atlas_flags() {
        let cloud = billboard_cloud(&cards_at(50, |_| 3.0), &[], 0.1, 7);
        for v in &cloud.mesh.vertices {
            // Centred on the cards, which all lie at y = 3.
            assert!((v.position[1] - 3.0).abs() < 1e-4, "{:?}", v.position);
            assert_ne!(v.material & crate::mesh::BAKED_NORMALS, 0);
            assert!(v.material & 0xffff > 7);
        }
        assert!(cloud.textures.len().is_multiple_of(2));
    }
}
