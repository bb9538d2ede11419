//! The sun's object shadow cascades (trees and buildings casting on everything; the terrain's own
//! shadows come from the lit-height map): where each cascade's orthographic light view lies, and which
//! instances cast into it.
//!
//! **Stable under camera motion.** Each cascade is a box around the bounding sphere of a slice of the
//! view frustum, so its size does not change as the camera turns, and its centre is snapped to whole
//! shadow-map texels of a light-space grid fixed in the world, so moving the camera moves the map by
//! whole texels and shadow edges do not crawl.
//!
//! **Casters** are culled against the light's box (stretched towards the sun by [`CASTER_REACH_M`] so
//! that tall trees and buildings up-sun of the view are kept), then against the camera's view: a
//! caster whose shadow — its bounding sphere swept away from the sun by the length a shadow of its
//! height can have — misses the view frustum cannot darken anything seen. Levels are the camera's
//! LOD choice, coarsened only where the map cannot show the difference: to the coarsest level whose
//! error is within the shadow filter's footprint ([`FILTER_TEXELS`] texels of the cascade). Movers cast
//! none (they would force a shadow-map redraw every frame and with it the static layer).

use glam::{DVec3, Mat4, Vec3};

use super::frustum::{Containment, Frustum};
use super::instances::{select_instances, BatchLevel, InstanceBatch, InstanceDraw, InstanceParams};
use crate::camera::Camera;
use crate::scene::Objects;

/// View distances (m) where the cascades end: near detail, then the middle distance. Object shadows
/// fade out over the last tenth of the last one (the terrain's shadows go on to the horizon).
pub const CASCADE_FAR_M: [f32; 2] = [60.0, 320.0];
/// Shadow-map texels per side of each cascade.
pub const SHADOW_MAP_SIDE: u32 = 1024;
/// How far up-sun of a cascade's box casters are looked for, metres.
pub const CASTER_REACH_M: f32 = 400.0;
/// Width of the receivers' shadow filter, texels (a 3×3-texel footprint): a caster level whose error
/// is within it changes a shadow by less than the filter blurs it.
pub const FILTER_TEXELS: f32 = 3.0;
/// Lowest sun elevation's tangent used to bound shadow lengths (about 6°).
const MIN_SUN_TAN: f64 = 0.1;

/// One cascade's light view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cascade {
    /// Light clip space (x, y in −1..1, depth 0 at the sun's side to 1) from camera-relative world.
    pub clip_from_world_rel: Mat4,
    /// Size of one shadow-map texel, metres.
    pub texel_m: f32,
    /// View distance the cascade covers to, metres.
    pub far_m: f32,
}

/// The cascades and their casters for one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShadowCasters {
    pub cascades: Vec<Cascade>,
    /// Per cascade: the batches to draw into it.
    pub batches: Vec<Vec<InstanceBatch>>,
}

/// Orthonormal light basis for a sun in direction `sun` (towards the sun): right, up, forward.
fn light_basis(sun: Vec3) -> (DVec3, DVec3, DVec3) {
    let forward = -sun.as_dvec3().normalize();
    let helper = if forward.y.abs() > 0.99 {
        DVec3::X
    } else {
        DVec3::Y
    };
    let right = forward.cross(helper).normalize();
    let up = right.cross(forward);
    (right, up, forward)
}

