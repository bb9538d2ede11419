//! The directions a tree's impostor is captured from, and the error of showing one of them.
//!
//! Views lie on a hemi-octahedral grid: the upper hemisphere (model space, +y up) folded onto the
//! square [-1, 1]², with [`VIEWS_PER_SIDE`]² views at the grid's points. A viewing direction takes
//! the view at the nearest point of the square. The rule is twinned in mesh.wgsl (`vs_impostor`).
//! A direction below the horizon is first put on the horizon.
//!
//! The error bound. Take a model point `p` within the crown's sphere (radius `R`) and the view
//! `d_c` chosen for the true direction `d`. The card puts `p` on the plane through the sphere's
//! centre facing `d_c`, so it moves `p` by `(p − c)·d_c` along `d_c`: at most the view's depth
//! `h` (level 0's farthest reach along it, at most `R`). Seen from `d`, that move shows as at
//! most `h · sin(angle(d, d_c) + l / D)`, where `l / D` is how far the ray to `p` turns from `d`
//! across the crown (`l` the point's offset across the view, `D` the distance). With
//! `|(p − c)·d_c| · l ≤ R²` inside the sphere (the depth is along `d_c`, the offset across `d`, so
//! the two are not quite orthogonal and `R² / 2` would not hold), that is at most
//! `h · θ + R² / D`. Then add a texel, for the capture's sampling. `θ` is at most [`max_view_angle`] (sampled densely, not
//! proven) plus the angle below the horizon.

use std::sync::OnceLock;

use glam::{Vec2, Vec3};

use super::{Aabb, Mesh};

/// Views per side of the grid.
pub const VIEWS_PER_SIDE: u32 = 24;
/// Side of one view's slot, texels.
pub const VIEW_TEXELS: u32 = 64;
/// Texels left empty around each view in its slot, so that filtering at a card's edge reads its
/// own view, not the next one (as the billboard clouds' slots do).
pub const VIEW_GUTTER: u32 = 2;
/// Side of the view itself within its slot, texels.
pub const VIEW_INTERIOR: u32 = VIEW_TEXELS - 2 * VIEW_GUTTER;
/// Side of an atlas layer of views: the billboard clouds' layer side, so both share one array.
pub const LAYER_TEXELS: u32 = super::cloud_bake::LAYER_SIDE;
/// Views per side of one atlas layer.
pub const VIEWS_PER_LAYER_SIDE: u32 = LAYER_TEXELS / VIEW_TEXELS;

/// All the views.
pub const VIEW_COUNT: u32 = VIEWS_PER_SIDE * VIEWS_PER_SIDE;
/// Colour layers the views fill (each followed by its normals' layer).
pub const COLOUR_LAYERS: u32 = VIEW_COUNT.div_ceil(VIEWS_PER_LAYER_SIDE * VIEWS_PER_LAYER_SIDE);

/// The square coordinates of a unit direction of the upper hemisphere.
pub fn encode(d: Vec3) -> Vec2 {
    let s = d.x.abs() + d.y.abs() + d.z.abs();
    let (x, z) = (d.x / s, d.z / s);
    Vec2::new(x + z, x - z)
}

/// The unit direction at a point of the square.
pub fn decode(uv: Vec2) -> Vec3 {
    let x = (uv.x + uv.y) * 0.5;
    let z = (uv.x - uv.y) * 0.5;
    Vec3::new(x, 1.0 - x.abs() - z.abs(), z).normalize()
}

/// A direction put on the upper hemisphere: one below the horizon goes onto it.
pub fn onto_hemisphere(d: Vec3) -> Vec3 {
    let h = Vec3::new(d.x, d.y.max(0.0), d.z);
    if h.length_squared() < 1e-12 {
        Vec3::X
    } else {
        h.normalize()
    }
}

/// The view shown for direction `d` (model space, from the model towards the eye).
pub fn view_for(d: Vec3) -> u32 {
    let uv = encode(onto_hemisphere(d));
    let last = (VIEWS_PER_SIDE - 1) as f32;
    let index = |t: f32| ((t * 0.5 + 0.5) * last).round().clamp(0.0, last) as u32;
    index(uv.x) + index(uv.y) * VIEWS_PER_SIDE
}

/// The direction view `view` was captured from.
pub fn view_direction(view: u32) -> Vec3 {
    let last = (VIEWS_PER_SIDE - 1) as f32;
    let at = |i: u32| i as f32 / last * 2.0 - 1.0;
    decode(Vec2::new(
        at(view % VIEWS_PER_SIDE),
        at(view / VIEWS_PER_SIDE),
    ))
}

