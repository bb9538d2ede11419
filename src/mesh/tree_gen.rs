//! Procedural trees: trunk and branches as generalised cylinders (rings swept along bent axes, radius
//! tapering), leaves as alpha-masked cards on the twigs. The triangle count is a parameter and is met
//! almost exactly: wood is sized first, the rest goes to leaf cards (2 triangles each). The default,
//! 49,207, is the paper's tree.

use glam::{Quat, Vec2, Vec3};

use super::{material_word, AlphaMode, Mesh, Vertex, FOLIAGE_NORMALS};
use crate::rng::Rng;

/// The paper's tree: 49,207 triangles.
pub const PAPER_TREE_TRIANGLES: u32 = 49_207;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TreeKind {
    /// A spreading deciduous crown on a forked trunk.
    Broadleaf,
    /// A conical crown of whorled, drooping branches on a straight trunk.
    Conifer,
}

/// What to grow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TreeParams {
    pub kind: TreeKind,
    pub seed: u64,
    pub target_triangles: u32,
    pub height_m: f32,
}

impl Default for TreeParams {
    fn default() -> Self {
        Self {
            kind: TreeKind::Broadleaf,
            seed: 1,
            target_triangles: PAPER_TREE_TRIANGLES,
            height_m: 14.0,
        }
    }
}

/// Linear bark colour (≈ sRGB 95, 75, 58).
const BARK: [u8; 4] = [29, 18, 11, 255];
const TRUNK_SIDES: u32 = 12;
const TRUNK_RINGS: u32 = 16;
const BRANCH_SIDES: u32 = 7;
const BRANCH_RINGS: u32 = 7;
const TWIG_SIDES: u32 = 4;
const TWIG_RINGS: u32 = 3;

/// One branch axis, for hanging children and leaves on.
struct Axis {
    start: Vec3,
    dir: Vec3,
    length: f32,
    radius: f32,
}

/// Grows a tree (y up, base at the origin, the trunk reaching 0.3 m below ground so it never floats).
pub fn generate_tree(params: &TreeParams) -> Mesh {
    let mut rng = Rng::new(params.seed);
    let frame = LeafFrame::of(params.kind);
    let mut mesh = Mesh {
        textures: vec![leaf_texture(params.kind, &frame)],
        ..Mesh::default()
    };
    let h = params.height_m.max(1.0);
    let conifer = params.kind == TreeKind::Conifer;
    let trunk = Axis {
        start: Vec3::new(0.0, -0.3, 0.0),
        dir: Vec3::Y,
        length: if conifer { h * 0.95 } else { h * 0.55 },
        radius: h * 0.022,
    };
    sweep(
        &mut mesh,
        &trunk,
        TRUNK_RINGS,
        TRUNK_SIDES,
        0.35,
        0.0,
        &mut rng,
    );

    let branch_count = if conifer { 18 } else { 9 };
    let twigs_per_branch = if conifer { 6 } else { 11 };
    let mut twigs = Vec::new();
    for b in 0..branch_count {
        let t = if conifer {
            0.25 + 0.72 * b as f32 / branch_count as f32
        } else {
            0.7 + 0.3 * b as f32 / branch_count as f32
        };
        let azimuth = b as f32 * 2.39996 + rng.range(-0.3, 0.3); // golden angle
        let (elevation, length) = if conifer {
            (rng.range(-0.35, -0.1), h * 0.42 * (1.0 - t) + 0.6)
        } else {
            (rng.range(0.5, 0.95), h * rng.range(0.38, 0.5))
        };
        let dir = Vec3::new(
            azimuth.cos() * elevation.cos(),
            elevation.sin(),
            azimuth.sin() * elevation.cos(),
        );
        let branch = Axis {
            start: trunk.start + trunk.dir * trunk.length * t,
            dir,
            length,
            radius: trunk.radius * if conifer { 0.35 } else { 0.55 } * (1.0 - 0.5 * t),
        };
        let droop = if conifer { -0.15 } else { 0.12 };
        sweep(
            &mut mesh,
            &branch,
            BRANCH_RINGS,
            BRANCH_SIDES,
            0.3,
            droop,
            &mut rng,
        );
        for k in 0..twigs_per_branch {
            let s = 0.3 + 0.7 * (k as f32 + rng.unit()) / twigs_per_branch as f32;
            let side = Quat::from_axis_angle(branch.dir, rng.range(0.0, std::f32::consts::TAU));
            let out = (side * any_perpendicular(branch.dir)).normalize();
            let dir = (branch.dir * 0.6 + out * 0.8 + Vec3::Y * if conifer { -0.1 } else { 0.3 })
                .normalize();
            let twig = Axis {
                start: point_on(&branch, s, droop),
                dir,
                length: branch.length * rng.range(0.25, 0.4),
                radius: branch.radius * 0.3,
            };
            sweep(&mut mesh, &twig, TWIG_RINGS, TWIG_SIDES, 0.2, 0.0, &mut rng);
            twigs.push(twig);
        }
    }

    add_leaf_cards(&mut mesh, params, &twigs, &frame, &mut rng);
    mesh
}

