//! The sRGB transfer function (IEC 61966-2-1), for textures decoded or re-encoded on the CPU
//! (imagery mips, billboard clouds' atlases).

/// An 8-bit sRGB-encoded value as linear light in [0, 1].
pub fn to_linear(v: u8) -> f32 {
    let c = f32::from(v) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light (clamped to [0, 1]) as an 8-bit sRGB-encoded value, rounded.
pub fn from_linear(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// [`to_linear`] of every byte.
pub fn to_linear_table() -> [f32; 256] {
    std::array::from_fn(|i| to_linear(i as u8))
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_byte_survives_a_round_trip() {
        for v in 0..=255u8 {
            assert_eq!(super::from_linear(super::to_linear(v)), v);
        }
    }
}