/// Screen right and up of a view looking back along `-d` (the card's axes).
pub fn view_basis(d: Vec3) -> (Vec3, Vec3) {
    let right = if d.y.abs() > 0.9999 {
        Vec3::X
    } else {
        Vec3::Y.cross(d).normalize()
    };
    (right, d.cross(right))
}

/// Where view `view` lies in the atlas: its colour layer among the views' layers (its normals are
/// in the layer after it), and its texel origin in that layer.
pub fn view_slot(view: u32) -> (u32, [u32; 2]) {
    let per_layer = VIEWS_PER_LAYER_SIDE * VIEWS_PER_LAYER_SIDE;
    let in_layer = view % per_layer;
    (
        view / per_layer,
        [
            in_layer % VIEWS_PER_LAYER_SIDE * VIEW_TEXELS,
            in_layer / VIEWS_PER_LAYER_SIDE * VIEW_TEXELS,
        ],
    )
}

/// Largest angle, radians, between a direction of the upper hemisphere and the view shown for it:
/// the worst over a dense grid of the square, plus the largest angle between neighbouring
/// samples, for the directions between them.
pub fn max_view_angle() -> f32 {
    static ANGLE: OnceLock<f32> = OnceLock::new();
    *ANGLE.get_or_init(|| {
        const SAMPLES: u32 = 1024;
        let at = |i: u32| i as f32 / (SAMPLES - 1) as f32 * 2.0 - 1.0;
        let (mut worst, mut step) = (0.0f32, 0.0f32);
        for j in 0..SAMPLES {
            for i in 0..SAMPLES {
                let d = decode(Vec2::new(at(i), at(j)));
                worst = worst.max(angle(d, view_direction(view_for(d))));
                if i + 1 < SAMPLES {
                    step = step.max(angle(d, decode(Vec2::new(at(i + 1), at(j)))));
                }
                if j + 1 < SAMPLES {
                    step = step.max(angle(d, decode(Vec2::new(at(i), at(j + 1)))));
                }
            }
        }
        // A direction lies within √2 steps of a sample; two, for the neighbour's other side.
        worst + 2.0 * step
    })
}

/// Bound on the angle between a direction (from the model towards the eye) and the view shown for
/// it: [`max_view_angle`] plus how far below the horizon it points.
pub fn view_angle_bound(d: Vec3) -> f32 {
    let below = (-d.normalize_or_zero().y).max(0.0).asin();
    max_view_angle() + below
}

/// A model's impostor cards: the sphere they are captured in and each view's picture.
#[derive(Clone, Debug, PartialEq)]
pub struct ImpostorCards {
    /// Centre of level 0's box, model space: the point every card passes through.
    pub centre: Vec3,
    /// Farthest any vertex of level 0 lies from the centre.
    pub radius: f32,
    /// Per view, the rectangle level 0 projects into along the view, about the centre in the
    /// view's (right, up) axes: `[right lo, right hi, up lo, up hi]`, model metres. The card is
    /// that rectangle, so a card never draws outside [`ImpostorCards::bounds`].
    pub rects: Vec<[f32; 4]>,
    /// Box around every view's card, model space.
    pub bounds: Aabb,
    /// Largest side of a view's texel, model metres.
    pub texel_m: f32,
    /// Per view, the farthest level 0 reaches from the card along the view: how far the card
    /// moves any point.
    pub depths: Vec<f32>,
}