/// The cascades for `camera` with the sun in direction `sun`.
pub fn cascades(camera: &Camera, sun: Vec3) -> Vec<Cascade> {
    let (right, up, forward) = light_basis(sun);
    let tan_y = f64::from(camera.fov_y_rad * 0.5).tan();
    let tan_x = tan_y * f64::from(camera.aspect());
    let view_forward = camera.forward().as_dvec3();
    let mut near = f64::from(camera.near_m);
    CASCADE_FAR_M
        .iter()
        .map(|&far_m| {
            let far = f64::from(far_m);
            // The slice's bounding sphere about a point on the view axis: its radius depends only on
            // the slice, not on where the camera looks.
            let mid = 0.5 * (near + far);
            let corner =
                |d: f64| ((d * tan_x).powi(2) + (d * tan_y).powi(2) + (d - mid).powi(2)).sqrt();
            let radius = corner(near).max(corner(far)).ceil();
            near = far;
            let side = f64::from(SHADOW_MAP_SIDE);
            let texel = 2.0 * radius / side;
            // Snap the centre to the world-fixed light-space texel grid.
            let centre = camera.position_m + view_forward * mid;
            let (u, v) = (centre.dot(right), centre.dot(up));
            let snapped = centre
                + right * ((u / texel).round() * texel - u)
                + up * ((v / texel).round() * texel - v);
            let centre_rel = (snapped - camera.position_m).as_vec3();
            let reach = f64::from(CASTER_REACH_M);
            let eye = centre_rel - (forward * (radius + reach)).as_vec3();
            let view = Mat4::look_at_rh(eye, centre_rel, up.as_vec3());
            let r = radius as f32;
            let projection = Mat4::orthographic_rh(-r, r, -r, r, 0.0, 2.0 * r + reach as f32);
            Cascade {
                clip_from_world_rel: projection * view,
                texel_m: texel as f32,
                far_m,
            }
        })
        .collect()
}

/// The cascades and casters (trees and buildings) of `objects` for `camera`, at the camera's LOD
/// choice (`techniques`: LOD, τ and fade band).
pub fn shadow_casters(
    objects: &Objects,
    camera: &Camera,
    sun: Vec3,
    techniques: &super::Techniques,
) -> ShadowCasters {
    let cascades = cascades(camera, sun);
    let view = Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m);
    let batches = cascades
        .iter()
        .map(|c| {
            let frustum =
                Frustum::from_clip_from_world_rel(c.clip_from_world_rel, camera.position_m);
            let params = InstanceParams {
                camera,
                frustum: Some(&frustum),
                portal: None,
                occlusion: None,
                lod: techniques.lod,
                tau_px: techniques.tau_px,
                fade_band: techniques.fade_band,
                seen_last_frame: None,
            };
            let found = select_instances(objects, &[], &params).batches;
            keep_shadows_in_view(objects, found, &view, sun, c.texel_m * FILTER_TEXELS)
        })
        .collect();
    ShadowCasters { cascades, batches }
}

