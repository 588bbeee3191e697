//! Forward-scatter blur across pixels: the light that left a surface and was
//! scattered by a small angle on its way still arrives, but from a little
//! beside the surface's direction.
//!
//! Of the light that reaches a pixel of range `z` from its surface, the share
//! `1 − e^{−b_f z}` was scattered forward at least once (`b_f` the forward
//! scattering per metre). One event of angular width θ, at a point spread
//! uniformly along the path, displaces the image by θ (1 − s/z), whose RMS is
//! θ/√3; `n ≈ b_f z` events add in quadrature. The blurred share is spread by
//! a Gaussian of width `σ = f θ √((1 + b_f z)/3)` pixels (`f` the focal length)
//! — a range-dependent blur that is cheap: the image is blurred at a few
//! fixed widths (three box passes each, whose cost does not depend on the
//! width; the wide ones on the image decimated by 2, 4 or 8 and read back
//! bilinearly) and each pixel blends the two levels around its own σ. Open water
//! (no surface) is blurred at the widest level: it is all scattered light.
//!
//! The gather (each pixel reads its neighbourhood at its own width) keeps a
//! uniform image uniform and conserves its light; near a depth edge it is the
//! usual approximation of a scatter.

mod lanes;
mod px;
#[cfg(target_arch = "x86_64")]
mod wide;

use super::{RadianceImage, fastexp};
use px::Px;

/// The blur levels: each is three box passes of radius `r` on the image
/// decimated by `D` (the mean of D×D blocks), read back bilinearly. A level
/// is decimated only where its blur is 2.5 decimated pixels or more,
/// where the decimation and the interpolation add a small, known variance
/// (see [`level_sigma`]) and no visible structure; the wide levels thus cost
/// a 16th or a 64th of a full-resolution one.
const LEVELS: [(usize, usize); 10] = [
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (2, 3),
    (4, 2),
    (4, 3),
    (4, 5),
    (8, 4),
    (8, 7),
];

/// The range up to which a pixel's blur comes from a table, mm.
const MIX_TABLE_MM: usize = 65_536;

/// The Gaussian width of a level, full-resolution pixels: three box passes
/// of radius `r` blur by `√(r (r + 1))` decimated pixels (each pass's
/// variance is r (r + 1)/3); the block mean adds `(D² − 1)/12` and the
/// bilinear read `D²/6` (the variance of its weights, averaged over the
/// phase), per axis.
fn level_sigma((d, r): (usize, usize)) -> f32 {
    let d2 = (d * d) as f32;
    let mut variance = d2 * (r * (r + 1)) as f32;
    if d > 1 {
        variance += (d2 - 1.0) / 12.0 + d2 / 6.0;
    }
    variance.sqrt()
}

/// One pixel's blur in one channel: the blurred share `1 − e^{−b_f z}`, the
/// lower of the two levels around its σ (0 = sharp) and the upper one's weight.
#[derive(Debug, Clone, Copy)]
struct Mix {
    share: f32,
    lower: u8,
    frac: f32,
}

/// What open water (no surface) gets: all of it scattered, the widest level.
const OPEN: Mix = Mix {
    share: 1.0,
    lower: (LEVELS.len() - 1) as u8,
    frac: 1.0,
};

/// One pixel's mixes in the three channels, side by side for the blend.
/// `share` and `frac` lead, side by side, for [`wide::blend_pairs`]'
/// 32-byte load.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct Mixes {
    /// Each channel's blurred share.
    share: Px,
    /// Each channel's weight of its upper level.
    frac: Px,
    /// The lower level of every blurred channel, or [`SPLIT`] where they
    /// differ.
    lower: u8,
    /// Each channel's lower level.
    lowers: [u8; 3],
}

/// [`Mixes::lower`] where the channels lie between different levels.
const SPLIT: u8 = u8::MAX;

impl Mixes {
    /// The mixes `each` of the `active` channels (the others' are not read).
    fn of(each: [Mix; 3], active: [bool; 3]) -> Mixes {
        let lead = active.iter().position(|&a| a).unwrap_or(0);
        let shared = (0..3).all(|ch| !active[ch] || each[ch].lower == each[lead].lower);
        let share = Px::new([each[0].share, each[1].share, each[2].share, 0.0]);
        let frac = Px::new([each[0].frac, each[1].frac, each[2].frac, 0.0]);
        Mixes {
            share,
            frac,
            lower: if shared { each[lead].lower } else { SPLIT },
            lowers: each.map(|m| m.lower),
        }
    }

    /// Each channel's sharp share, `1 − share`.
    #[inline]
    fn keep(&self) -> Px {
        Px::splat(1.0) - self.share
    }

    /// Each channel's weight of its lower level, `1 − frac`.
    #[inline]
    fn rest(&self) -> Px {
        Px::splat(1.0) - self.frac
    }
}

/// One channel's mixes by range in steps of a millimetre (a step moves σ by
/// less than a hundredth of a pixel), for one medium and camera, grown to
/// the farthest surface a frame has shown: a docking run's frames share it,
/// so no pixel and no frame pays for its exponential, root and search.
#[derive(Default)]
struct MixTable {
    /// The medium and camera the table is for: `b_f` and θ's bits.
    key: (u32, u32),
    mixes: Vec<Mix>,
}

