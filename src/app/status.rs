//! The viewer's state in words, for the panel's status lines: mode, speed, recording, where files go.

use std::path::Path;

use super::fly::FAST_FACTOR;
use super::motion::{Motion, RUN_FACTOR};

/// "75.0 m/s (270 km/h)".
pub fn speed(mps: f64) -> String {
    let digits = if mps < 10.0 { 1 } else { 0 };
    format!("{mps:.digits$} m/s ({:.0} km/h)", mps * 3.6)
}

/// The status lines: mode and speed; the eye's exposure; recording; the captures folder and the
/// last file saved.
pub fn status_lines(
    motion: &Motion,
    speed_mps: f64,
    recording_keys: Option<usize>,
    captures: &Path,
    last_saved: Option<&Path>,
    exposure: &str,
) -> Vec<String> {
    let (mode, shift, factor) = if motion.walking {
        (
            "walking on the ground and the floors (G flies)".to_string(),
            format!("Shift runs ×{RUN_FACTOR}"),
            motion.walk_factor,
        )
    } else if motion.ghost {
        (
            "flying through everything (C collides, G walks)".to_string(),
            format!("Shift ×{FAST_FACTOR}"),
            motion.fly_factor,
        )
    } else {
        (
            "flying, kept out of the ground and the walls (C passes through, G walks)".to_string(),
            format!("Shift ×{FAST_FACTOR}"),
            motion.fly_factor,
        )
    };
    let mut lines = vec![format!(
        "mode: {mode}; speed {} (×{factor:.2} by scroll or +/−; {shift})",
        speed(speed_mps)
    )];
    lines.push(exposure.to_string());
    if let Some(keys) = recording_keys {
        lines.push(format!(
            "recording the camera path: {keys} keys (R stops and saves)"
        ));
    }
    lines.push(match last_saved {
        Some(file) => format!(
            "captures: {} (last saved: {})",
            captures.display(),
            file.display()
        ),
        None => format!("captures: {} (F12 screenshot, R path)", captures.display()),
    });
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_status_says_mode_speed_recording_and_where_files_went() {
        let mut motion = Motion::for_extent(10_000.0);
        let exposure = "exposure ×1.00 (adapted to the view; X fixes it)";
        let lines = status_lines(&motion, 75.0, None, Path::new("/tmp/caps"), None, exposure);
        assert!(lines[0].starts_with("mode: flying, kept out"), "{lines:?}");
        assert!(lines[0].contains("speed 75 m/s (270 km/h)"), "{lines:?}");
        assert_eq!(lines[1], exposure);
        assert_eq!(lines.len(), 3);
        motion.walking = true;
        let saved = Path::new("/tmp/caps/heritage-lod-1.png");
        let caps = Path::new("/tmp/caps");
        let lines = status_lines(&motion, 1.4, Some(12), caps, Some(saved), exposure);
        assert!(lines[0].starts_with("mode: walking"), "{lines:?}");
        assert!(lines[0].contains("speed 1.4 m/s (5 km/h)"), "{lines:?}");
        assert!(lines[2].contains("12 keys"), "{lines:?}");
        assert!(
            lines[3].contains("last saved: /tmp/caps/heritage-lod-1.png"),
            "{lines:?}"
        );
    }
}
