//! The AVX2 builds of
//! [`BackgroundClassifier::classify_within`](super::BackgroundClassifier)'s
//! per-pixel work: the first pass, the second pass's uncoloured blocks and
//! the background's nearest cells, eight pixels per step, every branch of
//! the scalar code (e.g. [`FirstPass::pixel`]) computed on both sides and
//! blended. The same `f32` operations in the same order as the scalar code
//! (no fused multiply-add, divisions as divisions, the same rounding), so
//! the same class maps; the rare pixels whose own colour lies in a marker
//! window are finished by the scalar [`own_classes`].

use std::arch::x86_64::*;

use super::{
    BackgroundRow, DARK_OFFSET_LEVELS, DARK_SATURATION, DARK_VALUE, EDGE_LEVELS, FirstPass,
    FrameStretch, PIXEL, Relative, Row, RowOut, SecondPass, own_classes,
};
use crate::vision::classify::avx2::{abs_difference, classify_rgb, extremes, hue_deg};
use crate::vision::flat::avx2::rgb_words;

/// [`FirstPass::row`] for the whole 8-pixel blocks of `row`: writes their
/// results into `out` (the caller copies the flat boxes; `out.own_hue`
/// holds 0s, which only a pixel its own colour classifies overwrites) and
/// counts them into its histograms; returns how many pixels it did (the
/// rest, under 8, are the caller's).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn first_pass(pass: &FirstPass, row: &Row, out: &mut RowOut) -> usize {
    let len = row.flat.len();
    let n = len / 8 * 8;
    assert!(row.own.len() >= 3 * len);
    assert!(
        row.background
            .iter()
            .chain(&row.means)
            .all(|c| c.len() >= len)
    );
    assert!(out.corrected.len() >= len && out.own_hue.len() >= len);
    // Four bytes a pixel, `[own, box]` each `[hue2, saturation]` (repr(C)).
    const _: () = assert!(std::mem::size_of::<[Relative; 2]>() == 4);
    let pixel = Thresholds {
        difference: PIXEL.map(|d| _mm256_set1_ps(d)),
        cutoff: _mm256_set1_ps(pass.pixel.0),
    };
    let boxed = Thresholds {
        difference: pass.flat_difference.map(|d| _mm256_set1_ps(d)),
        cutoff: _mm256_set1_ps(pass.boxed.0),
    };
    // The pixels of a row that fill the frame's own-colour histogram in a
    // flat box: even columns of even rows.
    let sampled = if row.y.is_multiple_of(2) {
        let even = (row.x0 % 2) as i32;
        _mm256_cmpeq_epi32(
            _mm256_and_si256(
                _mm256_add_epi32(
                    _mm256_set1_epi32(even),
                    _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
                ),
                _mm256_set1_epi32(1),
            ),
            _mm256_setzero_si256(),
        )
    } else {
        _mm256_setzero_si256()
    };
    let none = _mm256_set1_epi32(255);
    let zero = _mm256_setzero_si256();
    let mut i = 0;
    while i < n {
        // SAFETY (loads): i + 8 <= n <= every input's length (asserted).
        let c = unsafe { rgb(row.own, i) };
        let bg = row
            .background
            .map(|b| unsafe { _mm256_loadu_ps(b.as_ptr().add(i)) });
        // The marker's own windows on the pixel's own colour; the few
        // pixels they take are finished one by one.
        // `own_hue` starts at 0: only the pixels taken are written.
        let classes = classify_rgb(&pass.classifier.absolute, c);
        let mut taken = !_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(classes, zero)))
            as u32
            & 0xff;
        if taken != 0 {
            let mut lanes = [0i32; 8];
            // SAFETY: `lanes` holds eight i32.
            unsafe { _mm256_storeu_si256(lanes.as_mut_ptr() as *mut __m256i, classes) };
            while taken != 0 {
                let l = taken.trailing_zeros() as usize;
                let px = &row.own[3 * (i + l)..3 * (i + l) + 3];
                let own = [px[0], px[1], px[2]].map(f32::from);
                let bg = row.background.map(|b| b[i + l]);
                out.own_hue[i + l] = own_classes(lanes[l] as u8, own, bg);
                taken &= taken - 1;
            }
        }
        // SAFETY: eight bools, bytes of 0 or 1, at i + 8 <= len.
        let flat_bytes = unsafe { _mm_loadl_epi64(row.flat.as_ptr().add(i) as *const __m128i) };
        let flat = _mm256_cmpgt_epi32(_mm256_cvtepu8_epi32(flat_bytes), zero);
        let flat_bits = _mm256_movemask_ps(_mm256_castsi256_ps(flat)) as u32;
        // The box's colour where the box is flat, else none.
        let (box_hue2, box_saturation) = if flat_bits != 0 {
            let means = row
                .means
                .map(|m| unsafe { _mm256_loadu_ps(m.as_ptr().add(i)) });
            if let Some(stretch) = &pass.stretch {
                stretched(
                    pass,
                    stretch,
                    means,
                    bg,
                    flat_bits,
                    &mut out.stretched[i..i + 8],
                );
            }
            let (h, s) = relative(means, bg, &boxed);
            (_mm256_and_si256(h, flat), _mm256_blendv_epi8(none, s, flat))
        } else {
            (zero, none)
        };
        // The own colour is kept where the box is not flat, where the pixel
        // is sampled, and where the box's colour could match
        // (`could_match`: its saturation first, then its hue's balls).
        let sampled_bits = _mm256_movemask_ps(_mm256_castsi256_ps(sampled)) as u32 & flat_bits;
        let saturated = _mm256_andnot_si256(
            _mm256_cmpeq_epi32(box_saturation, none),
            _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GE_OQ>(
                _mm256_cvtepi32_ps(box_saturation),
                boxed.cutoff,
            )),
        );
        let mut maybe =
            _mm256_movemask_ps(_mm256_castsi256_ps(saturated)) as u32 & flat_bits & !sampled_bits;
        let mut kept = !flat_bits & 0xff | sampled_bits;
        if maybe != 0 {
            let mut hues = [0i32; 8];
            // SAFETY: `hues` holds eight i32.
            unsafe { _mm256_storeu_si256(hues.as_mut_ptr() as *mut __m256i, box_hue2) };
            while maybe != 0 {
                let l = maybe.trailing_zeros();
                if pass.classifier.hue_bits[hues[l as usize] as usize] != 0 {
                    kept |= 1 << l;
                }
                maybe &= maybe - 1;
            }
        }
        let keep = _mm256_cmpeq_epi32(
            _mm256_and_si256(
                _mm256_set1_epi32(kept as i32),
                _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128),
            ),
            _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128),
        );
        // Most flat boxes of a frame keep no own colour: it is not read.
        let (own_hue2, own_saturation) = if kept != 0 {
            let (h, s) = relative(c, bg, &pixel);
            (_mm256_and_si256(h, keep), _mm256_blendv_epi8(none, s, keep))
        } else {
            (zero, none)
        };
        // The histograms: bin 0 (no colour, or none at all) by counting,
        // the others lane by lane.
        let bin0 = |s: __m256i| {
            _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_or_si256(
                _mm256_cmpeq_epi32(s, none),
                _mm256_cmpeq_epi32(s, zero),
            ))) as u32
        };
        let (own_zero, box_zero) = (bin0(own_saturation), bin0(box_saturation));
        let ones = !flat_bits & 0xff;
        let [own_hist, box_hist] = &mut *out.histograms;
        own_hist[0] += (ones & own_zero).count_ones() + 4 * (sampled_bits & own_zero).count_ones();
        box_hist[0] += (flat_bits & box_zero).count_ones();
        let (mut own_rest, mut box_rest) =
            ((ones | sampled_bits) & !own_zero, flat_bits & !box_zero);
        if own_rest | box_rest != 0 {
            let (mut own_s, mut box_s) = ([0i32; 8], [0i32; 8]);
            // SAFETY: both hold eight i32.
            unsafe {
                _mm256_storeu_si256(own_s.as_mut_ptr() as *mut __m256i, own_saturation);
                _mm256_storeu_si256(box_s.as_mut_ptr() as *mut __m256i, box_saturation);
            }
            while own_rest != 0 {
                let l = own_rest.trailing_zeros();
                own_hist[own_s[l as usize] as usize] += if ones >> l & 1 == 1 { 1 } else { 4 };
                own_rest &= own_rest - 1;
            }
            while box_rest != 0 {
                let l = box_rest.trailing_zeros() as usize;
                box_hist[box_s[l] as usize] += 1;
                box_rest &= box_rest - 1;
            }
        }
        let pairs = _mm256_or_si256(
            _mm256_or_si256(own_hue2, _mm256_slli_epi32::<8>(own_saturation)),
            _mm256_or_si256(
                _mm256_slli_epi32::<16>(box_hue2),
                _mm256_slli_epi32::<24>(box_saturation),
            ),
        );
        // SAFETY: i + 8 <= len <= corrected.len(), four bytes each, in the
        // order of `Relative`'s repr(C) fields on little-endian x86-64.
        unsafe { _mm256_storeu_si256(out.corrected.as_mut_ptr().add(i) as *mut __m256i, pairs) };
        i += 8;
    }
    n
}