impl MixTable {
    /// The table for `key`, holding at least `entries` millimetres.
    fn ensure(&mut self, key: (u32, u32), entries: usize, sigmas: &[f32; LEVELS.len() + 1]) {
        if self.key != key {
            self.key = key;
            self.mixes.clear();
        }
        let (b_f, theta_px) = (f32::from_bits(key.0), f32::from_bits(key.1));
        for mm in self.mixes.len()..entries {
            self.mixes.push(mix_at(b_f, theta_px, sigmas, mm as f32));
        }
    }
}

/// The mix of a pixel at range `d` mm.
fn mix_at(b_f: f32, theta_px: f32, sigmas: &[f32; LEVELS.len() + 1], d: f32) -> Mix {
    let top = sigmas.len() - 1;
    let n = b_f * d.max(0.0) / 1000.0;
    let sigma = theta_px * ((1.0 + n) / 3.0).sqrt();
    let k = sigmas.partition_point(|&s| s <= sigma).clamp(1, top);
    let frac = ((sigma - sigmas[k - 1]) / (sigmas[k] - sigmas[k - 1])).min(1.0);
    Mix {
        share: 1.0 - fastexp::exp(-n),
        lower: (k - 1) as u8,
        frac,
    }
}

/// The buffers of a blur, kept from frame to frame (per thread): a frame
/// allocates nothing once the first has sized them.
#[derive(Default)]
struct Scratch {
    /// The image, sharp, its channels side by side: made only for a
    /// full-resolution level (the others decimate the image itself).
    source: Vec<Px>,
    /// The decimations by 2, 4 and 8 (index 0 unused: the source).
    decimated: [Vec<Px>; 4],
    /// Each level's blurred plane (index 0 unused: the source).
    layers: [Vec<Px>; LEVELS.len() + 1],
    /// Each level's row at the current full-resolution row, blended between
    /// its two decimated rows (index 0: the sharp row, where a pixel reads
    /// it as its lower level), and its last value once more, so that a
    /// read's second sample is always the next one.
    lines: [Vec<Px>; LEVELS.len() + 1],
    /// The box passes' intermediate plane and column sums.
    box_tmp: Vec<Px>,
    box_sums: Vec<Px>,
    /// The bilinear reads per octave along columns and rows, for `reads_for`.
    reads: [(Vec<Column>, Vec<Read>); 4],
    /// [`pair_columns`] of each octave's column reads.
    pairs: [Vec<PairColumn>; 4],
    /// Per pixel of the current row: its slot in the frame's mixes, or
    /// [`BEYOND`].
    slots: Vec<u32>,
    reads_for: (usize, usize),
    tables: [MixTable; 3],
    /// The three channels' mixes side by side, this frame's ranges from
    /// the nearest surface's millimetre.
    mixes: Vec<Mixes>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::default();
}

/// The octave (log₂ of the decimation) of a level, 0 for the sharp image.
const fn octave(level: usize) -> usize {
    if level == 0 {
        0
    } else {
        LEVELS[level - 1].0.trailing_zeros() as usize
    }
}

/// [`octave`] of every level, by index.
const OCTAVES: [usize; LEVELS.len() + 1] = {
    let mut out = [0; LEVELS.len() + 1];
    let mut level = 0;
    while level < out.len() {
        out[level] = octave(level);
        level += 1;
    }
    out
};

/// Blurs `image` in place by forward scattering `b_f` (per channel, m⁻¹)
/// with one event's width `theta_px` (the forward angle times the focal
/// length, pixels).
pub(crate) fn forward_scatter(image: &mut RadianceImage, b_f: [f32; 3], theta_px: f32) {
    let (w, h) = (image.width as usize, image.height as usize);
    if w == 0 || h == 0 || b_f.iter().all(|&b| b <= 0.0) || theta_px <= 0.0 {
        return;
    }
    let wide = seadock_core::cpu::has_avx();
    SCRATCH.with(|scratch| {
        forward_scatter_with(&mut scratch.borrow_mut(), image, (b_f, theta_px), wide)
    });
}

