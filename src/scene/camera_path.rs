//! Camera paths: timed key poses, flown by the benchmark and by `view --path`. A file is TOML with
//! `[[key]]` tables; a key gives either `position_m = [x, y, z]` or `ground_m = [x, z]` with
//! `above_ground_m` (resolved against the terrain when the scene loads). `coordinates = "crs"` at
//! the top makes the keys' x/z the DEM's own coordinates, as in a scene file.

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::toml_error;
use crate::camera::Camera;
use crate::terrain::heightmap::Heightmap;

/// One key as written in a file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct KeyFile {
    pub t_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_m: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_m: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above_ground_m: Option<f64>,
    pub yaw_deg: f32,
    pub pitch_deg: f32,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct PathFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    coordinates: Option<super::file::CoordinatesName>,
    key: Vec<KeyFile>,
}

/// A resolved key pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Key {
    pub t_s: f64,
    pub position_m: DVec3,
    pub yaw_deg: f32,
    pub pitch_deg: f32,
}

/// A camera path: keys in increasing time.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraPath {
    pub keys: Vec<Key>,
    /// The terrain height under the spline every `floor_step_s` from the first key, for keeping the
    /// eye above the ground between keys (`above_ground_m` holds at the keys only).
    floor_m: Vec<f64>,
    floor_step_s: f64,
}

/// The least height of the eye above the terrain anywhere on a path, metres. Under the house path's
/// 1.7 m eye, so walking paths keep their keys.
pub const PATH_GROUND_CLEARANCE_M: f64 = 1.0;

/// A path file could not be used.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct PathError {
    pub path: PathBuf,
    pub message: String,
}

impl CameraPath {
    /// Reads a path file, resolving ground-relative keys against `terrain`.
    pub fn load(path: &Path, terrain: &Heightmap) -> Result<Self, PathError> {
        let fail = |message: String| PathError {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| fail(format!("cannot read: {e}")))?;
        super::key_check::check(&text, super::keys::PATH_KEYS).map_err(fail)?;
        let mut file: PathFile = toml::from_str(&text).map_err(|e| fail(toml_error(&text, &e)))?;
        if file.coordinates == Some(super::file::CoordinatesName::Crs) {
            let world = super::crs_positions::crs_to_world(terrain).map_err(fail)?;
            for k in &mut file.key {
                k.ground_m = k.ground_m.map(&world);
                k.position_m = k.position_m.map(|[e, h, n]| {
                    let [x, z] = world([e, n]);
                    [x, h, z]
                });
            }
        }
        let mut keys = Vec::with_capacity(file.key.len());
        for (i, k) in file.key.iter().enumerate() {
            let n = i + 1;
            let position_m = resolve_position(k.position_m, k.ground_m, k.above_ground_m, terrain)
                .map_err(|m| fail(format!("key {n}: {m}")))?;
            let finite = position_m.is_finite()
                && k.t_s.is_finite()
                && k.yaw_deg.is_finite()
                && k.pitch_deg.is_finite();
            if !finite {
                return Err(fail(format!("key {n}: a value is not a finite number")));
            }
            if keys.last().is_some_and(|p: &Key| k.t_s <= p.t_s) {
                return Err(fail(format!("key {n}: t_s {} does not increase", k.t_s)));
            }
            keys.push(Key {
                t_s: k.t_s,
                position_m,
                yaw_deg: k.yaw_deg,
                pitch_deg: k.pitch_deg.clamp(-89.9, 89.9),
            });
        }
        if keys.is_empty() {
            return Err(fail("has no [[key]] entries".into()));
        }
        let mut path = Self {
            keys,
            floor_m: Vec::new(),
            floor_step_s: 0.0,
        };
        path.sample_floor(terrain);
        Ok(path)
    }

    /// The share of the flight whose eye is outside the terrain, and the first time it is; `None`
    /// when it stays over it.
    pub fn off_terrain(&self) -> Option<(f64, f64)> {
        let first = self.floor_m.iter().position(|f| *f == f64::NEG_INFINITY)?;
        let off = self
            .floor_m
            .iter()
            .filter(|f| **f == f64::NEG_INFINITY)
            .count();
        Some((
            off as f64 / self.floor_m.len() as f64,
            self.keys[0].t_s + first as f64 * self.floor_step_s,
        ))
    }

    /// Samples the terrain under the spline (every 0.1 s, at most 100,000 samples).
    fn sample_floor(&mut self, terrain: &Heightmap) {
        let duration = self.duration_s();
        if duration <= 0.0 {
            return;
        }
        let step = (duration / 100_000.0).max(0.1);
        let count = (duration / step).ceil() as usize + 1;
        let t0 = self.keys[0].t_s;
        self.floor_m = (0..count)
            .map(|i| {
                let p = self.spline_position(t0 + i as f64 * step);
                terrain
                    .height_at_world(p.x, p.z)
                    .unwrap_or(f64::NEG_INFINITY)
            })
            .collect();
        self.floor_step_s = step;
    }