/// Leaf cards along the twigs, up to the triangle target (`generate_tree`'s last step).
fn add_leaf_cards(
    mesh: &mut Mesh,
    params: &TreeParams,
    twigs: &[Axis],
    frame: &LeafFrame,
    rng: &mut Rng,
) {
    let h = params.height_m.max(1.0);
    let conifer = params.kind == TreeKind::Conifer;
    let wood = mesh.triangle_count() as u32;
    let cards = params.target_triangles.saturating_sub(wood) / 2;
    let leaf_word = material_word(Some(0), AlphaMode::Mask) | FOLIAGE_NORMALS;
    let crown_centre = Vec3::new(0.0, if conifer { h * 0.5 } else { h * 0.72 }, 0.0);
    let card_size = if conifer { h * 0.035 } else { h * 0.03 };
    let twig_count = twigs.len().max(1) as u32;
    for c in 0..cards {
        let twig = &twigs[(c % twig_count) as usize];
        let s = rng.range(0.15, 1.0);
        let centre = twig.start + twig.dir * twig.length * s + random_unit(rng) * card_size * 0.8;
        leaf_card(
            mesh,
            centre,
            card_size * rng.range(0.8, 1.25),
            frame,
            crown_centre,
            leaf_word,
            rng,
        );
    }
}

fn point_on(axis: &Axis, s: f32, droop: f32) -> Vec3 {
    axis.start + axis.dir * axis.length * s + Vec3::Y * droop * axis.length * s * s
}

/// Sweeps a ring of `sides` vertices along the axis (bent by `droop`, wobbled by noise), tapering to
/// `tip` × radius; a closed cone cap at the end.
fn sweep(
    mesh: &mut Mesh,
    axis: &Axis,
    rings: u32,
    sides: u32,
    tip: f32,
    droop: f32,
    rng: &mut Rng,
) {
    let base = mesh.vertices.len() as u32;
    let u = any_perpendicular(axis.dir);
    let v = axis.dir.cross(u);
    let wobble = Vec3::new(rng.range(-1.0, 1.0), 0.0, rng.range(-1.0, 1.0)) * 0.04 * axis.length;
    let word = material_word(None, AlphaMode::Opaque);
    for r in 0..rings {
        let s = r as f32 / (rings - 1) as f32;
        let centre = point_on(axis, s, droop) + wobble * (s * std::f32::consts::PI).sin();
        let radius = axis.radius * (1.0 - (1.0 - tip) * s);
        for k in 0..sides {
            let a = k as f32 / sides as f32 * std::f32::consts::TAU;
            let n = u * a.cos() + v * a.sin();
            mesh.vertices.push(Vertex {
                position: (centre + n * radius).to_array(),
                normal: n.to_array(),
                uv: [k as f32 / sides as f32, s],
                color: BARK,
                material: word,
            });
        }
    }
    for r in 0..rings - 1 {
        for k in 0..sides {
            let a = base + r * sides + k;
            let b = base + r * sides + (k + 1) % sides;
            let (c, d) = (a + sides, b + sides);
            mesh.indices.extend_from_slice(&[a, b, d, a, d, c]);
        }
    }
    // Close the tip with a fan to one apex vertex.
    let apex = mesh.vertices.len() as u32;
    mesh.vertices.push(Vertex {
        position: (point_on(axis, 1.0, droop) + axis.dir * axis.radius * tip).to_array(),
        normal: axis.dir.to_array(),
        uv: [0.5, 1.0],
        color: BARK,
        material: word,
    });
    let last = base + (rings - 1) * sides;
    for k in 0..sides {
        mesh.indices
            .extend_from_slice(&[last + k, last + (k + 1) % sides, apex]);
    }
}

