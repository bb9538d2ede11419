//! The levels an instance is drawn at: its mesh level by projected error against τ, the dithered
//! cross-fade at each level switch and the impostor band (see [`super::instances`] for why they
//! fade). A pure function of the model, the instance and the view, so that eq. 7's building
//! occluders can be the very levels the instance stage draws.

use glam::DVec3;

use super::frustum::distance_to_aabb;
use crate::camera::Camera;
use crate::scene::instance::{level_box, Instance};
use crate::scene::model::Model;

/// Default fraction of τ over which a level fades into the next finer one.
pub const FADE_BAND: f32 = 0.1;
/// Fraction of the impostor threshold over which the coarsest mesh fades into the impostor. Wider
/// than [`FADE_BAND`]: that mesh, at 17–24 px, costs little, and the impostor is most of a forest's
/// far error (the temple's PSNR at τ = 1 px fell from 42.6 to 40.0 dB when this band was 0.1 too).
pub const IMPOSTOR_FADE_BAND: f32 = 0.3;

/// What the level choice needs of the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelView {
    pub eye_m: DVec3,
    pub pixels_per_radian: f32,
    pub near_m: f32,
    pub lod: bool,
    pub tau_px: f32,
    /// Fraction of τ over which mesh levels cross-fade, 0 to 1.
    pub fade_band: f32,
}

impl LevelView {
    pub fn new(camera: &Camera, lod: bool, tau_px: f32, fade_band: f32) -> Self {
        Self {
            eye_m: camera.position_m,
            pixels_per_radian: camera.pixels_per_radian(),
            near_m: camera.near_m,
            lod,
            tau_px,
            fade_band,
        }
    }
}

/// The lists an instance is drawn in (mesh levels, then the impostor as the list after the last
/// level), each with its dither range, and the errors that choice accepts.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelChoice {
    /// One, or two for a cross-fading pair.
    pub draws: Vec<(usize, [f32; 2])>,
    /// Projected error of the mesh level drawn, pixels; `None` when only the impostor is drawn or
    /// the level is not chosen by error (LOD off, one level).
    pub error_px: Option<f32>,
    /// Where the impostor is drawn: its projected error, pixels (a bound, see
    /// [`crate::mesh::impostor_views`]).
    pub impostor_error_px: Option<f32>,
    /// Drawn twice, fading between two representations.
    pub fading: bool,
}

impl LevelChoice {
    /// The mesh level drawn, when the instance is drawn whole at that one level (no fade, no
    /// impostor): the only case where its triangles are exactly what the frame shows of it.
    pub fn whole_mesh_level(&self, mesh_levels: usize) -> Option<usize> {
        match self.draws[..] {
            [(level, [0.0, 1.0])] if level < mesh_levels => Some(level),
            _ => None,
        }
    }
}