impl ImpostorCards {
    /// The cards of `mesh` (level 0); `None` when it has no vertices.
    pub fn of(mesh: &Mesh) -> Option<Self> {
        let box_ = mesh.bounds();
        if mesh.vertices.is_empty() || box_.is_empty() {
            return None;
        }
        let centre = box_.centre();
        let offsets: Vec<Vec3> = mesh
            .vertices
            .iter()
            .map(|v| Vec3::from(v.position) - centre)
            .collect();
        let radius = offsets
            .iter()
            .fold(0.0f32, |r, o| r.max(o.length()))
            .max(1e-3);
        // A hair of margin, so rounding never puts a projected vertex outside its card.
        let margin = radius * 1e-3;
        let mut bounds = Aabb::EMPTY;
        let depths = (0..VIEW_COUNT)
            .map(|view| {
                let d = view_direction(view);
                offsets.iter().fold(0.0f32, |m, o| m.max(o.dot(d).abs())) + margin
            })
            .collect();
        let rects: Vec<[f32; 4]> = (0..VIEW_COUNT)
            .map(|view| {
                let (right, up) = view_basis(view_direction(view));
                let mut rect = [
                    f32::INFINITY,
                    f32::NEG_INFINITY,
                    f32::INFINITY,
                    f32::NEG_INFINITY,
                ];
                for o in &offsets {
                    let (x, y) = (o.dot(right), o.dot(up));
                    rect = [
                        rect[0].min(x),
                        rect[1].max(x),
                        rect[2].min(y),
                        rect[3].max(y),
                    ];
                }
                let rect = [
                    rect[0] - margin,
                    rect[1] + margin,
                    rect[2] - margin,
                    rect[3] + margin,
                ];
                for (x, y) in [
                    (rect[0], rect[2]),
                    (rect[1], rect[2]),
                    (rect[0], rect[3]),
                    (rect[1], rect[3]),
                ] {
                    bounds.include(centre + right * x + up * y);
                }
                rect
            })
            .collect();
        let side = rects.iter().fold(0.0f32, |s: f32, r: &[f32; 4]| {
            s.max(r[1] - r[0]).max(r[3] - r[2])
        });
        // Paid at load, not in the first frame that needs it.
        let _ = max_view_angle();
        Some(Self {
            centre,
            radius,
            texel_m: side / VIEW_INTERIOR as f32,
            rects,
            depths,
            bounds: Aabb {
                min: bounds.min - Vec3::splat(margin),
                max: bounds.max + Vec3::splat(margin),
            },
        })
    }

    /// Bound on how far, in metres, the card shown to an eye in direction `to_eye` (model space)
    /// at `distance_m` from the centre puts any point from where level 0 shows it, for the model
    /// at `scale` (see the module's header). The depth is the largest of the views the eye's
    /// direction lies between (the shader takes one of them, whichever way a tie rounds).
    pub fn error_m(&self, to_eye: Vec3, distance_m: f32, scale: f32) -> f32 {
        let radius = self.radius * scale;
        let depth = views_around(to_eye)
            .iter()
            .fold(0.0f32, |m, &v| m.max(self.depths[v as usize]))
            * scale;
        let view_angle = view_angle_bound(to_eye);
        depth * view_angle.min(1.0)
            + radius * radius / distance_m.max(radius)
            + self.texel_m * scale
    }
}

/// The four views at the corners of the grid cell direction `d` falls in: one of them is shown.
fn views_around(d: Vec3) -> [u32; 4] {
    let uv = encode(onto_hemisphere(d));
    let last = VIEWS_PER_SIDE - 1;
    let span = |t: f32| {
        let at = ((t * 0.5 + 0.5) * last as f32).clamp(0.0, last as f32);
        (at.floor() as u32, (at.ceil() as u32).min(last))
    };
    let ((i0, i1), (j0, j1)) = (span(uv.x), span(uv.y));
    let n = VIEWS_PER_SIDE;
    [i0 + j0 * n, i1 + j0 * n, i0 + j1 * n, i1 + j1 * n]
}