/// A randomly turned card `size` wide in the leaf picture's design space (see [`LeafFrame`]), cut to
/// the frame around its opaque part; its normal leans outward from the crown so the crown shades as a
/// volume, not as a cloud of flat cards.
fn leaf_card(
    mesh: &mut Mesh,
    centre: Vec3,
    size: f32,
    frame: &LeafFrame,
    crown: Vec3,
    word: u32,
    rng: &mut Rng,
) {
    let n = random_unit(rng);
    let t = any_perpendicular(n);
    let b = n.cross(t);
    let spin = rng.range(0.0, std::f32::consts::TAU);
    let (ex, ey) = (
        (t * spin.cos() + b * spin.sin()) * size * 0.5,
        (b * spin.cos() - t * spin.sin()) * size * 0.5,
    );
    let outward = (centre - crown).normalize_or(Vec3::Y);
    let normal = (outward * 0.75 + n * 0.25 + Vec3::Y * 0.2).normalize();
    let tint = rng.range(0.8, 1.1);
    let color = [
        (255.0 * tint.min(1.0)) as u8,
        255,
        (255.0 * tint.min(1.0)) as u8,
        255,
    ];
    let base = mesh.vertices.len() as u32;
    for uv in [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]] {
        let p = frame.design_point(uv);
        mesh.vertices.push(Vertex {
            position: (centre + ex * p.x - ey * p.y).to_array(),
            normal: normal.to_array(),
            uv,
            color,
            material: word,
        });
    }
    mesh.indices
        .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
}

fn any_perpendicular(d: Vec3) -> Vec3 {
    let helper = if d.y.abs() < 0.9 { Vec3::Y } else { Vec3::X };
    d.cross(helper).normalize()
}

