//! When to hand freed memory back to the system: a few frames after a heavy stretch ends (LOD off
//! over a forest, culling off), when the driver has freed what it binned those triangles into.

/// Frames far heavier than this count as a heavy stretch.
const HEAVY_TRIANGLES: u64 = 10_000_000;
/// The stretch is over when a frame draws less than this share of its heaviest frame (LOD back on
/// over the open forest: 19.8 M → 8.2 M triangles).
const LIGHTER_BY: u64 = 2;
/// Frames to wait after the first light frame (the GPU finishes the heavy ones first).
const SETTLE_FRAMES: u64 = 3;

#[derive(Debug, Default)]
pub struct TrimAfterHeavy {
    heaviest: u64,
    at_frame: Option<u64>,
}

impl TrimAfterHeavy {
    /// Called after frame `frame` drew `triangles`; true when the memory should be trimmed now.
    pub fn after_frame(&mut self, frame: u64, triangles: u64) -> bool {
        self.heaviest = self.heaviest.max(triangles);
        if self.heaviest < HEAVY_TRIANGLES {
            return false;
        }
        if triangles * LIGHTER_BY >= self.heaviest {
            self.at_frame = None; // still heavy (or heavy again)
            return false;
        }
        let at = *self.at_frame.get_or_insert(frame + SETTLE_FRAMES);
        if frame < at {
            return false;
        }
        *self = Self {
            heaviest: triangles,
            at_frame: None,
        };
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trim_comes_once_a_few_frames_after_a_heavy_stretch_ends() {
        let mut t = TrimAfterHeavy::default();
        let light = 2_000_000;
        let mut trims = Vec::new();
        let frames = [light; 5]
            .into_iter()
            .chain([50_000_000; 4])
            .chain([light; 8])
            .chain([50_000_000, light, light, light, light]);
        for (frame, triangles) in frames.enumerate() {
            if t.after_frame(frame as u64, triangles) {
                trims.push(frame);
            }
        }
        // Heavy at 5..9, light from 9: trim at 12; heavy at 17, light from 18: trim at 21.
        assert_eq!(trims, vec![12, 21]);
    }

    #[test]
    fn light_scenes_never_trim() {
        let mut t = TrimAfterHeavy::default();
        assert!((0..100).all(|f| !t.after_frame(f, if f % 2 == 0 { 9_000_000 } else { 100 })));
    }
}
