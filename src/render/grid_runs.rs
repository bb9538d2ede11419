//! Runs of marked cells in a screen grid, row by row: the draws of a pass that covers only some
//! cells of a grid of quads made from the vertex index (6 vertices a cell, row by row from the
//! top): the second pass's terrain shading and the final depth's reduction.

use std::ops::Range;

/// The runs of consecutive marked cells of each row of `on` (a grid `across` cells wide, row by
/// row): the row and the run's columns.
pub(super) fn row_runs(on: &[bool], across: u32) -> Vec<(u32, Range<u32>)> {
    let mut runs = Vec::new();
    for (y, row) in on.chunks(across as usize).enumerate() {
        let mut x = 0;
        while x < row.len() {
            if !row[x] {
                x += 1;
                continue;
            }
            let start = x;
            while x < row.len() && row[x] {
                x += 1;
            }
            runs.push((y as u32, start as u32..x as u32));
        }
    }
    runs
}

/// The vertices of a run of cells `columns` in row `y` of a grid `across` cells wide.
pub(super) fn run_vertices(y: u32, columns: &Range<u32>, across: u32) -> Range<u32> {
    (y * across + columns.start) * 6..(y * across + columns.end) * 6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_are_each_rows_consecutive_marked_cells() {
        let on = [true, true, false, true, false, false, false, true];
        assert_eq!(row_runs(&on, 4), vec![(0, 0..2), (0, 3..4), (1, 3..4)]);
        assert_eq!(run_vertices(1, &(3..4), 4), 42..48);
        assert!(row_runs(&[false; 6], 3).is_empty());
    }
}