/// [`forward_scatter`] in the buffers of `scratch`, two pixels at a time
/// in AVX registers if `wide` (the processor has AVX; the same image).
fn forward_scatter_with(
    scratch: &mut Scratch,
    image: &mut RadianceImage,
    (b_f, theta_px): ([f32; 3], f32),
    wide: bool,
) {
    let (w, h) = (image.width as usize, image.height as usize);
    let mut sigmas = [0.0f32; LEVELS.len() + 1];
    for (s, &l) in sigmas[1..].iter_mut().zip(&LEVELS) {
        *s = level_sigma(l);
    }
    // The ranges the frame holds: each pixel finds its mix by its own
    // range in the blend.
    let Ranges {
        table,
        open,
        beyond: far,
    } = Ranges::of(&image.distance_mm);
    let (nearest, farthest) = match table {
        Some((n, f)) => (n, Some(f)),
        None => (usize::MAX, None),
    };
    if scratch.reads_for != (w, h) {
        scratch.reads = std::array::from_fn(|o| {
            let columns = axis_reads(w, 1 << o)
                .into_iter()
                .map(|(x0, _, fx)| (x0, Px::splat(fx)))
                .collect();
            (columns, axis_reads(h, 1 << o))
        });
        scratch.pairs = std::array::from_fn(|o| pair_columns(&scratch.reads[o].0));
        scratch.reads_for = (w, h);
    }
    let mut tables = std::mem::take(&mut scratch.tables);
    // The levels some pixel of some channel reads: σ grows with range, so
    // per channel those from the nearest surface's to the farthest's, and
    // the widest two for open water (a scene at one range reads two or
    // three of the ten).
    let mut used = [false; LEVELS.len() + 1];
    let mut active = [false; 3];
    for (ch, table) in tables.iter_mut().enumerate() {
        if b_f[ch] <= 0.0 {
            continue;
        }
        active[ch] = true;
        let mix = |d: f32| mix_at(b_f[ch], theta_px, &sigmas, d);
        table.ensure(
            (b_f[ch].to_bits(), theta_px.to_bits()),
            farthest.map_or(0, |f| f + 1),
            &sigmas,
        );
        let far_mix = far.map(mix);
        let lowest = farthest.map(|_| table.mixes[nearest]).or(far_mix);
        let highest = far_mix.or(farthest.map(|f| table.mixes[f]));
        if let (Some(lo), Some(hi)) = (lowest, highest) {
            for lower in lo.lower as usize..=hi.lower as usize {
                used[lower] = true;
                used[lower + 1] = true;
            }
        }
    }
    if open {
        used[OPEN.lower as usize] = true;
        used[OPEN.lower as usize + 1] = true;
    }
    let mut mixes = std::mem::take(&mut scratch.mixes);
    mixes.clear();
    if let Some(f) = farthest {
        mixes.extend((nearest..=f).map(|mm| {
            let each = std::array::from_fn(|ch| match active[ch] {
                true => tables[ch].mixes[mm],
                // Never read.
                false => OPEN,
            });
            Mixes::of(each, active)
        }));
    }
    let far_mix = |d: f32| {
        let each = std::array::from_fn(|ch| mix_at(b_f[ch], theta_px, &sigmas, d));
        Mixes::of(each, active)
    };
    blur_rgb(
        scratch,
        image,
        (active, wide),
        &used,
        (&mixes, nearest),
        far_mix,
    );
    scratch.tables = tables;
    scratch.mixes = mixes;
}

/// The ranges of a frame's pixels.
#[derive(Debug, PartialEq)]
struct Ranges {
    /// The nearest and the farthest pixel's millimetre in the tables (a
    /// pixel's range rounded as [`pixel_mm`] rounds it), if any pixel has
    /// a range below [`MIX_TABLE_MM`].
    table: Option<(usize, usize)>,
    /// Whether some pixel is open water (its range not finite).
    open: bool,
    /// The farthest finite range at or beyond [`MIX_TABLE_MM`], mm.
    beyond: Option<f32>,
}

/// A pixel's millimetre in the tables, `(d.max(0) + 0.5) as usize` for a
/// range below [`MIX_TABLE_MM`] (other ranges give some number): the
/// clamps first, so that the conversion needs no fix-ups and vectorises.
#[inline(always)]
fn pixel_mm(d: f32) -> usize {
    let v = if d > 0.0 { d } else { 0.0 } + 0.5;
    let v = if v < MIX_TABLE_MM as f32 {
        v
    } else {
        MIX_TABLE_MM as f32
    };
    // SAFETY: `v` lies in [0.5, MIX_TABLE_MM] (NaN fails `d > 0`), which
    // `i32` holds.
    unsafe { v.to_int_unchecked::<i32>() as usize }
}

impl Ranges {
    /// The ranges of `distance` (mm per pixel): branch-free minima and
    /// maxima in eight lanes, which the compiler vectorises. [`pixel_mm`]
    /// does not decrease with the range, so the nearest millimetre is the
    /// nearest range's.
    fn of(distance: &[f32]) -> Ranges {
        const LANES: usize = 8;
        let limit = MIX_TABLE_MM as f32;
        let mut lo = [f32::INFINITY; LANES];
        let mut hi = [f32::NEG_INFINITY; LANES];
        let mut beyond = [f32::NEG_INFINITY; LANES];
        let mut open = [0u32; LANES];
        let mut chunks = distance.chunks_exact(LANES);
        let mut step = |chunk: &[f32]| {
            for (k, &d) in chunk.iter().enumerate() {
                // NaN fails every comparison: open water, as `is_finite`
                // says.
                let finite = d.abs() < f32::INFINITY;
                let in_table = finite && d < limit;
                let t = if in_table { d } else { f32::INFINITY };
                lo[k] = if t < lo[k] { t } else { lo[k] };
                let t = if in_table { d } else { f32::NEG_INFINITY };
                hi[k] = if t > hi[k] { t } else { hi[k] };
                let t = if finite && d >= limit {
                    d
                } else {
                    f32::NEG_INFINITY
                };
                beyond[k] = if t > beyond[k] { t } else { beyond[k] };
                open[k] |= u32::from(!finite);
            }
        };
        for chunk in &mut chunks {
            step(chunk);
        }
        step(chunks.remainder());
        let lo = lo.iter().fold(f32::INFINITY, |m, &v| m.min(v));
        let hi = hi.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        let beyond = beyond.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        Ranges {
            table: (lo <= hi).then(|| (pixel_mm(lo), pixel_mm(hi))),
            open: open.iter().any(|&o| o != 0),
            beyond: (beyond >= limit).then_some(beyond),
        }
    }
}

