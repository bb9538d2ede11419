//! The rasteriser's per-triangle set-up and its two inner steps, portable build. The AVX2 build
//! (`avx2.rs`) does the same operations in the same order, eight lanes at a time, so both write the
//! same bits: `min`/`max` follow the vector instructions' rule (`a < b ? a : b`), and nothing fuses.

use glam::Vec2;

use super::{ScreenVertex, BLOCK_H, BLOCK_W, EMPTY_LAYER, LANES, NO_SPAN, TILE_W};

/// Block columns per tile.
const TILE_COLUMNS: usize = 4;

/// Coverage is shrunk by this many pixels to absorb `f32` rounding of the edge functions.
const COVERAGE_EPSILON_PX: f32 = 1e-3;
pub(super) const FULL: u32 = u32::MAX;

/// The covered pixels of `N` rows, first and last inclusive; `NO_SPAN` and `-NO_SPAN` when none.
#[derive(Clone, Copy)]
struct RowSpans<const N: usize> {
    first: [i32; N],
    last: [i32; N],
}

/// The rasteriser's band step: one band of eight rows (a tile row) of a triangle.
pub(super) trait Kernel {
    /// Finds the rows' spans of the band starting at row `band_y` and folds the triangle into each
    /// tile they touch.
    ///
    /// # Safety
    /// The CPU must support the kernel's instructions.
    unsafe fn draw_band(t: &Triangle, band_y: usize, tiles: TileRow<'_>);
}

/// One row of tiles of the buffer, eight blocks per tile.
pub(super) struct TileRow<'a> {
    pub reference: &'a mut [f32],
    pub working: &'a mut [f32],
    pub coverage: &'a mut [u32],
}

/// One tile's eight blocks: reference, working and coverage lanes.
pub(super) type TileLanes<'a> = (&'a mut [f32], &'a mut [f32], &'a mut [u32]);

impl TileRow<'_> {
    /// Tile `tile_x`'s lanes; `None` past the row (which spans on the buffer never reach).
    #[inline(always)]
    pub fn tile(&mut self, tile_x: usize) -> Option<TileLanes<'_>> {
        let lanes = tile_x * LANES..(tile_x + 1) * LANES;
        Some((
            self.reference.get_mut(lanes.clone())?,
            self.working.get_mut(lanes.clone())?,
            self.coverage.get_mut(lanes)?,
        ))
    }
}

/// One pixel row's blocks: its tile row's three arrays, which lanes hold its blocks (`lane_row` to
/// `lane_row + 3` of each tile) and where its bits sit in their masks.
pub(super) struct BlockRow<'a> {
    pub reference: &'a [f32],
    pub working: &'a [f32],
    pub coverage: &'a [u32],
    pub lane_row: usize,
    pub shift: usize,
}

impl BlockRow<'_> {
    /// Block `bx` of the row: its reference, its covered pixels' depth and its row's 8 mask bits.
    #[inline(always)]
    pub fn block(&self, bx: usize) -> (f32, f32, u32) {
        let b = (bx / TILE_COLUMNS) * LANES + self.lane_row + bx % TILE_COLUMNS;
        let reference = self.reference[b];
        let covered = max(reference, self.working[b]);
        (reference, covered, (self.coverage[b] >> self.shift) & 0xFF)
    }
}

/// `row[x] = max(row[x], depth the blocks guarantee at x)`.
pub(super) fn merge_row(blocks: &BlockRow<'_>, row: &mut [f32]) {
    for (bx, pixels) in row.chunks_mut(BLOCK_W).enumerate() {
        merge_block(blocks.block(bx), pixels);
    }
}

/// One block's part of a row (up to 8 pixels).
#[inline(always)]
pub(super) fn merge_block((reference, covered, bits): (f32, f32, u32), pixels: &mut [f32]) {
    for (c, pixel) in pixels.iter_mut().enumerate() {
        let depth = if bits >> c & 1 != 0 {
            covered
        } else {
            reference
        };
        *pixel = max(*pixel, depth);
    }
}

/// A triangle's depth plane `d = a·x + b·y + c` and its farthest vertex depth.
pub(super) struct Plane {
    pub a: f32,
    pub b: f32,
    pub c: f32,
    pub floor: f32,
}

