//! Fixed-point bilinear sampling of an RGBA still along a per-pixel backward map.
//!
//! Map coordinates are `i32` with 8 fractional bits (1/256 px, pixel centres at integer
//! multiples of 256). The four neighbours are read as `u32` and spread into 16-bit lanes
//! of a `u64` (R, B, G, A), so the weighted sum of the four costs four multiplies for all
//! channels (each lane stays below 2¹⁶: weights sum to 256). The four weights have 8
//! bits and sum to 256 exactly, the sum is rounded to nearest: the result is within 1.5
//! grey levels of exact f64 bilinear interpolation, and flat areas and integer positions
//! are exact.

use serde::{Deserialize, Serialize};

/// What an output pixel gets when its source position lies outside the still.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Outside {
    /// The nearest edge pixel of the still (clamp to edge), colour and alpha.
    #[default]
    Clamp,
    /// Fully transparent black `(0, 0, 0, 0)` when the source position is outside the
    /// still's area `[-0.5, w - 0.5] × [-0.5, h - 0.5]`; clamped inside that area.
    Transparent,
}

const MASK: u64 = 0x00ff_00ff_00ff_00ff;
const HALF: u64 = 0x0080_0080_0080_0080;

#[inline(always)]
fn spread(p: u32) -> u64 {
    let p = p as u64;
    (p | (p << 24)) & MASK
}

#[inline(always)]
fn pack(q: u64) -> u32 {
    (q | (q >> 24)) as u32
}

/// A still prepared for sampling: its bytes and size.
#[derive(Clone, Copy)]
pub(crate) struct Src<'a> {
    data: &'a [u8],
    w: usize,
    h: usize,
}

impl<'a> Src<'a> {
    /// `None` unless `w, h ≥ 1`, `data` holds `w · h` RGBA pixels, and the fixed-point
    /// coordinates of the still fit an `i32`.
    pub fn new(data: &'a [u8], w: u32, h: u32) -> Option<Self> {
        let (w, h) = (w as usize, h as usize);
        let ok = w >= 1
            && h >= 1
            && w < (1 << 22)
            && h < (1 << 22)
            && w.checked_mul(h)
                .and_then(|n| n.checked_mul(4))
                .is_some_and(|n| data.len() >= n);
        ok.then_some(Src { data, w, h })
    }

    /// Bilinear sample at fixed-point `(u, v)`, clamped to the still.
    #[inline(always)]
    pub(crate) fn sample_clamped(&self, u: i32, v: i32) -> u32 {
        let umax = ((self.w - 1) << 8) as i32;
        let vmax = ((self.h - 1) << 8) as i32;
        let u = u.clamp(0, umax);
        let v = v.clamp(0, vmax);
        let x0 = (u >> 8) as usize;
        let y0 = (v >> 8) as usize;
        let fx = (u & 255) as u64;
        let fy = (v & 255) as u64;
        let stride = self.w * 4;
        // At the last column/row the weight of the next one is 0: read the same pixel.
        let dx = ((x0 + 1 < self.w) as usize) * 4;
        let dy = ((y0 + 1 < self.h) as usize) * stride;
        let i = y0 * stride + x0 * 4;
        // SAFETY: `x0 ≤ w − 1` and `y0 ≤ h − 1` (clamped above), `dx` is 0 on the last
        // column and `dy` 0 on the last row, so `i + dy + dx + 4 ≤ w · h · 4 ≤
        // data.len()` (checked in `Src::new`). Unaligned reads of 4 bytes.
        let (p00, p01, p10, p11) = unsafe {
            let p = self.data.as_ptr();
            (
                (p.add(i) as *const u32).read_unaligned(),
                (p.add(i + dx) as *const u32).read_unaligned(),
                (p.add(i + dy) as *const u32).read_unaligned(),
                (p.add(i + dy + dx) as *const u32).read_unaligned(),
            )
        };
        // Bilinear weights in 1/256, summing to 256 exactly (so flat areas stay exact).
        let w11 = (fx * fy + 128) >> 8;
        let (w01, w10) = (fx - w11, fy - w11);
        let w00 = 256 + w11 - fx - fy;
        let sum = spread(u32::from_le(p00)) * w00
            + spread(u32::from_le(p01)) * w01
            + spread(u32::from_le(p10)) * w10
            + spread(u32::from_le(p11)) * w11;
        u32::to_le(pack(((sum + HALF) >> 8) & MASK))
    }