/// [`FirstPass::stretched_classes`] of the eight boxes `means` whose
/// lanes are set in `flat_bits`, into `out` (eight bytes, 0 on entry): the
/// stretched colours' classes eight at a time, the few that a window takes
/// finished one by one by the scalar code.
#[target_feature(enable = "avx2")]
fn stretched(
    pass: &FirstPass,
    stretch: &FrameStretch,
    means: [__m256; 3],
    bg: [__m256; 3],
    flat_bits: u32,
    out: &mut [u8],
) {
    let c: [__m256; 3] = std::array::from_fn(|k| {
        let v = _mm256_mul_ps(
            _mm256_sub_ps(means[k], _mm256_set1_ps(stretch.black[k])),
            _mm256_set1_ps(stretch.gain[k]),
        );
        _mm256_min_ps(_mm256_max_ps(v, _mm256_setzero_ps()), _mm256_set1_ps(255.0))
    });
    let classes = classify_rgb(&pass.classifier.absolute, c);
    let mut taken = !_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(
        classes,
        _mm256_setzero_si256(),
    ))) as u32
        & flat_bits;
    if taken == 0 {
        return;
    }
    let (mut m, mut b) = ([[0f32; 8]; 3], [[0f32; 8]; 3]);
    for k in 0..3 {
        // SAFETY: each holds eight f32.
        unsafe {
            _mm256_storeu_ps(m[k].as_mut_ptr(), means[k]);
            _mm256_storeu_ps(b[k].as_mut_ptr(), bg[k]);
        }
    }
    while taken != 0 {
        let l = taken.trailing_zeros() as usize;
        out[l] = pass.stretched_classes(stretch, m.map(|c| c[l]), b.map(|c| c[l]));
        taken &= taken - 1;
    }
}

