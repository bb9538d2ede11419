//! The page table of a streamed terrain: for every finest-level tile position, the finest tile held
//! on the GPU that covers it. The terrain shader finds a sample's tile through it, and every tile
//! holding a sample holds the same value, so a node reads the same heights whichever level serves it.

use super::{TileId, TileLayout};

/// A page with no resident tile over it.
pub const NO_TILE: u32 = u32::MAX;

/// Most GPU slots a page entry can name (16 bits; the level takes the rest).
pub const MAX_SLOTS: u32 = 1 << 16;

/// One page's entry: the atlas slot in the low 16 bits, the tile's level above them.
pub fn page_entry(slot: u32, level: u32) -> u32 {
    debug_assert!(slot < MAX_SLOTS);
    slot | (level << 16)
}

/// Row-major entries, `side × side`: one per tile of the finest level.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PageTable {
    pub side: u32,
    pub entries: Vec<u32>,
}

impl PageTable {
    /// The table for `resident` tiles (with their slots): coarser levels are written first, so a
    /// finer tile wins where both cover a page.
    pub fn build(layout: &TileLayout, resident: impl IntoIterator<Item = (TileId, u32)>) -> Self {
        let finest = layout.levels() - 1;
        let side = layout.tiles_per_side(finest);
        let mut entries = vec![NO_TILE; side as usize * side as usize];
        let mut tiles: Vec<(TileId, u32)> = resident.into_iter().collect();
        tiles.sort_by_key(|(id, _)| id.level);
        for (id, slot) in tiles {
            let span = 1u32 << (finest - id.level);
            let entry = page_entry(slot, id.level);
            for z in id.y * span..(id.y + 1) * span {
                let row = z as usize * side as usize;
                let (x0, x1) = ((id.x * span) as usize, ((id.x + 1) * span) as usize);
                entries[row + x0..row + x1].fill(entry);
            }
        }
        Self { side, entries }
    }

    /// The entry over page (x, z).
    pub fn get(&self, x: u32, z: u32) -> u32 {
        self.entries[z as usize * self.side as usize + x as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finer_tiles_win_and_uncovered_pages_stay_empty() {
        // 4 levels: the finest has 8 × 8 tiles.
        let layout = TileLayout::new(8 * 16 + 1, 16);
        assert_eq!(layout.levels(), 4);
        let root = TileId {
            level: 0,
            x: 0,
            y: 0,
        };
        let fine = TileId {
            level: 3,
            x: 5,
            y: 2,
        };
        let mid = TileId {
            level: 1,
            x: 1,
            y: 0,
        };
        let pages = PageTable::build(&layout, [(fine, 7), (root, 1), (mid, 3)]);
        assert_eq!(pages.side, 8);
        assert_eq!(pages.get(0, 0), page_entry(1, 0));
        assert_eq!(pages.get(4, 3), page_entry(3, 1));
        assert_eq!(pages.get(5, 2), page_entry(7, 3));
        assert_eq!(pages.get(7, 7), page_entry(1, 0));
        let none = PageTable::build(&layout, [(mid, 3)]);
        assert_eq!(none.get(0, 0), NO_TILE);
        assert_eq!(none.get(7, 3), page_entry(3, 1));
        assert_eq!(none.get(7, 4), NO_TILE);
    }
}