/// A band of eight rows (one tile row) of a triangle: its rows' spans, and per tile lane (block
/// `(c, h)` is lane `4h + c`) what finds the farthest depth over the block: the covered columns of
/// the block row `h` and the plane at its farthest covered row edge, less the `a·x` term.
struct Band {
    rows: RowSpans<LANES>,
    lane_lo: [i32; LANES],
    lane_end: [i32; LANES],
    lane_row_depth: [f32; LANES],
    /// The covered columns over the whole band.
    lo: i32,
    hi: i32,
}

impl Band {
    /// `None` when no row of the band is covered.
    #[inline(always)]
    fn new(rows: &RowSpans<LANES>, plane: &Plane, band_y: usize) -> Option<Self> {
        let mut band = Band {
            rows: *rows,
            lane_lo: [NO_SPAN; LANES],
            lane_end: [1 - NO_SPAN; LANES],
            lane_row_depth: [0.0; LANES],
            lo: NO_SPAN,
            hi: -NO_SPAN,
        };
        for h in 0..LANES / BLOCK_H {
            let (first, last) = (
                &rows.first[h * BLOCK_H..][..BLOCK_H],
                &rows.last[h * BLOCK_H..][..BLOCK_H],
            );
            let mut covered = 0u32;
            for r in 0..BLOCK_H {
                covered |= u32::from(first[r] <= last[r]) << r;
            }
            if covered == 0 {
                continue; // the lanes keep masks of 0: the tile step leaves them
            }
            // Empty rows hold NO_SPAN / −NO_SPAN, which neither bound takes.
            let lo = first.iter().fold(NO_SPAN, |a, &b| a.min(b));
            let hi = last.iter().fold(-NO_SPAN, |a, &b| a.max(b));
            let edge = if plane.b < 0.0 {
                32 - covered.leading_zeros() // below the last covered row
            } else {
                covered.trailing_zeros()
            };
            let y_far = (band_y + h * BLOCK_H) as u32 as f32 + edge as f32;
            let lanes = h * TILE_COLUMNS..(h + 1) * TILE_COLUMNS;
            band.lane_lo[lanes.clone()].fill(lo);
            band.lane_end[lanes.clone()].fill(hi + 1);
            band.lane_row_depth[lanes].fill(plane.b * y_far + plane.c);
            band.lo = band.lo.min(lo);
            band.hi = band.hi.max(hi);
        }
        (band.lo <= band.hi).then_some(band)
    }
}

/// A triangle ready to rasterise: per edge, the bound on pixel-centre x as a linear function of the
/// row's centre y, `k0 + k1·yc` (a·xc + b·yc + c − need ≥ 0 ⇔ xc ≥ (or ≤) k0 + k1·yc, `need` being
/// what makes the whole pixel square inside). Edges that bound x from the other side stand in as
/// the bounding box, so every row takes three `max` and three `min`; a horizontal edge bounds the
/// rows instead.
pub(super) struct Triangle {
    pub lower: [(f32, f32); 3],
    pub upper: [(f32, f32); 3],
    pub y_first: usize,
    pub y_last: usize,
    /// The lowest and highest pixel centres of the buffer's rows, and its width.
    pub xc_lowest: f32,
    pub xc_highest: f32,
    pub width: f32,
    pub plane: Plane,
}

