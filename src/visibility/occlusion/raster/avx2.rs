//! The rasteriser's band step in AVX2: the eight rows' spans at once (lane = row), then each tile at
//! once (lane = block). It mirrors `kernel::Portable` operation for operation, so the two builds
//! write the same bits (tested). One function per band keeps the band's values in registers.

use std::arch::x86_64::*;

use super::kernel::{merge_block, BlockRow, Kernel, TileRow, Triangle, FULL};
use super::{BLOCK_H, BLOCK_W, EMPTY_LAYER, NO_SPAN, TILE_W};

pub(super) struct Avx2;

impl Kernel for Avx2 {
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn draw_band(t: &Triangle, band_y: usize, mut tiles: TileRow<'_>) {
        let (first, last, covered) = spans(t, band_y);
        if covered == 0 {
            return;
        }
        // Per tile lane (block row h = lane / 4), its block row's covered columns.
        let lane_lo = min_per_half(first);
        let lane_end = _mm256_add_epi32(max_per_half(last), _mm256_set1_epi32(1));
        let lo = _mm256_extract_epi32::<0>(lane_lo).min(_mm256_extract_epi32::<4>(lane_lo));
        let hi = _mm256_extract_epi32::<0>(lane_end).max(_mm256_extract_epi32::<4>(lane_end)) - 1;
        // The plane at each block row's farthest covered row edge, less the a·x term.
        let plane = &t.plane;
        let row_depth = |h: usize| {
            let rows = (covered >> (h * BLOCK_H)) & 0xF;
            if rows == 0 {
                return 0.0;
            }
            let edge = if plane.b < 0.0 {
                32 - rows.leading_zeros()
            } else {
                rows.trailing_zeros()
            };
            // Via u32: a usize to f32 conversion branches on the sign bit.
            plane.b * ((band_y + h * BLOCK_H) as u32 as f32 + edge as f32) + plane.c
        };
        let row_depth = _mm256_setr_m128(_mm_set1_ps(row_depth(0)), _mm_set1_ps(row_depth(1)));
        let (a, floor) = (_mm256_set1_ps(plane.a), _mm256_set1_ps(plane.floor));
        let a_negative = plane.a < 0.0;
        for tile_x in lo as usize / TILE_W..=hi as usize / TILE_W {
            let x0 = (tile_x * TILE_W) as i32;
            let mask = coverage(x0, first, last);
            // The farthest depth over each block's covered columns.
            let x0 = _mm256_add_epi32(
                _mm256_set1_epi32(x0),
                _mm256_setr_epi32(0, 8, 16, 24, 0, 8, 16, 24),
            );
            let x_far = if a_negative {
                _mm256_min_epi32(
                    _mm256_add_epi32(x0, _mm256_set1_epi32(BLOCK_W as i32)),
                    lane_end,
                )
            } else {
                _mm256_max_epi32(x0, lane_lo)
            };
            let depth = _mm256_max_ps(
                _mm256_add_ps(_mm256_mul_ps(a, _mm256_cvtepi32_ps(x_far)), row_depth),
                floor,
            );
            let Some((reference, working, coverage)) = tiles.tile(tile_x) else {
                return;
            };
            // SAFETY: each slice holds eight 4-byte lanes.
            unsafe {
                let (z0, z1, m) = fold(
                    _mm256_loadu_ps(reference.as_ptr()),
                    _mm256_loadu_ps(working.as_ptr()),
                    _mm256_loadu_si256(coverage.as_ptr().cast()),
                    mask,
                    depth,
                );
                _mm256_storeu_ps(reference.as_mut_ptr(), z0);
                _mm256_storeu_ps(working.as_mut_ptr(), z1);
                _mm256_storeu_si256(coverage.as_mut_ptr().cast(), m);
            }
        }
    }
}

/// `kernel::merge_row` eight pixels per step; a partial block at the row's end goes the portable way.
#[target_feature(enable = "avx2")]
pub(super) fn merge_row(blocks: &BlockRow<'_>, row: &mut [f32]) {
    let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    for (bx, pixels) in row.chunks_mut(BLOCK_W).enumerate() {
        let (reference, covered, bits) = blocks.block(bx);
        let Some(pixels) = pixels.first_chunk_mut::<BLOCK_W>() else {
            merge_block((reference, covered, bits), pixels);
            continue;
        };
        let selected =
            _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(bits as i32), bit), bit);
        let depth = _mm256_blendv_ps(
            _mm256_set1_ps(reference),
            _mm256_set1_ps(covered),
            _mm256_castsi256_ps(selected),
        );
        // SAFETY: `pixels` holds eight f32.
        unsafe {
            let current = _mm256_loadu_ps(pixels.as_ptr());
            _mm256_storeu_ps(pixels.as_mut_ptr(), _mm256_max_ps(current, depth));
        }
    }
}

