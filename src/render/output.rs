//! What a geometry pipeline writes, and the fragment entry and constants that go with it.

use super::layers::LAYER_FORMAT;

/// What a geometry pipeline writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// A layer's colour and ambient targets (`fs_main`), with or without the object-shadow code.
    Layer { object_shadows: bool },
    /// Impostor capture (`fs_capture`): unlit base colour and the model-space normal, each into a
    /// target of this format.
    Capture(wgpu::TextureFormat),
}

impl Output {
    pub fn fragment_entry(self) -> &'static str {
        match self {
            Output::Layer { .. } => "fs_main",
            Output::Capture(_) => "fs_capture",
        }
    }

    pub fn targets(self) -> Vec<Option<wgpu::ColorTargetState>> {
        match self {
            Output::Layer { .. } => {
                vec![Some(LAYER_FORMAT.into()), Some(LAYER_FORMAT.into())]
            }
            Output::Capture(format) => vec![Some(format.into()), Some(format.into())],
        }
    }

    /// Pipeline-overridable constants of the fragment stage (`OBJECT_SHADOWS` in sun_shadow.wgsl).
    pub fn constants(self) -> Vec<(&'static str, f64)> {
        match self {
            Output::Layer { object_shadows } => {
                vec![("OBJECT_SHADOWS", f64::from(u8::from(object_shadows)))]
            }
            Output::Capture(_) => Vec::new(),
        }
    }
}