    /// The sampled terrain height under the path at `t_s`, linearly between samples.
    fn floor_at(&self, t_s: f64) -> f64 {
        let Some(&last) = self.floor_m.last() else {
            return f64::NEG_INFINITY;
        };
        let x = ((t_s - self.keys[0].t_s) / self.floor_step_s).max(0.0);
        let i = x.floor() as usize;
        if i + 1 >= self.floor_m.len() {
            return last;
        }
        let f = x - i as f64;
        let (a, b) = (self.floor_m[i], self.floor_m[i + 1]);
        if a.is_finite() && b.is_finite() {
            a + (b - a) * f
        } else {
            a.max(b) // off the terrain on one side: the other side's height, or −∞
        }
    }

    /// Writes recorded keys as a path file (refusing to replace an existing file).
    pub fn write_keys(keys: &[KeyFile], out: &Path) -> Result<(), PathError> {
        let fail = |message: String| PathError {
            path: out.to_path_buf(),
            message,
        };
        if out.exists() {
            return Err(fail("already exists".into()));
        }
        let file = PathFile {
            coordinates: None,
            key: keys.to_vec(),
        };
        let text = toml::to_string(&file).map_err(|e| fail(format!("cannot encode: {e}")))?;
        std::fs::write(out, text).map_err(|e| fail(format!("cannot write: {e}")))
    }

    pub fn duration_s(&self) -> f64 {
        self.keys.last().map_or(0.0, |k| k.t_s) - self.keys.first().map_or(0.0, |k| k.t_s)
    }

    /// The pose at time `t_s` (clamped to the path): Catmull-Rom through positions, linear angles
    /// (yaw along the shorter way round), and the eye kept [`PATH_GROUND_CLEARANCE_M`] above the
    /// terrain (a spline between two keys above the ground can dip under a rise between them).
    pub fn camera_at(&self, t_s: f64, viewport_px: (u32, u32)) -> Camera {
        let keys = &self.keys;
        let t = t_s.clamp(keys[0].t_s, keys[keys.len() - 1].t_s);
        let mut position = self.spline_position(t);
        position.y = position.y.max(self.floor_at(t) + PATH_GROUND_CLEARANCE_M);
        if keys.len() == 1 {
            let k = keys[0];
            return Camera::new(position, k.yaw_deg, k.pitch_deg, viewport_px);
        }
        let (i, s) = self.segment(t);
        let (a, b) = (keys[i - 1], keys[i]);
        let dyaw = (b.yaw_deg - a.yaw_deg + 540.0).rem_euclid(360.0) - 180.0;
        let yaw = a.yaw_deg + dyaw * s as f32;
        let pitch = a.pitch_deg + (b.pitch_deg - a.pitch_deg) * s as f32;
        Camera::new(position, yaw, pitch, viewport_px)
    }

    /// For `t` within the path (two keys or more): the index of the key ending its segment, and
    /// how far along the segment `t` is.
    fn segment(&self, t: f64) -> (usize, f64) {
        let keys = &self.keys;
        let i = keys
            .partition_point(|k| k.t_s <= t)
            .clamp(1, keys.len() - 1);
        let (a, b) = (keys[i - 1], keys[i]);
        (i, ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0))
    }

    /// The spline's position at `t` (clamped to the path), before the ground clearance.
    fn spline_position(&self, t: f64) -> DVec3 {
        let keys = &self.keys;
        if keys.len() == 1 {
            return keys[0].position_m;
        }
        let t = t.clamp(keys[0].t_s, keys[keys.len() - 1].t_s);
        let (i, s) = self.segment(t);
        let (a, b) = (keys[i - 1], keys[i]);
        let p0 = keys[i.saturating_sub(2)].position_m;
        let p3 = keys[(i + 1).min(keys.len() - 1)].position_m;
        catmull_rom(p0, a.position_m, b.position_m, p3, s)
    }
}

/// A position given absolutely, or as a ground point and a height above the terrain there.
pub fn resolve_position(
    position_m: Option<[f64; 3]>,
    ground_m: Option<[f64; 2]>,
    above_ground_m: Option<f64>,
    terrain: &Heightmap,
) -> Result<DVec3, String> {
    match (position_m, ground_m, above_ground_m) {
        (Some(p), None, None) => Ok(DVec3::from_array(p)),
        (None, Some([x, z]), Some(above)) => {
            let ground = terrain
                .height_at_world(x, z)
                .ok_or_else(|| format!("ground_m [{x}, {z}] is outside the terrain"))?;
            Ok(DVec3::new(x, ground + above, z))
        }
        _ => Err("give position_m, or ground_m with above_ground_m".into()),
    }
}

fn catmull_rom(p0: DVec3, p1: DVec3, p2: DVec3, p3: DVec3, t: f64) -> DVec3 {
    let (t2, t3) = (t * t, t * t * t);
    0.5 * ((2.0 * p1)
        + (p2 - p0) * t
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3)
}