/// The rows' spans (`NO_SPAN`, `-NO_SPAN` where empty) and a bit per covered row.
#[inline]
#[target_feature(enable = "avx2")]
fn spans(t: &Triangle, band_y: usize) -> (__m256i, __m256i, u32) {
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let row = _mm256_add_epi32(_mm256_set1_epi32(band_y as i32), lane);
    let yc = _mm256_add_ps(_mm256_cvtepi32_ps(row), _mm256_set1_ps(0.5));
    let x_min = _mm256_max_ps(
        _mm256_max_ps(
            _mm256_max_ps(bound(t.lower[0], yc), bound(t.lower[1], yc)),
            bound(t.lower[2], yc),
        ),
        _mm256_set1_ps(t.xc_lowest),
    );
    let x_max = _mm256_min_ps(
        _mm256_min_ps(
            _mm256_min_ps(bound(t.upper[0], yc), bound(t.upper[1], yc)),
            bound(t.upper[2], yc),
        ),
        _mm256_set1_ps(t.xc_highest),
    );
    let half = _mm256_set1_ps(0.5);
    let first = _mm256_min_ps(
        _mm256_round_ps::<{ _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC }>(_mm256_sub_ps(
            x_min, half,
        )),
        _mm256_set1_ps(t.width),
    );
    let last = _mm256_max_ps(
        _mm256_round_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(_mm256_sub_ps(
            x_max, half,
        )),
        _mm256_set1_ps(-1.0),
    );
    // row ≥ y_first && row ≤ y_last && first ≤ last
    let covered = _mm256_andnot_si256(
        _mm256_or_si256(
            _mm256_cmpgt_epi32(_mm256_set1_epi32(t.y_first as i32), row),
            _mm256_cmpgt_epi32(row, _mm256_set1_epi32(t.y_last as i32)),
        ),
        _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(first, last)),
    );
    let first = _mm256_blendv_epi8(
        _mm256_set1_epi32(NO_SPAN),
        _mm256_cvttps_epi32(first),
        covered,
    );
    let last = _mm256_blendv_epi8(
        _mm256_set1_epi32(-NO_SPAN),
        _mm256_cvttps_epi32(last),
        covered,
    );
    let bits = _mm256_movemask_ps(_mm256_castsi256_ps(covered)) as u32;
    (first, last, bits)
}

/// A row's bound on pixel-centre x at the rows' centres `yc`: `k0 + k1·yc`.
#[inline]
#[target_feature(enable = "avx2")]
fn bound((k0, k1): (f32, f32), yc: __m256) -> __m256 {
    _mm256_add_ps(_mm256_set1_ps(k0), _mm256_mul_ps(_mm256_set1_ps(k1), yc))
}

/// The minimum of each 128-bit half (rows 0–3, rows 4–7), in every lane of that half.
#[inline]
#[target_feature(enable = "avx2")]
fn min_per_half(v: __m256i) -> __m256i {
    let v = _mm256_min_epi32(v, _mm256_shuffle_epi32::<0b01_00_11_10>(v));
    _mm256_min_epi32(v, _mm256_shuffle_epi32::<0b10_11_00_01>(v))
}

/// The maximum of each 128-bit half, in every lane of that half.
#[inline]
#[target_feature(enable = "avx2")]
fn max_per_half(v: __m256i) -> __m256i {
    let v = _mm256_max_epi32(v, _mm256_shuffle_epi32::<0b01_00_11_10>(v));
    _mm256_max_epi32(v, _mm256_shuffle_epi32::<0b10_11_00_01>(v))
}

/// Packs eight i32 to saturated bytes, repeating rows 0–3 in every 32-bit lane of the low half and
/// rows 4–7 in the high half: what each block of the tile needs.
#[inline]
#[target_feature(enable = "avx2")]
fn to_row_bytes(v: __m256i) -> __m256i {
    let words = _mm256_packs_epi32(v, v);
    _mm256_packs_epi16(words, words)
}