fn angle(a: Vec3, b: Vec3) -> f32 {
    a.dot(b).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A small procedural tree and its cards.
    fn small_tree() -> (Mesh, ImpostorCards) {
        let mesh = crate::mesh::tree_gen::generate_tree(&crate::mesh::tree_gen::TreeParams {
            target_triangles: 3000,
            ..Default::default()
        });
        let cards = ImpostorCards::of(&mesh).expect("a tree has vertices");
        (mesh, cards)
    }

    /// A vector with x and z in [-1, 1] and y in [`y_lo`, 1].
    fn random_vector(rng: &mut Rng, y_lo: f32) -> Vec3 {
        Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(y_lo, 1.0),
            rng.range(-1.0, 1.0),
        )
    }

    #[test]
    fn every_view_is_shown_for_its_own_direction_and_the_square_covers_the_hemisphere() {
        for view in 0..VIEW_COUNT {
            let d = view_direction(view);
            assert!(d.y >= -1e-6 && (d.length() - 1.0).abs() < 1e-5);
            assert_eq!(view_for(d), view);
            let (right, up) = view_basis(d);
            assert!(right.dot(d).abs() < 1e-5 && up.dot(d).abs() < 1e-5);
            assert!(right.dot(up).abs() < 1e-5 && (up.length() - 1.0).abs() < 1e-5);
        }
        assert!(decode(Vec2::ZERO).abs_diff_eq(Vec3::Y, 1e-6));
        for corner in [
            Vec2::new(1.0, 1.0),
            Vec2::new(-1.0, -1.0),
            Vec2::new(1.0, -1.0),
        ] {
            assert!(decode(corner).y.abs() < 1e-6, "corners are on the horizon");
        }
    }

    #[test]
    fn no_direction_is_shown_a_view_farther_than_the_bound() {
        let bound = max_view_angle();
        // 24 views a side: about half the grid's 8° spacing, plus the diagonals' stretch.
        assert!(bound > 0.05 && bound < 0.2, "{bound}");
        let mut rng = Rng::new(3);
        let mut worst = 0.0f32;
        for _ in 0..20_000 {
            let d = random_vector(&mut rng, -1.0);
            if d.length() < 1e-3 {
                continue;
            }
            let d = d.normalize();
            let shown = angle(d, view_direction(view_for(d)));
            assert!(shown <= view_angle_bound(d) + 1e-5, "{d} {shown}");
            if d.y >= 0.0 {
                worst = worst.max(shown);
            }
        }
        // The bound is not loose by more than the sampling step.
        assert!(worst > bound * 0.8, "{worst} {bound}");
    }

    #[test]
    fn views_fill_their_layers_without_overlap() {
        let mut seen = std::collections::HashSet::new();
        for view in 0..VIEW_COUNT {
            let (layer, [x, y]) = view_slot(view);
            assert!(layer < COLOUR_LAYERS);
            assert!(x + VIEW_TEXELS <= LAYER_TEXELS && y + VIEW_TEXELS <= LAYER_TEXELS);
            assert!(seen.insert((layer, x, y)));
        }
    }

    #[test]
    fn cards_hold_every_vertex_projected_and_their_error_grows_with_angle_and_nearness() {
        let (mesh, cards) = small_tree();
        for view in (0..VIEW_COUNT).step_by(7) {
            let d = view_direction(view);
            let (right, up) = view_basis(d);
            let r = cards.rects[view as usize];
            for v in &mesh.vertices {
                let o = Vec3::from(v.position) - cards.centre;
                assert!(o.length() <= cards.radius + 1e-4);
                let (x, y) = (o.dot(right), o.dot(up));
                assert!(x >= r[0] && x <= r[1] && y >= r[2] && y <= r[3]);
                // Its place on the card is inside the cards' box.
                let on_card = cards.centre + right * x + up * y;
                assert!(
                    on_card.cmpge(cards.bounds.min).all() && on_card.cmple(cards.bounds.max).all()
                );
            }
        }
        let side = Vec3::X;
        let near = cards.error_m(side, 50.0, 1.0);
        let r = cards.radius;
        let h = views_around(side)
            .iter()
            .fold(0.0f32, |m, &v| m.max(cards.depths[v as usize]));
        assert!(h <= r + 1e-3 && h > 0.2 * r, "{h} {r}");
        let expected = h * max_view_angle() + r * r / 50.0 + cards.texel_m;
        assert!(
            (near - expected).abs() < 1e-4 * expected,
            "{near} {expected}"
        );
        assert!(cards.error_m(side, 500.0, 1.0) < near);
        assert!(
            cards.error_m(Vec3::new(1.0, -0.3, 0.0), 50.0, 1.0) > near,
            "below the horizon"
        );
        assert!(
            (cards.error_m(side, 100.0, 2.0) - 2.0 * near).abs() < 1e-3 * near,
            "scales"
        );
    }

    #[test]
    fn a_point_on_the_card_is_seen_within_the_bound_of_where_it_is() {
        // The bound without its texel: every vertex, moved onto the card of the view chosen for
        // an eye at random directions and distances, seen from that eye (perspective).
        let (mesh, cards) = small_tree();
        let mut rng = Rng::new(9);
        let mut closest = 0.0f32;
        for _ in 0..300 {
            let to_eye = random_vector(&mut rng, -0.4).normalize_or(Vec3::X);
            let distance = cards.radius * rng.range(1.5, 40.0);
            let eye = cards.centre + to_eye * distance;
            let view = view_for(to_eye);
            let d = view_direction(view);
            let (right, up) = view_basis(d);
            let bound = cards.error_m(to_eye, distance - cards.radius, 1.0) - cards.texel_m;
            let mut worst = 0.0f32;
            for v in &mesh.vertices {
                let p = Vec3::from(v.position);
                let o = p - cards.centre;
                let q = cards.centre + right * o.dot(right) + up * o.dot(up);
                // How far apart the eye sees them, in metres at the nearer one's distance.
                let seen = angle((p - eye).normalize(), (q - eye).normalize());
                worst = worst.max(seen * (p - eye).length().min((q - eye).length()));
            }
            assert!(
                worst <= bound,
                "{to_eye} at {distance} m: {worst} m > {bound} m"
            );
            closest = closest.max(worst / bound);
        }
        // A bound that holds, and is not loose by more than four times.
        assert!(closest > 0.25, "{closest}");
    }
}
