//! Kinds of instanced draw a frame can leave out of its view, to price them (`--leave-out`).

use crate::visibility::instances::BatchLevel;

/// A kind of instanced draw, as `--leave-out` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrawKind {
    /// Static models that are not trees (buildings, walls, props).
    Buildings,
    /// Models that move (walkers, carts, birds).
    Movers,
    /// Levels 0 and 1 of trees (the ones near the camera).
    NearTrees,
    /// Their levels 2 and coarser (billboard clouds by default).
    FarTrees,
    /// Impostor cards.
    Impostors,
}

impl DrawKind {
    pub const ALL: [DrawKind; 5] = [
        DrawKind::Buildings,
        DrawKind::Movers,
        DrawKind::NearTrees,
        DrawKind::FarTrees,
        DrawKind::Impostors,
    ];

    pub fn name(self) -> &'static str {
        match self {
            DrawKind::Buildings => "buildings",
            DrawKind::Movers => "movers",
            DrawKind::NearTrees => "near-trees",
            DrawKind::FarTrees => "far-trees",
            DrawKind::Impostors => "impostors",
        }
    }

    /// The kind of a batch drawn at `level`, of a tree or not, in the movers' pass or not. Levels
    /// 2 and coarser are the far ones: where a built tree chain's billboard clouds start
    /// (`mesh::lod`'s `CLOUD_EPSILON_SHARES`).
    pub fn of(level: BatchLevel, is_tree: bool, moving: bool) -> DrawKind {
        match level {
            _ if moving => DrawKind::Movers,
            BatchLevel::Impostor => DrawKind::Impostors,
            BatchLevel::Mesh(_) if !is_tree => DrawKind::Buildings,
            BatchLevel::Mesh(level) if level <= 1 => DrawKind::NearTrees,
            BatchLevel::Mesh(_) => DrawKind::FarTrees,
        }
    }

    fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// Kinds of instanced draw a frame leaves out of its view (not of the shadow map), to measure what
/// they cost: the draws compete for the same cores, so leaving one out is the way to price it on a
/// CPU rasteriser. The image is then incomplete, and the frame-depth test, which trusts what the
/// first pass drew, culls less behind what is missing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct LeftOut(u8);

impl LeftOut {
    pub const NONE: LeftOut = LeftOut(0);

    /// A comma-separated list of [`DrawKind::name`]s; an unknown name is an error listing them.
    pub fn parse(list: &str) -> Result<Self, String> {
        let mut left_out = LeftOut::NONE;
        for word in list.split(',').map(str::trim).filter(|w| !w.is_empty()) {
            let Some(kind) = DrawKind::ALL.into_iter().find(|k| k.name() == word) else {
                let names: Vec<_> = DrawKind::ALL.iter().map(|k| k.name()).collect();
                return Err(format!(
                    "no draw kind `{word}` (kinds: {})",
                    names.join(", ")
                ));
            };
            left_out.0 |= kind.bit();
        }
        Ok(left_out)
    }

    pub fn contains(self, kind: DrawKind) -> bool {
        self.0 & kind.bit() != 0
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The kinds' names, comma-separated (`parse` reads it back).
    pub fn describe(self) -> String {
        let names: Vec<_> = DrawKind::ALL
            .into_iter()
            .filter(|&k| self.contains(k))
            .map(DrawKind::name)
            .collect();
        names.join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::{DrawKind, LeftOut};

    #[test]
    fn a_leave_out_list_reads_back_and_an_unknown_kind_names_the_kinds() {
        let left_out = LeftOut::parse("far-trees, impostors").unwrap();
        assert!(left_out.contains(DrawKind::FarTrees) && left_out.contains(DrawKind::Impostors));
        assert!(!left_out.contains(DrawKind::NearTrees) && !left_out.contains(DrawKind::Buildings));
        assert_eq!(LeftOut::parse(&left_out.describe()).unwrap(), left_out);
        assert!(LeftOut::parse("").unwrap().is_empty());
        let err = LeftOut::parse("trees").unwrap_err();
        assert!(
            err.contains("`trees`") && err.contains("near-trees, far-trees"),
            "{err}"
        );
    }

    #[test]
    fn a_batch_is_the_kind_its_level_and_model_make_it() {
        use crate::visibility::instances::BatchLevel::{Impostor, Mesh};
        assert_eq!(DrawKind::of(Impostor, true, false), DrawKind::Impostors);
        assert_eq!(DrawKind::of(Mesh(0), false, true), DrawKind::Movers);
        assert_eq!(DrawKind::of(Mesh(3), false, false), DrawKind::Buildings);
        assert_eq!(DrawKind::of(Mesh(1), true, false), DrawKind::NearTrees);
        assert_eq!(DrawKind::of(Mesh(2), true, false), DrawKind::FarTrees);
    }
}