impl Triangle {
    /// `None` when the triangle covers no row of the buffer, or is degenerate or not finite
    /// (skipping one only loses occlusion).
    /// Inlined into each kernel's caller: compiled for AVX2 there, `floor` and `ceil` are single
    /// instructions instead of calls.
    #[inline(always)]
    pub fn set_up(v: [ScreenVertex; 3], width: u32, height: u32) -> Option<Self> {
        let [p0, p1, p2] = [v[0].xy, v[1].xy, v[2].xy];
        let lo = p0.min(p1).min(p2);
        let hi = p0.max(p1).max(p2);
        // A pixel the triangle covers wholly lies in its bounding box and on the buffer: most
        // occluder triangles (off-screen, or smaller than a pixel) leave here, cheaply.
        let fits = |lo: f32, hi: f32, size: u32| {
            hi.min(size as f32).floor() - lo.max(0.0).ceil() >= 1.0 // false for NaN too
        };
        if !(fits(lo.x, hi.x, width) && fits(lo.y, hi.y, height)) {
            return None;
        }
        let area = (p1 - p0).perp_dot(p2 - p0);
        if !area.is_finite() || area.abs() <= 1e-8 {
            return None;
        }
        // Edge functions e(p) = a·x + b·y + c, positive inside (for either winding).
        let sign = area.signum();
        let edge = |a: Vec2, b: Vec2| {
            let ea = (a.y - b.y) * sign;
            let eb = (b.x - a.x) * sign;
            let ec = -(ea * a.x + eb * a.y);
            (ea, eb, ec)
        };
        let edges = [edge(p0, p1), edge(p1, p2), edge(p2, p0)];
        let (d0, d1, d2) = (v[0].depth, v[1].depth, v[2].depth);
        let inv = 1.0 / area;
        let a = ((d1 - d0) * (p2.y - p0.y) - (d2 - d0) * (p1.y - p0.y)) * inv;
        let b = ((d2 - d0) * (p1.x - p0.x) - (d1 - d0) * (p2.x - p0.x)) * inv;
        let plane = Plane {
            a,
            b,
            c: d0 - a * p0.x - b * p0.y,
            floor: d0.min(d1).min(d2),
        };

        let box_lower = (lo.x.floor() + 0.5, 0.0f32);
        let box_upper = (hi.x.ceil() - 0.5, 0.0f32);
        let (mut lower, mut upper) = ([box_lower; 3], [box_upper; 3]);
        let (mut yc_min, mut yc_max) = (lo.y.floor() + 0.5, hi.y.ceil() - 0.5);
        // Both candidates computed and one selected: which side an edge bounds is unpredictable,
        // and a mispredicted branch per edge cost more than the division it saves.
        for (i, &(a, b, c)) in edges.iter().enumerate() {
            let need = 0.5 * a.abs() + 0.5 * b.abs() + COVERAGE_EPSILON_PX * (a.abs() + b.abs());
            let rest0 = c - need;
            let x_bound = (-rest0 / a, -b / a);
            let y_bound = -rest0 / b;
            lower[i] = if a > 0.0 { x_bound } else { box_lower };
            upper[i] = if a < 0.0 { x_bound } else { box_upper };
            let horizontal = a == 0.0;
            yc_min = if horizontal && b > 0.0 {
                yc_min.max(y_bound)
            } else {
                yc_min
            };
            yc_max = if horizontal && b < 0.0 {
                yc_max.min(y_bound)
            } else {
                yc_max
            };
        }
        // Rows whose centre lies in [yc_min, yc_max] and on the buffer (centres at k + 0.5).
        let y_first = (yc_min - 0.5).ceil().max(0.0);
        let y_last = (yc_max - 0.5).floor().min(height as f32 - 1.0);
        let any_rows = y_first <= y_last; // false for NaN too
                                          // A bound finite on the first and last rows is finite between them: no NaN can drop an
                                          // edge inside `max`/`min` (where NaN would lose the edge, not the row).
        let finite_on = |yc: f32| {
            lower
                .iter()
                .chain(&upper)
                .all(|&(k0, k1)| (k0 + k1 * yc).is_finite())
        };
        let finite = [plane.a, plane.b, plane.c, plane.floor]
            .iter()
            .all(|v| v.is_finite())
            && finite_on(y_first + 0.5)
            && finite_on(y_last + 0.5);
        (any_rows && finite).then_some(Self {
            lower,
            upper,
            y_first: y_first as usize,
            y_last: y_last as usize,
            xc_lowest: 0.5,
            xc_highest: width as f32 - 0.5,
            width: width as f32,
            plane,
        })
    }
}

/// `max` as `vmaxps` computes it: the second operand unless the first is greater.
#[inline(always)]
pub(super) fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// `min` as `vminps` computes it.
#[inline(always)]
pub(super) fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// The portable kernels (SSE2 code on x86-64, whatever the compiler makes of them elsewhere).
pub(super) struct Portable;

impl Kernel for Portable {
    #[inline(always)]
    unsafe fn draw_band(t: &Triangle, band_y: usize, mut tiles: TileRow<'_>) {
        let Some(band) = Band::new(&spans(t, band_y), &t.plane, band_y) else {
            return;
        };
        for tile_x in band.lo as usize / TILE_W..=band.hi as usize / TILE_W {
            let Some((reference, working, coverage)) = tiles.tile(tile_x) else {
                return;
            };
            let x0 = (tile_x * TILE_W) as i32;
            for k in 0..LANES {
                let depth = block_depth(&band, k, x0, t.plane.a, t.plane.floor);
                let mask = block_coverage(&band, k, x0);
                (reference[k], working[k], coverage[k]) =
                    fold(reference[k], working[k], coverage[k], mask, depth);
            }
        }
    }
}