/// Drops casters whose shadow cannot reach the view and coarsens levels to what a filter of
/// `footprint_m` can show; regroups by (model, level).
fn keep_shadows_in_view(
    objects: &Objects,
    batches: Vec<InstanceBatch>,
    view: &Frustum,
    sun: Vec3,
    footprint_m: f32,
) -> Vec<InstanceBatch> {
    let away = -sun.as_dvec3().normalize();
    let tan_elevation = (away.y.abs() / away.with_y(0.0).length().max(1e-9)).max(MIN_SUN_TAN);
    let mut groups: std::collections::BTreeMap<(u32, BatchLevel), Vec<InstanceDraw>> =
        Default::default();
    for batch in batches {
        let model = &objects.models[batch.model as usize];
        let coarsest = model.chain.levels.len().saturating_sub(1) as u32;
        for i in batch.instances {
            let radius = f64::from(model.bounding_radius() * i.scale);
            let centre = i.position_m + (model.bounds_centre() * i.scale).as_dvec3();
            // The shadow of something 2r tall is at most 2r / tan(elevation) long.
            let end = centre + away * (2.0 * radius / tan_elevation).min(2000.0);
            let lo = centre.min(end) - glam::DVec3::splat(radius);
            let hi = centre.max(end) + glam::DVec3::splat(radius);
            if view.classify_aabb(lo, hi) == Containment::Outside {
                continue;
            }
            let level = match batch.level {
                BatchLevel::Mesh(l) => {
                    let filter = model.chain.choose_level(i.scale / footprint_m, 1.0) as u32;
                    BatchLevel::Mesh(l.max(filter).min(coarsest))
                }
                BatchLevel::Impostor => BatchLevel::Impostor,
            };
            groups.entry((batch.model, level)).or_default().push(i);
        }
    }
    groups
        .into_iter()
        .map(|((model, level), instances)| InstanceBatch {
            model,
            level,
            instances,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sun() -> Vec3 {
        Vec3::new(-0.55, 0.57, 0.6).normalize()
    }

    /// The world point at light-space texel coordinates (0, 0) of a cascade, as seen from `camera`.
    fn texel_origin_world(c: &Cascade, camera: &Camera) -> DVec3 {
        let inverse = c.clip_from_world_rel.inverse();
        let p = inverse * glam::Vec4::new(0.0, 0.0, 0.5, 1.0);
        camera.position_m + (p.truncate() / p.w).as_dvec3()
    }

    #[test]
    fn cascades_move_by_whole_texels_and_keep_their_size_as_the_camera_moves_and_turns() {
        let (right, up, _) = light_basis(sun());
        let a = Camera::new(DVec3::new(1000.0, 300.0, -2000.0), 30.0, -10.0, (1280, 720));
        let mut b = a;
        b.position_m += DVec3::new(0.37, 0.11, -0.23);
        b.yaw_rad += 0.4;
        b.pitch_rad -= 0.1;
        for (ca, cb) in cascades(&a, sun()).iter().zip(cascades(&b, sun())) {
            assert_eq!(
                ca.texel_m, cb.texel_m,
                "size changes with the view direction"
            );
            let shift = texel_origin_world(&cb, &b) - texel_origin_world(ca, &a);
            for axis in [right, up] {
                let texels = shift.dot(axis) / f64::from(ca.texel_m);
                assert!(
                    (texels - texels.round()).abs() < 1e-2,
                    "moved {texels} texels along a light axis"
                );
            }
        }
    }

    #[test]
    fn the_view_slice_lies_inside_its_cascade_and_the_cascades_grow() {
        let camera = Camera::new(DVec3::new(0.0, 100.0, 0.0), 75.0, -20.0, (1280, 720));
        let all = cascades(&camera, sun());
        assert_eq!(all.len(), CASCADE_FAR_M.len());
        assert!(all[0].texel_m < all[1].texel_m);
        // Points on the view axis at each cascade's far distance project inside its map.
        for c in &all {
            let p = camera.forward() * (c.far_m * 0.99);
            let clip = c.clip_from_world_rel * p.extend(1.0);
            assert!(clip.x.abs() < 1.0 && clip.y.abs() < 1.0, "{clip}");
            assert!((0.0..=1.0).contains(&clip.z), "{clip}");
        }
    }

    #[test]
    fn casters_are_those_whose_shadows_can_reach_the_view_within_the_cascade() {
        use crate::mesh::lod::LodChain;
        use crate::scene::instance::Instance;
        use crate::scene::model::{Model, ModelRole};
        let mesh = crate::mesh::tree_gen::generate_tree(&crate::mesh::tree_gen::TreeParams {
            target_triangles: 2000,
            ..Default::default()
        });
        let model = Model::new("tree", ModelRole::Tree, LodChain::single(mesh));
        let camera = Camera::new(DVec3::new(0.0, 2.0, 0.0), 0.0, 0.0, (640, 360));
        // Looking north (−z) with the sun in the south-west (−x, +z): shadows fall to the north-east.
        let s = sun();
        let ahead = DVec3::new(0.0, 0.0, -30.0);
        let up_sun = ahead + (s.as_dvec3() * 10.0).with_y(0.0);
        let down_sun = ahead - (s.as_dvec3() * 200.0).with_y(0.0);
        // Behind the camera: its shadow, falling north-east, ends before the view begins.
        let behind = DVec3::new(0.0, 0.0, 35.0);
        let mut objects = Objects::default();
        for p in [up_sun, down_sun, behind] {
            objects.trees.push(Instance::new(0, &model, p, 0.0, 1.0));
        }
        objects.models.push(model);
        objects.tree_grid = crate::scene::instance::InstanceGrid::build(
            &objects.trees,
            crate::scene::TREE_GRID_CELL_M,
        );
        let casters = shadow_casters(
            &objects,
            &camera,
            s,
            &crate::visibility::Techniques::default(),
        );
        let kept: Vec<DVec3> = casters.batches[0]
            .iter()
            .flat_map(|b| b.instances.iter().map(|i| i.position_m))
            .collect();
        assert!(
            kept.contains(&up_sun),
            "the up-sun tree casts into the view"
        );
        assert!(
            !kept.contains(&down_sun),
            "the tree far down-sun is outside the cascade"
        );
        assert!(
            !kept.contains(&behind),
            "a shadow that cannot reach the view"
        );
    }
}