/// [`SecondPass::pixel`] for the whole 8-pixel blocks of the window into
/// `classes` and `added` (the latter all `false` on entry); returns how many
/// pixels it did (the rest, under 8, are the caller's). A block whose
/// corrected colours are all none or less saturated than any ball asks for
/// (most of a frame) takes its own classes as they are.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn second_pass(
    pass: &SecondPass,
    classes: &mut [u8],
    added: &mut [bool],
) -> usize {
    let len = pass.corrected.len();
    let n = len / 8 * 8;
    assert!(pass.flat_box.len() >= len && pass.own_hue.len() >= len);
    assert!(classes.len() >= len && added.len() >= len);
    let [own_least, box_least] = pass.least.map(|l| _mm256_set1_epi32(i32::from(l)));
    let (byte, none) = (_mm256_set1_epi32(0xff), _mm256_set1_epi32(255));
    let mut i = 0;
    while i < n {
        // SAFETY: i + 8 <= n <= corrected.len(), four bytes a pixel (see
        // `first_pass`).
        let pairs = unsafe { _mm256_loadu_si256(pass.corrected.as_ptr().add(i) as *const __m256i) };
        let own = _mm256_and_si256(_mm256_srli_epi32::<8>(pairs), byte);
        let boxed = _mm256_srli_epi32::<24>(pairs);
        let classless = _mm256_and_si256(
            _mm256_or_si256(
                _mm256_cmpgt_epi32(own_least, own),
                _mm256_cmpeq_epi32(own, none),
            ),
            _mm256_or_si256(
                _mm256_cmpgt_epi32(box_least, boxed),
                _mm256_cmpeq_epi32(boxed, none),
            ),
        );
        // Empty for the usual classifier: no stretched classes.
        let stretched = pass
            .stretched
            .get(i..i + 8)
            .map_or(0, |b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
        if _mm256_movemask_ps(_mm256_castsi256_ps(classless)) == 0xff && stretched == 0 {
            classes[i..i + 8].copy_from_slice(&pass.own_hue[i..i + 8]);
        } else {
            for k in i..i + 8 {
                (classes[k], added[k]) = pass.pixel(k);
            }
        }
        i += 8;
    }
    n
}

/// [`BackgroundRow::nearest_cell`] for the whole 8-column blocks of a row
/// whose own colours are `pixels` (RGB); returns how many columns it did
/// (the rest, under 8, are the caller's).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn nearest_cells(row: &mut BackgroundRow, pixels: &[u8]) -> usize {
    let len = row.edge.len();
    let n = len / 8 * 8;
    assert!(pixels.len() >= 3 * len);
    assert!(
        row.colour
            .iter()
            .chain(row.corners.iter().flatten())
            .all(|c| c.len() >= len)
    );
    let limit = _mm256_set1_ps(EDGE_LEVELS);
    let mut x = 0;
    while x < n {
        // SAFETY (loads and stores): x + 8 <= n <= every slice's length
        // (asserted); the edges are bools, bytes of 0 or 1.
        let edge_bytes = unsafe { _mm_loadl_epi64(row.edge.as_ptr().add(x) as *const __m128i) };
        if _mm_cvtsi128_si64(edge_bytes) == 0 {
            x += 8;
            continue;
        }
        let edge = _mm256_cmpgt_epi32(_mm256_cvtepu8_epi32(edge_bytes), _mm256_setzero_si256());
        let own = unsafe { rgb(pixels, x) };
        let corner = |m: usize| {
            row.corners[m]
                .each_ref()
                .map(|c| unsafe { _mm256_loadu_ps(c.as_ptr().add(x)) })
        };
        // Each cell's distance once; the first nearest wins ties (the
        // distances are sums of magnitudes: no NaN, no −0).
        let mut nearest = corner(0);
        let mut distance = unlike(nearest, own);
        for m in 1..4 {
            let cell = corner(m);
            let u = unlike(cell, own);
            let nearer = _mm256_cmp_ps::<_CMP_LT_OQ>(u, distance);
            distance = _mm256_blendv_ps(distance, u, nearer);
            nearest = std::array::from_fn(|k| _mm256_blendv_ps(nearest[k], cell[k], nearer));
        }
        let take = _mm256_and_ps(
            _mm256_castsi256_ps(edge),
            _mm256_cmp_ps::<_CMP_LE_OQ>(distance, limit),
        );
        for (colour, nearest) in row.colour.iter_mut().zip(nearest) {
            let p = unsafe { colour.as_mut_ptr().add(x) };
            unsafe { _mm256_storeu_ps(p, _mm256_blendv_ps(_mm256_loadu_ps(p), nearest, take)) };
        }
        x += 8;
    }
    n
}