/// The levels `instance` of `model` is drawn at from `view`.
pub fn choose_levels(model: &Model, instance: &Instance, view: &LevelView) -> LevelChoice {
    let levels = &model.chain.levels;
    let whole = |list: usize| LevelChoice {
        draws: vec![(list, [0.0, 1.0])],
        error_px: None,
        impostor_error_px: None,
        fading: false,
    };
    if !view.lod || levels.len() <= 1 && model.impostor_below_px.is_none() {
        return whole(0);
    }
    // Nearest distance to anything the instance draws (the farther of the bounding sphere's and
    // the culling box's nearest points; both hold every level): projected errors are upper bounds.
    let centre_distance = (instance.sphere_centre_m - view.eye_m).length();
    let (lo, hi) = instance.box_m();
    let distance = (centre_distance - f64::from(instance.sphere_radius_m))
        .max(distance_to_aabb(view.eye_m, lo, hi))
        .max(f64::from(view.near_m)) as f32;
    let metres_to_px = instance.scale * view.pixels_per_radian / distance;
    let tau = view.tau_px;
    let level = model.chain.choose_level(metres_to_px, tau);
    let error_px = levels[level].error_m * metres_to_px;

    // The impostor, below its size on screen or where its error is within τ; it fades with the
    // level τ allows.
    if let (Some(below), Some(cards)) = (model.impostor_below_px, model.impostor_cards()) {
        let centre_distance = centre_distance as f32;
        let size_px =
            2.0 * instance.sphere_radius_m * view.pixels_per_radian / centre_distance.max(1e-3);
        // Into model space, where the views are: turned back by the yaw.
        let to_eye = glam::Quat::from_rotation_y(-instance.yaw_rad)
            * (view.eye_m - instance.sphere_centre_m).as_vec3();
        let scale = instance.scale.abs();
        let card_distance = (centre_distance - cards.radius * scale).max(view.near_m);
        let card_error_px =
            cards.error_m(to_eye, card_distance, scale) * view.pixels_per_radian / card_distance;
        let band = |value: f32, threshold: f32| {
            let start = threshold * (1.0 - IMPOSTOR_FADE_BAND);
            ((value - start) / (threshold - start)).clamp(0.0, 1.0)
        };
        // The mesh's share of the dither: 1 (mesh only) down to 0 (impostor only).
        let t = band(size_px, below).min(if tau > 0.0 {
            band(card_error_px, tau)
        } else {
            1.0
        });
        if t < 1.0 {
            let impostor = levels.len();
            let (draws, error_px) = if t > 0.0 {
                (
                    vec![(level, [0.0, t]), (impostor, [t, 1.0])],
                    Some(error_px),
                )
            } else {
                (vec![(impostor, [0.0, 1.0])], None)
            };
            return LevelChoice {
                fading: draws.len() == 2,
                draws,
                error_px,
                impostor_error_px: Some(card_error_px),
            };
        }
    }

    let start = tau * (1.0 - view.fade_band);
    let draws = if level > 0 && error_px > start && tau > 0.0 {
        // Fading towards the finer level as the error nears τ.
        let t = ((error_px - start) / (tau - start)).clamp(0.0, 1.0);
        if t >= 1.0 {
            vec![(level - 1, [0.0, 1.0])]
        } else {
            vec![(level - 1, [0.0, t]), (level, [t, 1.0])]
        }
    } else {
        vec![(level, [0.0, 1.0])]
    };
    LevelChoice {
        fading: draws.len() == 2,
        draws,
        error_px: Some(error_px),
        impostor_error_px: None,
    }
}

/// The box around what `choice` draws of `instance`: its levels' own boxes (see [`level_box`]),
/// which the instance stage culls it by, tighter than its culling box of every level and the
/// impostor's cards.
pub fn drawn_box(model: &Model, instance: &Instance, choice: &LevelChoice) -> (DVec3, DVec3) {
    let impostor = model.chain.levels.len();
    choice.draws.iter().fold(
        (DVec3::INFINITY, DVec3::NEG_INFINITY),
        |(lo, hi), &(list, _)| {
            let level = (list != impostor).then_some(list);
            let (l, h) = level_box(
                model,
                level,
                instance.position_m,
                instance.yaw_rad,
                instance.scale,
            );
            (lo.min(l), hi.max(h))
        },
    )
}

#[cfg(test)]
mod tests {
    use glam::{DVec3, Quat, Vec3};

    use super::*;
    use crate::mesh::lod::{FoliageLevels, LodChain, BUILT_FRACTIONS};
    use crate::mesh::tree_gen::{generate_tree, TreeParams};
    use crate::scene::model::ModelRole;

    #[test]
    fn the_impostors_error_is_taken_along_the_eyes_direction_in_model_space() {
        let mesh = generate_tree(&TreeParams {
            target_triangles: 3000,
            ..Default::default()
        });
        let chain = LodChain::simplified(mesh, &BUILT_FRACTIONS, FoliageLevels::ThinnedCards);
        let model = Model::new("tree", ModelRole::Tree, chain);
        let position = DVec3::new(100.0, 20.0, -50.0);
        // The same model-space direction to the eye, for a tree turned by each yaw: the same error.
        let model_direction = Vec3::new(0.6, 0.25, -0.76).normalize();
        let error = |yaw: f32| {
            let instance = Instance::new(0, &model, position, yaw, 1.0);
            let to_eye = (Quat::from_rotation_y(yaw) * model_direction).as_dvec3();
            let view = LevelView {
                eye_m: instance.sphere_centre_m + to_eye * 1500.0,
                pixels_per_radian: 1000.0,
                near_m: 0.1,
                lod: true,
                tau_px: 16.0,
                fade_band: FADE_BAND,
            };
            let choice = choose_levels(&model, &instance, &view);
            choice.impostor_error_px.expect("an impostor that far")
        };
        let straight = error(0.0);
        for yaw in [0.7f32, 1.9, 3.0, 4.4] {
            let turned = error(yaw);
            assert!(
                (turned - straight).abs() <= 1e-3 * straight,
                "yaw {yaw}: {turned} px against {straight} px"
            );
        }
    }
}