/// The tile's eight coverage masks, the tile's left pixel column being `x0`: one byte lane per
/// (block, row), 32 of them in one register, laid out as the masks are (block row h's row r of
/// block column c is byte `4(4h + c) + r`). Each row's span is taken relative to the tile as a
/// saturated byte: the window that matters, 0 … 32, survives saturation exactly, and anything
/// beyond it clamps to an empty or full row anyway.
#[inline]
#[target_feature(enable = "avx2")]
fn coverage(x0: i32, first: __m256i, last: __m256i) -> __m256i {
    let first = to_row_bytes(_mm256_sub_epi32(first, _mm256_set1_epi32(x0)));
    let end = to_row_bytes(_mm256_sub_epi32(last, _mm256_set1_epi32(x0 - 1)));
    let block_x = _mm256_setr_epi8(
        0, 0, 0, 0, 8, 8, 8, 8, 16, 16, 16, 16, 24, 24, 24, 24, 0, 0, 0, 0, 8, 8, 8, 8, 16, 16, 16,
        16, 24, 24, 24, 24,
    );
    let (zero, eight) = (_mm256_setzero_si256(), _mm256_set1_epi8(BLOCK_W as i8));
    let lo = _mm256_min_epi8(
        _mm256_max_epi8(_mm256_subs_epi8(first, block_x), zero),
        eight,
    );
    let hi = _mm256_min_epi8(_mm256_max_epi8(_mm256_subs_epi8(end, block_x), zero), eight);
    // Bits below column c: 0, 1, 3, …, 255 for c = 0 … 8 (a byte table, per 128-bit half).
    let below = _mm256_setr_epi8(
        0, 1, 3, 7, 15, 31, 63, 127, -1, 0, 0, 0, 0, 0, 0, 0, 0, 1, 3, 7, 15, 31, 63, 127, -1, 0,
        0, 0, 0, 0, 0, 0,
    );
    // Columns lo ≤ c < hi (none when hi ≤ lo).
    _mm256_andnot_si256(
        _mm256_shuffle_epi8(below, lo),
        _mm256_shuffle_epi8(below, hi),
    )
}

/// `kernel::fold`, lane by lane: the new (reference, working, coverage).
#[inline]
#[target_feature(enable = "avx2")]
fn fold(
    z0: __m256,
    z1: __m256,
    m: __m256i,
    mask: __m256i,
    depth: __m256,
) -> (__m256, __m256, __m256i) {
    let restart = _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_sub_ps(depth, z1), _mm256_sub_ps(z1, z0));
    let empty = _mm256_set1_ps(EMPTY_LAYER);
    let z1n = _mm256_min_ps(_mm256_blendv_ps(z1, empty, restart), depth);
    let mn = _mm256_or_si256(_mm256_andnot_si256(_mm256_castps_si256(restart), m), mask);
    let full = _mm256_set1_epi32(FULL as i32);
    let idle = _mm256_or_si256(
        _mm256_cmpeq_epi32(mask, _mm256_setzero_si256()),
        _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(depth, z0)),
    );
    let alone = _mm256_cmpeq_epi32(mask, full);
    let done = _mm256_cmpeq_epi32(mn, full);
    let as_ps = _mm256_castsi256_ps;
    // The reference only rises: to the layer when it completes, to the triangle when it covers
    // the block alone, to itself (`max` with 0) when idle. A `max`, not a blend with the loaded
    // value, which the compiler would turn into a masked store (microcoded on Zen).
    let lift = _mm256_blendv_ps(_mm256_setzero_ps(), z1n, as_ps(done));
    let lift = _mm256_blendv_ps(lift, depth, as_ps(alone));
    let new_z0 = _mm256_max_ps(z0, _mm256_andnot_ps(as_ps(idle), lift));
    let new_z1 = _mm256_blendv_ps(z1n, empty, as_ps(done));
    let new_z1 = _mm256_blendv_ps(new_z1, z1, as_ps(_mm256_or_si256(alone, idle)));
    let new_m = _mm256_andnot_si256(done, mn);
    let new_m = _mm256_blendv_epi8(new_m, m, _mm256_or_si256(alone, idle));
    (new_z0, new_z1, new_m)
}
