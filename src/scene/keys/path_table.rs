//! The keys of a camera path file (the README's path key table is generated from this).

use super::{
    Key, Kind, Range, Rule, ANY_DEGREES, COORDINATES, EYE_ABOVE_GROUND_M, GROUND_POINT,
    PITCH_DEGREES, REQUIRED, WORLD_POINT,
};

/// The keys of a camera path file.
pub const PATH_KEYS: &[Key] = &[
    Key {
        path: "coordinates",
        kind: COORDINATES,
        unit: "",
        default: "\"local\"",
        about: "\"crs\": the keys' x, z are the DEM's own coordinates",
    },
    Key {
        path: "key",
        kind: Kind::Tables(&[Rule::OneOf(&[
            &["position_m"],
            &["ground_m", "above_ground_m"],
        ])]),
        unit: "",
        default: REQUIRED,
        about: "timed poses; t_s must increase",
    },
    Key {
        path: "key.t_s",
        kind: Kind::Number(Range::closed(0.0, 1e7)),
        unit: "s",
        default: REQUIRED,
        about: "",
    },
    Key {
        path: "key.position_m",
        kind: WORLD_POINT,
        unit: "m",
        default: "none",
        about: "",
    },
    Key {
        path: "key.ground_m",
        kind: GROUND_POINT,
        unit: "m [x, z]",
        default: "none",
        about: "",
    },
    Key {
        path: "key.above_ground_m",
        kind: Kind::Number(EYE_ABOVE_GROUND_M),
        unit: "m",
        default: "none",
        about: "",
    },
    Key {
        path: "key.yaw_deg",
        kind: Kind::Number(ANY_DEGREES),
        unit: "degrees (0 north, 90 east)",
        default: REQUIRED,
        about: "",
    },
    Key {
        path: "key.pitch_deg",
        kind: Kind::Number(PITCH_DEGREES),
        unit: "degrees",
        default: REQUIRED,
        about: "",
    },
];