/// [`super::unlike`] of eight pairs of colours.
#[inline]
#[target_feature(enable = "avx2")]
fn unlike(a: [__m256; 3], b: [__m256; 3]) -> __m256 {
    _mm256_add_ps(
        _mm256_add_ps(abs_difference(a[0], b[0]), abs_difference(a[1], b[1])),
        abs_difference(a[2], b[2]),
    )
}

/// The tests of [`Relative::of`]: the least difference from the background
/// per channel, and the saturation below which the hue is not read.
struct Thresholds {
    difference: [__m256; 3],
    cutoff: __m256,
}

/// Eight pixels' own colours from their RGB bytes at pixel `i`, channel by
/// channel.
///
/// # Safety
/// `own` must hold pixels `i .. i + 8`.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn rgb(own: &[u8], i: usize) -> [__m256; 3] {
    // SAFETY: `own` holds pixels i .. i + 8 (the caller's promise).
    unsafe { rgb_words(own, i) }.map(|c| _mm256_cvtepi32_ps(c))
}

/// [`Relative::of`] of eight colours `c` against their backgrounds `bg`:
/// their `hue2` and `saturation`, one a lane.
#[inline]
#[target_feature(enable = "avx2")]
fn relative(c: [__m256; 3], bg: [__m256; 3], thresholds: &Thresholds) -> (__m256i, __m256i) {
    let none = _mm256_set1_epi32(255);
    // Within noise of the background in every channel, or dark and grey.
    let near = (0..3)
        .map(|k| _mm256_cmp_ps::<_CMP_LT_OQ>(abs_difference(c[k], bg[k]), thresholds.difference[k]))
        .fold(_mm256_castsi256_ps(_mm256_set1_epi32(-1)), |all, m| {
            _mm256_and_ps(all, m)
        });
    let (max, min) = extremes(c);
    let dark = _mm256_and_ps(
        _mm256_cmp_ps::<_CMP_LT_OQ>(
            _mm256_div_ps(max, _mm256_set1_ps(255.0)),
            _mm256_set1_ps(DARK_VALUE),
        ),
        _mm256_cmp_ps::<_CMP_LT_OQ>(
            _mm256_sub_ps(max, min),
            _mm256_mul_ps(_mm256_set1_ps(DARK_SATURATION), max),
        ),
    );
    let nothing = _mm256_or_ps(near, dark);
    if _mm256_movemask_ps(nothing) == 0xff {
        return (_mm256_setzero_si256(), none);
    }
    let offset = _mm256_set1_ps(DARK_OFFSET_LEVELS);
    let ratio: [__m256; 3] = std::array::from_fn(|k| {
        _mm256_div_ps(_mm256_add_ps(c[k], offset), _mm256_add_ps(bg[k], offset))
    });
    let (max, min) = extremes(ratio);
    let delta = _mm256_sub_ps(max, min);
    // Not `delta > 0`: grey.
    let grey = _mm256_cmp_ps::<_CMP_NGT_UQ>(delta, _mm256_setzero_ps());
    // `round_unit(delta / max · 254)`.
    let x = _mm256_mul_ps(_mm256_div_ps(delta, max), _mm256_set1_ps(254.0));
    let whole = _mm256_cvttps_epi32(x);
    let half_up = _mm256_cmp_ps::<_CMP_GE_OQ>(
        _mm256_sub_ps(x, _mm256_cvtepi32_ps(whole)),
        _mm256_set1_ps(0.5),
    );
    let saturation = _mm256_sub_epi32(whole, _mm256_castps_si256(half_up));
    let low = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_cvtepi32_ps(saturation), thresholds.cutoff);
    let hue = hue_deg(ratio, max, delta);
    let bin = _mm256_cvttps_epi32(_mm256_mul_ps(hue, _mm256_set1_ps(0.5)));
    // `hue` is in [0, 360]: 360 is 0 again.
    let bin = _mm256_andnot_si256(_mm256_cmpeq_epi32(bin, _mm256_set1_epi32(180)), bin);
    let absent = _mm256_castps_si256(_mm256_or_ps(nothing, grey));
    let unread = _mm256_or_si256(absent, _mm256_castps_si256(low));
    (
        _mm256_andnot_si256(unread, bin),
        _mm256_blendv_epi8(saturation, none, absent),
    )
}