/// Blurs the `active` channels of `image` in place, all three in one
/// pass (two pixels at a time in AVX registers if `wide`): makes the `used` levels (index 0: some pixel reads the sharp
/// image as its lower level) and blends each pixel's two by its mixes
/// (`mixes.0` by its millimetre from `mixes.1`, `far_mix(range)` for a
/// pixel beyond the tables). A channel's numbers are those it would get
/// blurred alone: its lane of each plane sees the same operations.
fn blur_rgb(
    scratch: &mut Scratch,
    image: &mut RadianceImage,
    (active, wide): ([bool; 3], bool),
    used: &[bool; LEVELS.len() + 1],
    (mixes, nearest): (&[Mixes], usize),
    far_mix: impl Fn(f32) -> Mixes,
) {
    let (w, h) = (image.width as usize, image.height as usize);
    let Scratch {
        source,
        decimated,
        layers,
        lines,
        box_tmp,
        box_sums,
        reads,
        pairs,
        slots,
        ..
    } = scratch;
    let made = |l: usize| l > 0 && used[l];
    // The sharp image as a plane only for a full-resolution level's box
    // passes; the first decimation reads the image itself.
    if (1..used.len()).any(|l| made(l) && octave(l) == 0) {
        source.clear();
        source.extend(Px::rgb_plane(&image.radiance));
    }
    // The decimations down to the coarsest level used, each from the finer.
    let deepest = (1..used.len())
        .filter(|&l| made(l))
        .map(octave)
        .max()
        .unwrap_or(0);
    let (mut pw, mut ph) = (w, h);
    for o in 1..=deepest {
        let (finer, coarser) = decimated.split_at_mut(o);
        match o {
            1 => halve(&image.radiance, Px::rgb_at, pw, ph, &mut coarser[0]),
            _ => halve(&finer[o - 1], |row, x| row[x], pw, ph, &mut coarser[0]),
        }
        (pw, ph) = (pw.div_ceil(2), ph.div_ceil(2));
    }
    for level in (1..used.len()).filter(|&l| made(l)) {
        let (d, r) = LEVELS[level - 1];
        let plane = match octave(level) {
            0 => &source[..],
            o => &decimated[o][..],
        };
        box3(
            plane,
            w.div_ceil(d),
            h.div_ceil(d),
            r,
            &mut layers[level],
            box_tmp,
            box_sums,
            wide,
        );
    }
    for line in lines.iter_mut() {
        // Levels not made this frame are never read; those made are
        // written before they are.
        line.resize(w + 1, Px::default());
    }
    let columns: [&[Column]; LEVELS.len() + 1] = std::array::from_fn(|l| &reads[OCTAVES[l]].0[..]);
    let pairs: [&[PairColumn]; LEVELS.len() + 1] = std::array::from_fn(|l| &pairs[OCTAVES[l]][..]);
    // The slots: the frame's mixes by millimetre, then open water's.
    let open_slot = mixes.len() as u32;
    let open = Mixes::of([OPEN; 3], active);
    let mixes_of = |slot: u32| match slot {
        s if s == open_slot => Some(&open),
        s => mixes.get(s as usize),
    };
    let all = active == [true; 3];
    slots.resize(w, 0);
    // Row by row: each level's two rows around the full-resolution row are
    // blended once (a full-resolution level's "two rows" are its row, at
    // weight 0), so that a pixel's read of a level is two loads and a blend
    // along the row, the same for every level: no branch per pixel.
    for y in 0..h {
        for level in (1..used.len()).filter(|&l| made(l)) {
            let plane = &layers[level];
            let lw = w.div_ceil(LEVELS[level - 1].0);
            let (y0, y1, fy) = reads[octave(level)].1[y];
            let (r0, r1) = (
                &plane[y0 as usize * lw..][..lw],
                &plane[y1 as usize * lw..][..lw],
            );
            let line = &mut lines[level];
            lanes::lerp(&mut line[..lw], (r0, r1), fy, wide);
            line[lw] = line[lw - 1];
        }
        let row = y * w..(y + 1) * w;
        let (out, distance) = (&mut image.radiance[row.clone()], &image.distance_mm[row]);
        if used[0] {
            // Level 0 is the sharp row itself, copied: the blend writes
            // the row in place.
            let line = &mut lines[0];
            for (o, &p) in line.iter_mut().zip(out.iter()) {
                *o = Px::rgb(p);
            }
            line[w] = line[w - 1];
        }
        let lines: [&[Px]; LEVELS.len() + 1] = std::array::from_fn(|l| &lines[l][..]);
        // Each pixel's slot, branch-free.
        for (slot, &d) in slots.iter_mut().zip(distance) {
            let finite = d.abs() < f32::INFINITY;
            let mm = (pixel_mm(d) as u32).wrapping_sub(nearest as u32);
            *slot = match (finite, d < MIX_TABLE_MM as f32) {
                (true, true) => mm,
                (true, false) => BEYOND,
                (false, _) => open_slot,
            };
        }
        // A level's value at `x`: the bilinear read along the row.
        let read = |level: usize, x: usize| {
            let (x0, fx) = columns[level][x];
            let (a, b) = (lines[level][x0 as usize], lines[level][x0 as usize + 1]);
            a + fx * (b - a)
        };
        // In runs of pixels whose channels lie between the same two levels
        // (the range changes slowly along a row, and the channels' widths
        // differ little), so that the levels' lines and reads are chosen
        // once per run, not per pixel, and the three channels share them.
        let mut x = 0;
        while x < w {
            let far;
            let first = match mixes_of(slots[x]) {
                Some(m) => m,
                None => {
                    far = far_mix(distance[x]);
                    &far
                }
            };
            if first.lower == SPLIT || slots[x] == BEYOND {
                // Channels between different levels, or a pixel beyond
                // the tables: each channel its own reads.
                let sharp = out[x];
                let (share, keep, frac, rest) = (
                    first.share.lanes(),
                    first.keep().lanes(),
                    first.frac.lanes(),
                    first.rest().lanes(),
                );
                for ch in (0..3).filter(|&ch| active[ch]) {
                    let lower = first.lowers[ch] as usize;
                    let lo = read(lower, x).lanes()[ch];
                    let hi = read(lower + 1, x).lanes()[ch];
                    let blurred = rest[ch] * lo + frac[ch] * hi;
                    out[x][ch] = keep[ch] * sharp[ch] + share[ch] * blurred;
                }
                x += 1;
                continue;
            }
            let lower = first.lower as usize;
            let run = Run {
                lo: (lines[lower], columns[lower], pairs[lower]),
                hi: (lines[lower + 1], columns[lower + 1], pairs[lower + 1]),
                lower: first.lower,
                mixes,
                open: &open,
                open_slot,
                wide,
            };
            x += match all {
                true => run.blend::<true>(&slots[x..], &mut out[x..], x, active),
                false => run.blend::<false>(&slots[x..], &mut out[x..], x, active),
            };
        }
    }
}