    /// Samples one output row: `out` holds `row_u.len()` RGBA pixels. With `simd` (the
    /// CPU has AVX2, see `grid::simd_available`) eight pixels at a time with gathers;
    /// the results are bit-identical to the scalar path.
    pub fn sample_row(
        &self,
        row_u: &[i32],
        row_v: &[i32],
        out: &mut [u8],
        outside: Outside,
        simd: bool,
    ) {
        let n = row_u.len().min(row_v.len()).min(out.len() / 4);
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if simd && self.w.saturating_mul(self.h) < (1 << 31) {
            // SAFETY: AVX2 is available (`simd`), and the still has fewer than 2³¹ pixels.
            done =
                unsafe { self.sample_avx2(&row_u[..n], &row_v[..n], &mut out[..n * 4], outside) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = simd;
        let (row_u, row_v, out) = (&row_u[done..n], &row_v[done..n], &mut out[done * 4..n * 4]);
        match outside {
            Outside::Clamp => {
                for ((o, &u), &v) in out.chunks_exact_mut(4).zip(row_u).zip(row_v) {
                    o.copy_from_slice(&self.sample_clamped(u, v).to_ne_bytes());
                }
            }
            Outside::Transparent => {
                let (lo, umax, vmax) = (
                    -128,
                    ((self.w as i32) << 8) - 128,
                    ((self.h as i32) << 8) - 128,
                );
                for ((o, &u), &v) in out.chunks_exact_mut(4).zip(row_u).zip(row_v) {
                    let inside = u >= lo && u <= umax && v >= lo && v <= vmax;
                    let p = if inside { self.sample_clamped(u, v) } else { 0 };
                    o.copy_from_slice(&p.to_ne_bytes());
                }
            }
        }
    }

    /// AVX2 version of the sampler for the first multiple of 8 pixels; returns how many
    /// it did. Same arithmetic as `sample_clamped` (16-bit lanes: R, B and G, A).
    ///
    /// # Safety
    /// The CPU supports AVX2; `w · h < 2³¹`; the three slices have `n`, `n`, `4 n`
    /// elements.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sample_avx2(
        &self,
        row_u: &[i32],
        row_v: &[i32],
        out: &mut [u8],
        outside: Outside,
    ) -> usize {
        use std::arch::x86_64::*;
        let chunks = row_u.len() / 8;
        let (w, h) = (self.w as i32, self.h as i32);
        let zero = _mm256_setzero_si256();
        let umax = _mm256_set1_epi32((w - 1) << 8);
        let vmax = _mm256_set1_epi32((h - 1) << 8);
        let wm1 = _mm256_set1_epi32(w - 1);
        let hm1 = _mm256_set1_epi32(h - 1);
        let wv = _mm256_set1_epi32(w);
        let one = _mm256_set1_epi32(1);
        let c255 = _mm256_set1_epi32(255);
        let c128 = _mm256_set1_epi32(128);
        let c256 = _mm256_set1_epi32(256);
        let lo_mask = _mm256_set1_epi32(0x00ff_00ff);
        let hi_mask = _mm256_set1_epi32(0xff00_ff00u32 as i32);
        let half = _mm256_set1_epi16(0x80);
        // Transparent: inside iff −128 ≤ u ≤ 256 w − 128 (and v likewise).
        let t_lo = _mm256_set1_epi32(-129);
        let t_hu = _mm256_set1_epi32((w << 8) - 127);
        let t_hv = _mm256_set1_epi32((h << 8) - 127);
        let transparent = outside == Outside::Transparent;
        let base = self.data.as_ptr() as *const i32;
        for c in 0..chunks {
            let i = c * 8;
            let u = _mm256_loadu_si256(row_u.as_ptr().add(i) as *const __m256i);
            let v = _mm256_loadu_si256(row_v.as_ptr().add(i) as *const __m256i);
            let inside = if transparent {
                _mm256_and_si256(
                    _mm256_and_si256(_mm256_cmpgt_epi32(u, t_lo), _mm256_cmpgt_epi32(t_hu, u)),
                    _mm256_and_si256(_mm256_cmpgt_epi32(v, t_lo), _mm256_cmpgt_epi32(t_hv, v)),
                )
            } else {
                _mm256_set1_epi32(-1)
            };
            let u = _mm256_min_epi32(_mm256_max_epi32(u, zero), umax);
            let v = _mm256_min_epi32(_mm256_max_epi32(v, zero), vmax);
            let x0 = _mm256_srli_epi32::<8>(u);
            let y0 = _mm256_srli_epi32::<8>(v);
            let fx = _mm256_and_si256(u, c255);
            let fy = _mm256_and_si256(v, c255);
            let dx = _mm256_and_si256(_mm256_cmpgt_epi32(wm1, x0), one);
            let dy = _mm256_and_si256(_mm256_cmpgt_epi32(hm1, y0), wv);
            let i00 = _mm256_add_epi32(_mm256_mullo_epi32(y0, wv), x0);
            let i01 = _mm256_add_epi32(i00, dx);
            let i10 = _mm256_add_epi32(i00, dy);
            let i11 = _mm256_add_epi32(i10, dx);
            // SAFETY: 0 ≤ x0 ≤ w − 1, 0 ≤ y0 ≤ h − 1 (clamped), dx = 0 on the last
            // column, dy = 0 on the last row: every index is below w · h, so every
            // 4-byte read lies inside `data` (checked in `Src::new`).
            let p00 = _mm256_i32gather_epi32::<4>(base, i00);
            let p01 = _mm256_i32gather_epi32::<4>(base, i01);
            let p10 = _mm256_i32gather_epi32::<4>(base, i10);
            let p11 = _mm256_i32gather_epi32::<4>(base, i11);
            let w11 = _mm256_srli_epi32::<8>(_mm256_add_epi32(_mm256_mullo_epi32(fx, fy), c128));
            let w01 = _mm256_sub_epi32(fx, w11);
            let w10 = _mm256_sub_epi32(fy, w11);
            let w00 = _mm256_sub_epi32(_mm256_sub_epi32(_mm256_add_epi32(c256, w11), fx), fy);
            let dup = |x: __m256i| _mm256_or_si256(x, _mm256_slli_epi32::<16>(x));
            let (w00, w01, w10, w11) = (dup(w00), dup(w01), dup(w10), dup(w11));
            let rb = |p: __m256i| _mm256_and_si256(p, lo_mask);
            let ga = |p: __m256i| _mm256_and_si256(_mm256_srli_epi32::<8>(p), lo_mask);
            let s_rb = _mm256_add_epi16(
                _mm256_add_epi16(
                    _mm256_mullo_epi16(rb(p00), w00),
                    _mm256_mullo_epi16(rb(p01), w01),
                ),
                _mm256_add_epi16(
                    _mm256_mullo_epi16(rb(p10), w10),
                    _mm256_mullo_epi16(rb(p11), w11),
                ),
            );
            let s_ga = _mm256_add_epi16(
                _mm256_add_epi16(
                    _mm256_mullo_epi16(ga(p00), w00),
                    _mm256_mullo_epi16(ga(p01), w01),
                ),
                _mm256_add_epi16(
                    _mm256_mullo_epi16(ga(p10), w10),
                    _mm256_mullo_epi16(ga(p11), w11),
                ),
            );
            let r_rb = _mm256_srli_epi16::<8>(_mm256_add_epi16(s_rb, half));
            let r_ga = _mm256_and_si256(_mm256_add_epi16(s_ga, half), hi_mask);
            let res = _mm256_and_si256(_mm256_or_si256(r_rb, r_ga), inside);
            _mm256_storeu_si256(out.as_mut_ptr().add(i * 4) as *mut __m256i, res);
        }
        chunks * 8
    }
}

/// Reference sampler: f64 bilinear interpolation at `(x, y)` (pixels of the still), with
/// the same outside policy. For tests.
#[cfg(test)]
pub(crate) fn sample_f64(still: &image::RgbaImage, x: f64, y: f64, outside: Outside) -> [f64; 4] {
    let (w, h) = (still.width() as f64, still.height() as f64);
    if outside == Outside::Transparent && !(x >= -0.5 && x <= w - 0.5 && y >= -0.5 && y <= h - 0.5)
    {
        return [0.0; 4];
    }
    let x = x.clamp(0.0, w - 1.0);
    let y = y.clamp(0.0, h - 1.0);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as u32, y0 as u32);
    let x1 = (x0 + 1).min(still.width() - 1);
    let y1 = (y0 + 1).min(still.height() - 1);
    let mut r = [0.0; 4];
    for (c, r) in r.iter_mut().enumerate() {
        let p = |xx: u32, yy: u32| still.get_pixel(xx, yy).0[c] as f64;
        let top = p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx;
        let bot = p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx;
        *r = top * (1.0 - fy) + bot * fy;
    }
    r
}