fn random_unit(rng: &mut Rng) -> Vec3 {
    let z = rng.range(-1.0, 1.0);
    let a = rng.range(0.0, std::f32::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(r * a.cos(), z, r * a.sin())
}

/// Texels per side of the leaf texture.
const LEAF_TEXTURE_SIDE: u32 = 64;
/// Transparent texels kept around the leaves: more than one, so bilinear filtering (which wraps at the
/// texture's edge) never reaches an opaque texel across the border.
const LEAF_MARGIN_TEXELS: f32 = 1.5;

/// Whether a point of the leaf picture's design space ([-1, 1]² over a card's full width; x along the
/// texture's u, y along its v) is leaf.
fn is_leaf(kind: TreeKind, p: Vec2) -> bool {
    match kind {
        TreeKind::Broadleaf => [
            (0.0f32, 0.2f32, 0.0f32),
            (-0.4, -0.3, 0.6),
            (0.4, -0.3, -0.6),
        ]
        .iter()
        .any(|&(cx, cy, rot)| {
            let q = Vec2::from_angle(rot).rotate(p - Vec2::new(cx, cy));
            (q.x / 0.28).powi(2) + (q.y / 0.5).powi(2) < 1.0
        }),
        TreeKind::Conifer => {
            let stem = p.x.abs() < 0.05;
            let needle = ((p.y * 8.0).fract() - (p.x.abs() * 0.9)).abs() < 0.12 && p.x.abs() < 0.8;
            (stem || needle) && p.y.abs() < 0.92
        }
    }
}

/// The part of the design space a card and its texture cover: the leaves' bounding box with a margin.
///
/// Why not the whole square: a broadleaf card's leaves fill 29 % of it, and the rasteriser pays for
/// every pixel of a card, leaf or not (a crown is dozens of cards deep). The box is 58 % of the
/// square, and what the leaves look like is unchanged: they keep their size, and every texel that
/// can pass the alpha test, at any mip level, lies on the card, because the texture is the card.
#[derive(Clone, Copy, Debug, PartialEq)]
struct LeafFrame {
    min: Vec2,
    max: Vec2,
}

impl LeafFrame {
    /// Found on a grid 8× finer than the texture (a leaf narrower than that step could slip between
    /// samples, but the margin is 12 steps wide).
    fn of(kind: TreeKind) -> Self {
        let steps = LEAF_TEXTURE_SIDE * 8;
        let step = 2.0 / steps as f32;
        let (mut min, mut max) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
        for j in 0..=steps {
            for i in 0..=steps {
                let p = Vec2::new(i as f32, j as f32) * step - 1.0;
                if is_leaf(kind, p) {
                    min = min.min(p);
                    max = max.max(p);
                }
            }
        }
        // Each axis's texel size follows from the frame it lands in: margin m of a frame whose
        // leaves span s is m·(s + 2·margin)/side, solved for the margin.
        let span = (max - min).max(Vec2::splat(step));
        let side = LEAF_TEXTURE_SIDE as f32;
        let margin = span * LEAF_MARGIN_TEXELS / (side - 2.0 * LEAF_MARGIN_TEXELS) + step;
        Self {
            min: (min - margin).max(Vec2::splat(-1.0)),
            max: (max + margin).min(Vec2::splat(1.0)),
        }
    }

    /// The design-space point at texture coordinates `uv`.
    fn design_point(&self, uv: [f32; 2]) -> Vec2 {
        self.min + (self.max - self.min) * Vec2::from_array(uv)
    }
}

/// The card texture over `frame`: a few leaves (broadleaf) or a spray of needles (conifer),
/// alpha-masked.
fn leaf_texture(kind: TreeKind, frame: &LeafFrame) -> image::RgbaImage {
    let side = LEAF_TEXTURE_SIDE;
    image::RgbaImage::from_fn(side, side, |x, y| {
        let uv = [
            (x as f32 + 0.5) / side as f32,
            (y as f32 + 0.5) / side as f32,
        ];
        let p = frame.design_point(uv);
        let shade = 0.75 + 0.25 * (1.0 - p.length()).clamp(0.0, 1.0);
        let (r, g, b) = match kind {
            TreeKind::Broadleaf => (70.0, 120.0, 40.0),
            TreeKind::Conifer => (40.0, 85.0, 45.0),
        };
        image::Rgba([
            (r * shade) as u8,
            (g * shade) as u8,
            (b * shade) as u8,
            if is_leaf(kind, p) { 255 } else { 0 },
        ])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const KINDS: [TreeKind; 2] = [TreeKind::Broadleaf, TreeKind::Conifer];

    #[test]
    fn every_leaf_point_of_the_square_card_lies_inside_the_frame() {
        for kind in KINDS {
            let frame = LeafFrame::of(kind);
            let n = 1500;
            for j in 0..=n {
                for i in 0..=n {
                    let p = Vec2::new(i as f32, j as f32) * (2.0 / n as f32) - 1.0;
                    if is_leaf(kind, p) {
                        assert!(
                            p.cmpge(frame.min).all() && p.cmple(frame.max).all(),
                            "{kind:?}: leaf at {p} outside {frame:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_leaf_texture_fills_its_card_but_for_a_transparent_border() {
        for kind in KINDS {
            let frame = LeafFrame::of(kind);
            let texture = leaf_texture(kind, &frame);
            let side = texture.width();
            let (mut lo, mut hi) = ([side; 2], [0u32; 2]);
            for (x, y, p) in texture.enumerate_pixels() {
                if p[3] == 0 {
                    continue;
                }
                lo = [lo[0].min(x), lo[1].min(y)];
                hi = [hi[0].max(x), hi[1].max(y)];
            }
            // One transparent texel at least on every side (bilinear wraps at the edge), at most
            // three where the square allows it: the card is no larger than its leaves need.
            for axis in 0..2 {
                let before = lo[axis];
                let after = side - 1 - hi[axis];
                assert!(
                    before >= 1 && after >= 1,
                    "{kind:?}: leaves touch the border"
                );
                let square_edge = [frame.min[axis] <= -1.0, frame.max[axis] >= 1.0];
                assert!(
                    (before <= 3 || square_edge[0]) && (after <= 3 || square_edge[1]),
                    "{kind:?}: {before} and {after} empty texels along axis {axis}"
                );
            }
        }
        // The share of the whole square the broadleaf's card keeps.
        let broadleaf = LeafFrame::of(TreeKind::Broadleaf);
        let size = broadleaf.max - broadleaf.min;
        assert!(size.x * size.y / 4.0 < 0.62);
    }
}