/// A run of pixels of a row that read the same two levels.
struct Run<'a> {
    /// The lower level's line, column reads and pair reads.
    lo: (&'a [Px], &'a [Column], &'a [PairColumn]),
    /// The upper level's.
    hi: (&'a [Px], &'a [Column], &'a [PairColumn]),
    /// The lower level's index: the run ends at a pixel whose mixes have
    /// another ([`SPLIT`] included).
    lower: u8,
    /// The frame's mixes by slot, and open water's at `open_slot`.
    mixes: &'a [Mixes],
    open: &'a Mixes,
    open_slot: u32,
    /// Whether the processor has AVX, for [`wide::blend_pairs`].
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    wide: bool,
}

impl Run<'_> {
    /// The mixes of the pixel in `slot` if it lies in the run.
    #[inline(always)]
    fn member(&self, slot: u32) -> Option<&Mixes> {
        let m = match slot == self.open_slot {
            true => self.open,
            false => self.mixes.get(slot as usize)?,
        };
        (m.lower == self.lower).then_some(m)
    }

    /// Blends the pixels `out` (from column `x0` of the row, their `slots`
    /// in the frame's mixes) up to the run's end: the `active` channels, or
    /// all three (`ALL`) in one store, two at a time where the processor
    /// has AVX. Returns the number blended.
    #[inline(always)]
    fn blend<const ALL: bool>(
        &self,
        slots: &[u32],
        out: &mut [[f32; 3]],
        x0: usize,
        active: [bool; 3],
    ) -> usize {
        let (lo_line, lo_cols) = (self.lo.0, &self.lo.1[x0..]);
        let (hi_line, hi_cols) = (self.hi.0, &self.hi.1[x0..]);
        #[allow(unused_mut)] // written on x86-64 only
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if ALL && self.wide {
            // SAFETY: `wide` says the processor has AVX; a column read's
            // first sample is at most the last of its line, which repeats
            // it once more.
            let pairs = (&self.lo.2[x0..], &self.hi.2[x0..]);
            done = unsafe { wide::blend_pairs(self, slots, out, pairs) };
        }
        let mut more = 0;
        for (((o, &slot), &(l0, lfx)), &(h0, hfx)) in out[done..]
            .iter_mut()
            .zip(&slots[done..])
            .zip(&lo_cols[done..])
            .zip(&hi_cols[done..])
        {
            let Some(m) = self.member(slot) else { break };
            let (a, b) = (lo_line[l0 as usize], lo_line[l0 as usize + 1]);
            let lo = a + lfx * (b - a);
            let (a, b) = (hi_line[h0 as usize], hi_line[h0 as usize + 1]);
            let hi = a + hfx * (b - a);
            let blurred = m.rest() * lo + m.frac * hi;
            let value = (m.keep() * Px::rgb(*o) + m.share * blurred).lanes();
            if ALL {
                *o = [value[0], value[1], value[2]];
            } else {
                for ch in (0..3).filter(|&ch| active[ch]) {
                    o[ch] = value[ch];
                }
            }
            more += 1;
        }
        done + more
    }
}