#[cfg(test)]
mod tests {
    use super::super::{Cutoff, MIN_RELATIVE_SATURATION};
    use super::*;
    use crate::vision::classify::avx2::tests::{lanes, vector};

    /// Colours on a grid of every second level (and 255) against each
    /// background and thresholds, eight blues at a time, against
    /// [`Relative::of`].
    #[target_feature(enable = "avx2")]
    fn every_relative(backgrounds: &[[f32; 3]], thresholds: &[([f32; 3], f32)]) -> usize {
        let levels: Vec<u8> = (0..=255u8).step_by(2).chain([255]).collect();
        let mut coloured = 0;
        for &bg in backgrounds {
            for &(difference, least) in thresholds {
                let cutoff = Cutoff::new(least);
                let t = Thresholds {
                    difference: difference.map(|d| _mm256_set1_ps(d)),
                    cutoff: _mm256_set1_ps(cutoff.0),
                };
                let bgs = bg.map(|v| _mm256_set1_ps(v));
                for &r in &levels {
                    for &g in &levels {
                        for blues in levels.chunks_exact(8) {
                            let c = [
                                vector([f32::from(r); 8]),
                                vector([f32::from(g); 8]),
                                vector(std::array::from_fn(|l| f32::from(blues[l]))),
                            ];
                            let (hue2, saturation) = relative(c, bgs, &t);
                            let (hue2, saturation) = (lanes(hue2), lanes(saturation));
                            for (l, &b) in blues.iter().enumerate() {
                                let colour = [r, g, b].map(f32::from);
                                let want = Relative::of(colour, bg, difference, cutoff);
                                let got = (hue2[l], saturation[l]);
                                let want = (i32::from(want.hue2), i32::from(want.saturation));
                                assert_eq!(got, want, "rgb {r} {g} {b} on {bg:?}");
                                coloured += usize::from(want.1 != 255 && want.0 != 0);
                            }
                        }
                    }
                }
            }
        }
        coloured
    }

    #[test]
    fn eight_lanes_correct_colours_as_the_scalar_pass() {
        if !crate::cpu::has_avx2() {
            eprintln!("no AVX2 on this CPU");
            return;
        }
        // Black, white, water, interpolated (not whole) levels, and a grey
        // of 10 against which (26, 18, 18) has a saturation of exactly
        // 63.5 / 254 (the rounding's half).
        let backgrounds = [
            [0.0, 0.0, 0.0],
            [255.0, 255.0, 255.0],
            [40.0, 120.0, 150.0],
            [87.3, 92.6, 80.1],
            [10.0, 10.0, 10.0],
        ];
        let thresholds = [
            ([8.0; 3], MIN_RELATIVE_SATURATION),
            ([1.0, 1.3, 2.0], 0.07),
            ([8.0; 3], 0.0),
        ];
        // SAFETY: the CPU has AVX2.
        let coloured = unsafe { every_relative(&backgrounds, &thresholds) };
        assert!(coloured > 100_000, "{coloured} colours with a hue");
    }
}