/// The spans of rows `band .. band + LANES`.
#[inline(always)]
fn spans(t: &Triangle, band: usize) -> RowSpans<LANES> {
    let mut spans = RowSpans {
        first: [NO_SPAN; LANES],
        last: [-NO_SPAN; LANES],
    };
    for i in 0..LANES {
        let row = band + i;
        let yc = row as u32 as f32 + 0.5;
        let bound = |(k0, k1): (f32, f32)| k0 + k1 * yc;
        let x_min = max(
            max(max(bound(t.lower[0]), bound(t.lower[1])), bound(t.lower[2])),
            t.xc_lowest,
        );
        let x_max = min(
            min(min(bound(t.upper[0]), bound(t.upper[1])), bound(t.upper[2])),
            t.xc_highest,
        );
        // Clamped so the integer conversion is exact; an empty row stays empty.
        let first = min((x_min - 0.5).ceil(), t.width);
        let last = max((x_max - 0.5).floor(), -1.0);
        if row >= t.y_first && row <= t.y_last && first <= last {
            (spans.first[i], spans.last[i]) = (first as i32, last as i32);
        }
    }
    spans
}

/// Block `k` of the tile at pixel column `x0`: its coverage mask, byte `r` holding row `r`'s pixels
/// (bit = column).
#[inline(always)]
fn block_coverage(band: &Band, k: usize, x0: i32) -> u32 {
    let (h, c) = (k / TILE_COLUMNS, k % TILE_COLUMNS);
    let x0 = x0 + (c * BLOCK_W) as i32;
    let mut mask = 0u32;
    for r in 0..BLOCK_H {
        let (first, last) = (
            band.rows.first[h * BLOCK_H + r],
            band.rows.last[h * BLOCK_H + r],
        );
        let lo = (first - x0).clamp(0, BLOCK_W as i32);
        let hi = (last + 1 - x0).max(lo).min(BLOCK_W as i32);
        mask |= ((1u32 << hi) - (1u32 << lo)) << (r * BLOCK_W);
    }
    mask
}

/// Block `k`'s farthest depth of the plane over its covered columns and rows.
#[inline(always)]
fn block_depth(band: &Band, k: usize, x0: i32, a: f32, floor: f32) -> f32 {
    let x0 = x0 + ((k % TILE_COLUMNS) * BLOCK_W) as i32;
    let x_far = if a < 0.0 {
        (x0 + BLOCK_W as i32).min(band.lane_end[k])
    } else {
        x0.max(band.lane_lo[k])
    };
    max(a * x_far as f32 + band.lane_row_depth[k], floor)
}

/// One block's update by a triangle covering `mask` no nearer than `depth` (see the module comment
/// of `raster` for why each case keeps the block conservative). Returns the new
/// `(reference, working, coverage)`.
#[inline(always)]
fn fold(z0: f32, z1: f32, m: u32, mask: u32, depth: f32) -> (f32, f32, u32) {
    // MOC's heuristic: a triangle nearer than the layer by more than the layer is nearer than the
    // reference starts a new layer.
    let restart = depth - z1 > z1 - z0;
    let (z1n, mn) = if restart { (EMPTY_LAYER, 0) } else { (z1, m) };
    let (z1n, mn) = (min(z1n, depth), mn | mask);
    let idle = mask == 0 || depth <= z0; // covers nothing here, or nothing nearer
    let alone = mask == FULL; // alone it covers the block: it lifts the reference
    let done = mn == FULL; // the layer is complete: it becomes the reference
    let lift = if idle {
        0.0
    } else if alone {
        depth
    } else if done {
        z1n
    } else {
        0.0
    };
    // The reference only rises (`max` with 0 leaves it, as it is never below +0).
    let z0n = max(z0, lift);
    if idle || alone {
        (z0n, z1, m)
    } else if done {
        (z0n, EMPTY_LAYER, 0)
    } else {
        (z0n, z1n, mn)
    }
}