/// A bilinear read along one axis: the two decimated samples and the
/// second's weight.
type Read = (u32, u32, f32);

/// A bilinear read along a row: the first sample (the second is the next
/// one of a line, which repeats its last) and the second's weight in every
/// lane.
type Column = (u32, Px);

/// Two neighbouring pixels' [`Column`]s for [`wide::blend_pairs`]: their
/// weights side by side (one 32-byte load) and their first samples.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct PairColumn {
    fx: [Px; 2],
    at: [u32; 2],
}

/// Each pixel's and its right neighbour's [`Column`]s (the last pixel's
/// twice).
fn pair_columns(columns: &[Column]) -> Vec<PairColumn> {
    (0..columns.len())
        .map(|x| {
            let (a, b) = (columns[x], columns[(x + 1).min(columns.len() - 1)]);
            PairColumn {
                fx: [a.1, b.1],
                at: [a.0, b.0],
            }
        })
        .collect()
}

/// A pixel's slot in [`blur_rgb`]'s row: beyond the tables.
const BEYOND: u32 = u32::MAX;

/// For each of `n` full-resolution positions, the two samples of the axis
/// decimated by `d` around it and the second's weight: block `j` covers
/// positions `d j .. d j + d`, so its centre is at `d j + (d − 1)/2`.
fn axis_reads(n: usize, d: usize) -> Vec<Read> {
    let last = n.div_ceil(d) - 1;
    (0..n)
        .map(|x| {
            let at = ((x as f32 - (d as f32 - 1.0) / 2.0) / d as f32).clamp(0.0, last as f32);
            let j = (at as usize).min(last);
            ((j as u32), (j + 1).min(last) as u32, at - j as f32)
        })
        .collect()
}

/// The plane (`w`×`h` pixels `P`, read as [`Px`] by `px(row, x)`)
/// decimated by two: the mean of each 2×2 block (of the pixels there are,
/// at an odd edge).
#[inline(always)]
fn halve<P>(plane: &[P], px: impl Fn(&[P], usize) -> Px, w: usize, h: usize, out: &mut Vec<Px>) {
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    // Every output is written: no need to clear.
    out.resize(hw * hh, Px::default());
    for (y, o) in out.chunks_exact_mut(hw).enumerate() {
        let (a, b) = (2 * y, (2 * y + 1).min(h - 1));
        let (ra, rb) = (&plane[a * w..][..w], &plane[b * w..][..w]);
        let mean = |l: usize, r: usize| 0.25 * (px(ra, l) + px(ra, r) + px(rb, l) + px(rb, r));
        for (x, o) in o[..w / 2].iter_mut().enumerate() {
            *o = mean(2 * x, 2 * x + 1);
        }
        if w % 2 == 1 {
            o[hw - 1] = mean(w - 1, w - 1);
        }
    }
}

/// Three passes of a box of radius `r` along rows and along columns, edges
/// repeated, into `a` (`b` and `sums` are its scratch). Rows are filtered
/// four at a time (their running sums are independent, so the processor
/// overlaps them); columns by running sums per column, in strips of sixteen
/// held in AVX registers where the processor has them, the rest a row at a
/// time, which reads memory in order.
/// The running sums are `f32`: over a few hundred pixels their drift is a
/// relative 10⁻⁵, far below a digital number.
#[allow(clippy::too_many_arguments)] // the plane, its size, the radius, three buffers, AVX
fn box3(
    plane: &[Px],
    w: usize,
    h: usize,
    r: usize,
    a: &mut Vec<Px>,
    b: &mut Vec<Px>,
    sums: &mut Vec<Px>,
    wide: bool,
) {
    // Every pass writes all of `b` and `a`: no need to clear them.
    a.resize(w * h, Px::default());
    b.resize(w * h, Px::default());
    sums.resize(w, Px::default());
    let norm = 1.0 / (2 * r + 1) as f32;
    let row = |y: isize| y.clamp(0, h as isize - 1) as usize * w;
    let ri = r as isize;
    for pass in 0..3 {
        // The first pass reads the plane itself, the others its output.
        let input = match pass {
            0 => &plane[..w * h],
            _ => &a[..],
        };
        let mut quads_in = input.chunks_exact(4 * w);
        let mut quads_out = b.chunks_exact_mut(4 * w);
        for (input, out) in (&mut quads_in).zip(&mut quads_out) {
            let [i0, i1, i2, i3] = std::array::from_fn(|k| &input[k * w..(k + 1) * w]);
            let (o0, rest) = out.split_at_mut(w);
            let (o1, rest) = rest.split_at_mut(w);
            let (o2, o3) = rest.split_at_mut(w);
            box_lines([i0, i1, i2, i3], [o0, o1, o2, o3], r);
        }
        for (input, out) in quads_in
            .remainder()
            .chunks_exact(w)
            .zip(quads_out.into_remainder().chunks_exact_mut(w))
        {
            box_lines([input], [out], r);
        }
        // Down the columns: strips of them with their sums in registers
        // where the processor has AVX, the rest a row at a time.
        #[allow(unused_mut)] // written on x86-64 only
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if wide {
            // SAFETY: `wide` says the processor has AVX; `a` and `b` hold
            // w × h pixels.
            done = unsafe { wide::box_columns(a, b, (w, h), r, norm) };
        }
        if done < w {
            let sums = &mut sums[done..];
            sums.iter_mut().for_each(|s| *s = Px::default());
            for y in -ri..=ri {
                let start = row(y);
                for (s, v) in sums.iter_mut().zip(&b[start + done..start + w]) {
                    *s = *s + *v;
                }
            }
            for y in 0..h as isize {
                let (add, sub) = (row(y + ri + 1), row(y - ri));
                let (add, sub) = (&b[add + done..add + w], &b[sub + done..sub + w]);
                let out = &mut a[y as usize * w + done..(y as usize + 1) * w];
                for (((o, s), p), m) in out.iter_mut().zip(sums.iter_mut()).zip(add).zip(sub) {
                    *o = norm * *s;
                    *s = *s + (*p - *m);
                }
            }
        }
    }
}

