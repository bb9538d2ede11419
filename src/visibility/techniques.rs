//! Which optimisations a frame runs with: the `--techniques` names and their parts.

use super::{instances, occlusion};
use crate::terrain::select::SelectParams;

/// Which optimisations are on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Techniques {
    pub lod: bool,
    pub frustum_cull: bool,
    /// Portal culling over the scene's cells (when it has any).
    pub portal: bool,
    /// Occlusion test against `min(D_static, D_dynamic)` (eq. 7).
    pub occlusion: bool,
    /// With `occlusion`: trees and terrain nodes not seen last frame are tested against the depth
    /// the first pass draws ([`super::frame_depth`]), so trees hide trees and the ground.
    pub frame_depth: bool,
    /// Error budget, pixels.
    pub tau_px: f32,
    /// Fraction of τ over which instance levels cross-fade (see [`instances`]).
    pub fade_band: f32,
    /// Occlusion-buffer width, pixels.
    pub occlusion_width: u32,
}

impl Default for Techniques {
    /// LOD and frustum culling (the library default; the command line adds occlusion).
    fn default() -> Self {
        let p = SelectParams::default();
        Self {
            lod: p.lod,
            frustum_cull: p.frustum_cull,
            portal: false,
            occlusion: false,
            frame_depth: false,
            tau_px: p.tau_px,
            fade_band: instances::FADE_BAND,
            occlusion_width: occlusion::DEFAULT_WIDTH,
        }
    }
}

impl Techniques {
    /// Parses `none`, or techniques joined by `+`: `lod`, `frustum`, `portal`, `occlusion` (which
    /// implies frustum and portal culling, as in the paper's "occlusion" configuration, and the
    /// frame-depth test), `eq7` (occlusion by eq. 7 alone, without the frame-depth test).
    pub fn parse(text: &str, tau_px: f32) -> Result<Self, String> {
        let mut t = Techniques {
            lod: false,
            frustum_cull: false,
            portal: false,
            occlusion: false,
            tau_px,
            ..Techniques::default()
        };
        if text.trim() == "none" {
            return Ok(t);
        }
        for part in text.split('+').map(str::trim) {
            match part {
                "lod" => t.lod = true,
                "frustum" => t.frustum_cull = true,
                "portal" => t.portal = true,
                "occlusion" | "eq7" => {
                    t.occlusion = true;
                    t.frame_depth = part == "occlusion";
                    t.portal = true;
                    t.frustum_cull = true;
                }
                other => {
                    return Err(format!(
                        "unknown technique {other:?}: use none, or lod, frustum, portal, occlusion (or eq7: without the frame-depth test) joined by +"
                    ))
                }
            }
        }
        Ok(t)
    }

    /// The canonical name, e.g. "lod+occlusion".
    pub fn name(&self) -> String {
        let mut parts = Vec::new();
        if self.lod {
            parts.push("lod");
        }
        let occlusion = if self.frame_depth { "occlusion" } else { "eq7" };
        if self.occlusion && self.portal && self.frustum_cull {
            parts.push(occlusion);
        } else {
            if self.frustum_cull {
                parts.push("frustum");
            }
            if self.portal {
                parts.push("portal");
            }
            if self.occlusion {
                parts.push(occlusion);
            }
        }
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join("+")
        }
    }
}