/// The mean of each of `K` lines of `inputs` over a window of radius `r` at
/// each index, by running sums (the window's ends clamped to the line),
/// into `outs`; the lines are interleaved so that their sums overlap.
#[allow(clippy::needless_range_loop)] // `x` indexes K inputs and K outputs at once
fn box_lines<const K: usize>(inputs: [&[Px]; K], outs: [&mut [Px]; K], r: usize) {
    let n = inputs[0].len();
    let at = |k: usize, i: isize| inputs[k][i.clamp(0, n as isize - 1) as usize];
    let ri = r as isize;
    let mut sums: [Px; K] = std::array::from_fn(|k| Px::sum((-ri..=ri).map(|i| at(k, i))));
    let norm = 1.0 / (2 * r + 1) as f32;
    // Between `start` and `end` the window's ends, x − r and x + r + 1,
    // both lie on the line: the same samples without the clamp.
    let start = r.min(n);
    let end = n.saturating_sub(r + 1).max(start);
    let clamped = |x: usize, sums: &mut [Px; K], outs: &mut [&mut [Px]; K]| {
        let xi = x as isize;
        for k in 0..K {
            outs[k][x] = norm * sums[k];
            sums[k] = sums[k] + (at(k, xi + ri + 1) - at(k, xi - ri));
        }
    };
    let mut outs = outs;
    for x in 0..start {
        clamped(x, &mut sums, &mut outs);
    }
    for x in start..end {
        for k in 0..K {
            outs[k][x] = norm * sums[k];
            sums[k] = sums[k] + (inputs[k][x + r + 1] - inputs[k][x - r]);
        }
    }
    for x in end..n {
        clamped(x, &mut sums, &mut outs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(u32, u32) -> ([f32; 3], f32)) -> RadianceImage {
        let (mut radiance, mut distance_mm) = (Vec::new(), Vec::new());
        for y in 0..h {
            for x in 0..w {
                let (r, d) = f(x, y);
                radiance.push(r);
                distance_mm.push(d);
            }
        }
        RadianceImage {
            width: w,
            height: h,
            radiance,
            distance_mm,
        }
    }

    #[test]
    fn a_uniform_image_stays_uniform_and_a_point_keeps_its_light() {
        let mut flat = image(40, 30, |_, _| ([0.3, 0.2, 0.1], 700.0));
        forward_scatter(&mut flat, [5.0; 3], 20.0);
        for r in &flat.radiance {
            for (v, e) in r.iter().zip([0.3, 0.2, 0.1]) {
                assert!((v - e).abs() < 1e-5, "{r:?}");
            }
        }
        let mut point = image(101, 101, |x, y| {
            let v = if (x, y) == (50, 50) { 1.0 } else { 0.0 };
            ([v; 3], 500.0)
        });
        forward_scatter(&mut point, [2.0, 0.5, 0.0], 4.0);
        let total: f32 = point.radiance.iter().map(|r| r[0]).sum();
        assert!((total - 1.0).abs() < 1e-4, "{total}");
        // The sharp share is e^{−b_f z}; a channel that does not scatter stays a point.
        let centre = point.radiance[50 * 101 + 50];
        assert!(centre[0] > (-1.0f32).exp() && centre[0] < (-1.0f32).exp() + 0.1);
        assert_eq!(centre[2], 1.0);
        assert_eq!(point.radiance[50 * 101 + 52][2], 0.0);
    }

    #[test]
    fn the_blur_widens_with_range() {
        // An edge between bright (left) and dark (right) at one range.
        let spread = |range_mm: f32| {
            let mut edge = image(200, 3, |x, _| {
                ([if x < 100 { 1.0 } else { 0.0 }; 3], range_mm)
            });
            forward_scatter(&mut edge, [4.0; 3], 15.0);
            // How far right of the edge 1 % of the light still reaches.
            (100..200)
                .take_while(|&x| edge.radiance[200 + x][0] > 0.01)
                .count()
        };
        let (near, far) = (spread(300.0), spread(900.0));
        assert!(near > 3 && far > near + 5, "near {near}, far {far}");
    }

    #[test]
    fn every_width_blurs_by_its_sigma_decimated_or_not() {
        let (n, c) = (301u32, 150u32);
        let theta = 3.0;
        for target in [2.0f32, 5.0, 9.0, 14.0, 22.0, 36.0] {
            // The range at which one medium of b_f = 1 /m blurs by `target`.
            let range = (3.0 * (target / theta).powi(2) - 1.0) * 1000.0;
            let mut point = image(n, n, |x, y| {
                let v = if (x, y) == (c, c) { 1.0 } else { 0.0 };
                ([v; 3], range)
            });
            forward_scatter(&mut point, [1.0; 3], theta);
            let share = 1.0 - (-range / 1000.0).exp();
            let (mut total, mut variance) = (0.0f64, 0.0f64);
            for (i, r) in point.radiance.iter().enumerate() {
                let dx = (i as u32 % n) as f64 - c as f64;
                total += r[0] as f64;
                variance += r[0] as f64 * dx * dx;
            }
            let sigma = (variance / share as f64).sqrt() as f32;
            assert!((total - 1.0).abs() < 0.01, "σ {target}: light {total}");
            assert!(
                (sigma - target).abs() < 0.06 * target,
                "σ {target}: blurred by {sigma}"
            );
        }
    }

    #[test]
    fn the_ranges_are_those_of_each_pixel() {
        let limit = MIX_TABLE_MM as f32;
        let cases: [&[f32]; 5] = [
            &[],
            &[f32::INFINITY, f32::NAN],
            &[
                700.4,
                -3.0,
                f32::NAN,
                70_000.0,
                limit,
                limit - 0.1,
                2.0,
                f32::NEG_INFINITY,
                9e9,
                1234.5,
            ],
            &[limit * 2.0; 9],
            &[350.6; 17],
        ];
        for distance in cases {
            let finite: Vec<f32> = distance.iter().copied().filter(|d| d.is_finite()).collect();
            let table: Vec<usize> = finite
                .iter()
                .filter(|&&d| d < limit)
                .map(|&d| (d.max(0.0) + 0.5) as usize)
                .collect();
            let beyond = finite
                .iter()
                .copied()
                .filter(|&d| d >= limit)
                .reduce(f32::max);
            assert_eq!(
                Ranges::of(distance),
                Ranges {
                    table: table
                        .iter()
                        .min()
                        .map(|&n| (n, *table.iter().max().unwrap())),
                    open: finite.len() < distance.len(),
                    beyond,
                },
                "{distance:?}"
            );
        }
    }

    #[test]
    fn two_pixels_at_a_time_give_the_same_image() {
        if !seadock_core::cpu::has_avx() {
            return;
        }
        // Ranges from 0.2 to 70 m, open water and odd widths; each channel
        // blurring or not.
        for (w, h) in [(97, 41), (64, 30), (3, 5)] {
            let scene = image(w, h, |x, y| {
                let v = ((x * 7 + y * 13) % 17) as f32 / 17.0;
                // Runs of nine pixels, so that pairs of pixels blend
                // together.
                let d = match (x / 9 + y) % 7 {
                    0 => f32::INFINITY,
                    1 => 70_000.0,
                    k => 200.0 + 400.0 * k as f32 + 3.0 * x as f32,
                };
                ([v, 1.0 - v, 0.5 * v], d)
            });
            for b_f in [[9.7, 10.0, 10.4], [5.0, 0.0, 5.0], [0.4; 3]] {
                for theta_px in [0.8, 5.2, 21.0] {
                    let mut blurred = [false, true].map(|wide| {
                        let mut one = scene.clone();
                        forward_scatter_with(
                            &mut Scratch::default(),
                            &mut one,
                            (b_f, theta_px),
                            wide,
                        );
                        one.radiance
                    });
                    let bits = |r: &mut Vec<[f32; 3]>| {
                        std::mem::take(r)
                            .into_iter()
                            .flatten()
                            .map(f32::to_bits)
                            .collect::<Vec<_>>()
                    };
                    let (narrow, wide) = (bits(&mut blurred[0]), bits(&mut blurred[1]));
                    assert!(narrow == wide, "{w}×{h}, b_f {b_f:?}, θ {theta_px} px");
                }
            }
        }
    }

    #[test]
    fn three_boxes_blur_like_their_gaussian() {
        let n = 301;
        let mut spike = vec![Px::default(); n];
        spike[150] = Px::splat(1.0);
        let mut out = vec![Px::default(); n];
        let mut line = spike.clone();
        for _ in 0..3 {
            box_lines([&line], [&mut out], 8);
            line.copy_from_slice(&out);
        }
        assert!(
            line.iter()
                .all(|p| p.lanes().iter().all(|&v| v == p.lanes()[0]))
        );
        let variance: f32 = line
            .iter()
            .enumerate()
            .map(|(i, v)| v.lanes()[0] * (i as f32 - 150.0).powi(2))
            .sum();
        assert!((variance.sqrt() - level_sigma((1, 8))).abs() < 1e-3);
    }
}
