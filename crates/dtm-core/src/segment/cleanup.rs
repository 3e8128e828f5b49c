//! Bit-packed binary masks and their morphology (square structuring elements).
//!
//! A [`BitMask`] stores one bit per pixel, 64 pixels per `u64`, rows padded to whole
//! words. Bits beyond the width are always zero. Erosion treats pixels outside the
//! frame as set (a region touching the border is not eaten from the border), dilation
//! treats them as clear — the usual convention (OpenCV's default border too), so that
//! opening and closing leave a full-frame mask full.
//!
//! Each operation is separable: a horizontal pass of word shifts, then a vertical pass
//! over whole rows; a square of side `2r + 1` costs `O(r)` word operations per word.

/// One bit per pixel, row-major, rows padded to whole `u64` words.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BitMask {
    width: u32,
    height: u32,
    words_per_row: usize,
    data: Vec<u64>,
}

impl BitMask {
    /// An all-clear mask of `width × height`.
    pub fn new(width: u32, height: u32) -> Self {
        let mut m = Self::default();
        m.resize(width, height);
        m
    }

    /// Changes the size (keeps the allocation when it is large enough) and clears it.
    pub fn resize(&mut self, width: u32, height: u32) {
        self.width = width;
        self.height = height;
        self.words_per_row = (width as usize).div_ceil(64);
        let n = self.words_per_row * height as usize;
        self.data.clear();
        self.data.resize(n, 0);
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Words per row.
    pub fn words_per_row(&self) -> usize {
        self.words_per_row
    }

    /// All words, row after row.
    pub fn words(&self) -> &[u64] {
        &self.data
    }

    /// All words, mutable. Callers must keep the bits beyond the width clear.
    pub fn words_mut(&mut self) -> &mut [u64] {
        &mut self.data
    }

    /// The words of row `y`.
    pub fn row(&self, y: u32) -> &[u64] {
        let s = y as usize * self.words_per_row;
        &self.data[s..s + self.words_per_row]
    }

    /// The words of row `y`, mutable.
    pub fn row_mut(&mut self, y: u32) -> &mut [u64] {
        let s = y as usize * self.words_per_row;
        &mut self.data[s..s + self.words_per_row]
    }

    /// Whether pixel `(x, y)` is set; pixels outside the mask are clear.
    #[inline]
    pub fn get(&self, x: i32, y: i32) -> bool {
        if x < 0 || y < 0 || x as u32 >= self.width || y as u32 >= self.height {
            return false;
        }
        let i = y as usize * self.words_per_row + (x as usize >> 6);
        (self.data[i] >> (x as u32 & 63)) & 1 != 0
    }

    /// Sets or clears pixel `(x, y)` (ignored outside the mask).
    pub fn set(&mut self, x: u32, y: u32, v: bool) {
        if x >= self.width || y >= self.height {
            return;
        }
        let i = y as usize * self.words_per_row + (x as usize >> 6);
        let b = 1u64 << (x & 63);
        if v {
            self.data[i] |= b;
        } else {
            self.data[i] &= !b;
        }
    }

    /// Clears every bit.
    pub fn clear(&mut self) {
        self.data.fill(0);
    }

    /// Number of set pixels.
    pub fn count_ones(&self) -> u64 {
        self.data.iter().map(|w| w.count_ones() as u64).sum()
    }

    /// Packs a grey mask (non-zero = set), resizing to its size.
    pub fn from_gray_into(&mut self, gray: &[u8], width: u32, height: u32) {
        self.resize(width, height);
        let w = width as usize;
        if w == 0 {
            return;
        }
        for (src, dst) in gray
            .chunks_exact(w)
            .zip(self.data.chunks_exact_mut(self.words_per_row))
        {
            pack_row(src, dst);
        }
    }

    /// Unpacks into a grey buffer of the same size: 255 where set, 0 elsewhere.
    pub fn to_gray_into(&self, gray: &mut [u8]) {
        let w = self.width as usize;
        if w == 0 {
            return;
        }
        for (dst, src) in gray
            .chunks_exact_mut(w)
            .zip(self.data.chunks_exact(self.words_per_row))
        {
            for (chunk, &word) in dst.chunks_mut(64).zip(src) {
                for (i, p) in chunk.iter_mut().enumerate() {
                    *p = (((word >> i) & 1) as u8).wrapping_neg();
                }
            }
        }
    }

    /// Mask of the valid bits of the last word of a row.
    #[inline]
    pub(crate) fn last_word_mask(&self) -> u64 {
        valid_mask(self.width)
    }
}

/// Bits of the last word of a row that lie inside a row of `width` pixels.
#[inline]
pub(crate) fn valid_mask(width: u32) -> u64 {
    match width % 64 {
        0 => !0,
        r => (1u64 << r) - 1,
    }
}

/// Packs one row of bytes (non-zero = set) into words.
#[inline]
pub(crate) fn pack_row(src: &[u8], dst: &mut [u64]) {
    for (chunk, word) in src.chunks(64).zip(dst.iter_mut()) {
        let mut w = 0u64;
        for (i, &p) in chunk.iter().enumerate() {
            w |= ((p != 0) as u64) << i;
        }
        *word = w;
    }
}

/// Horizontal radius-1 dilation of one row (outside = clear), `src` → `dst`.
#[inline]
fn hdilate1(src: &[u64], dst: &mut [u64], last_mask: u64) {
    let n = src.len();
    let mut prev = 0u64;
    for i in 0..n {
        let w = src[i];
        let next = if i + 1 < n { src[i + 1] } else { 0 };
        dst[i] = w | (w << 1) | (prev >> 63) | (w >> 1) | (next << 63);
        prev = w;
    }
    if let Some(l) = dst.last_mut() {
        *l &= last_mask;
    }
}

/// Horizontal radius-1 erosion of one row (outside = set), `src` → `dst`.
#[inline]
fn herode1(src: &[u64], dst: &mut [u64], last_mask: u64) {
    let n = src.len();
    let mut prev = !0u64;
    for i in 0..n {
        let mut w = src[i];
        if i + 1 == n {
            w |= !last_mask;
        }
        let next = if i + 1 < n {
            let mut nx = src[i + 1];
            if i + 2 == n {
                nx |= !last_mask;
            }
            nx
        } else {
            !0
        };
        dst[i] = w & ((w << 1) | (prev >> 63)) & ((w >> 1) | (next << 63));
        prev = w;
    }
    if let Some(l) = dst.last_mut() {
        *l &= last_mask;
    }
}

/// Scratch buffers for [`erode`], [`dilate`], [`open_close`].
#[derive(Clone, Debug, Default)]
pub struct MorphScratch {
    a: Vec<u64>,
    b: Vec<u64>,
}

/// Horizontal pass of radius `r`: `src` → `dst`, using `tmp`.
fn hpass(src: &BitMask, dst: &mut [u64], tmp: &mut Vec<u64>, r: u32, erode: bool) {
    let wpr = src.words_per_row;
    let lm = src.last_word_mask();
    tmp.clear();
    tmp.resize(wpr, 0);
    for (s, d) in src.data.chunks_exact(wpr).zip(dst.chunks_exact_mut(wpr)) {
        d.copy_from_slice(s);
        for _ in 0..r {
            tmp.copy_from_slice(d);
            if erode {
                herode1(tmp, d, lm);
            } else {
                hdilate1(tmp, d, lm);
            }
        }
    }
}

/// Vertical pass of radius `r`: rows of `src` → rows of `dst`.
fn vpass(src: &[u64], dst: &mut BitMask, r: u32, erode: bool) {
    let wpr = dst.words_per_row;
    let h = dst.height as usize;
    let r = r as usize;
    for y in 0..h {
        let lo = y.saturating_sub(r);
        let hi = (y + r).min(h - 1);
        let d = &mut dst.data[y * wpr..(y + 1) * wpr];
        d.copy_from_slice(&src[lo * wpr..(lo + 1) * wpr]);
        for yy in lo + 1..=hi {
            let s = &src[yy * wpr..(yy + 1) * wpr];
            if erode {
                d.iter_mut().zip(s).for_each(|(a, b)| *a &= *b);
            } else {
                d.iter_mut().zip(s).for_each(|(a, b)| *a |= *b);
            }
        }
    }
}

fn morph(m: &mut BitMask, r: u32, erode: bool, s: &mut MorphScratch) {
    if r == 0 || m.data.is_empty() {
        return;
    }
    s.a.clear();
    s.a.resize(m.data.len(), 0);
    hpass(m, &mut s.a, &mut s.b, r, erode);
    let a = std::mem::take(&mut s.a);
    vpass(&a, m, r, erode);
    s.a = a;
}

/// Erodes `m` in place by a `(2r+1)²` square (outside the frame counts as set).
pub fn erode(m: &mut BitMask, r: u32, s: &mut MorphScratch) {
    morph(m, r, true, s);
}

/// Dilates `m` in place by a `(2r+1)²` square (outside the frame counts as clear).
pub fn dilate(m: &mut BitMask, r: u32, s: &mut MorphScratch) {
    morph(m, r, false, s);
}

/// Opening by radius `open_r` (removes specks), then closing by `close_r` (fills gaps).
pub fn open_close(m: &mut BitMask, open_r: u32, close_r: u32, s: &mut MorphScratch) {
    erode(m, open_r, s);
    dilate(m, open_r, s);
    dilate(m, close_r, s);
    erode(m, close_r, s);
}

/// Plain per-pixel reference implementations, for tests.
#[cfg(test)]
pub(crate) mod reference {
    /// Erosion (`erode = true`) or dilation of a row-major boolean image by a square.
    pub fn morph(src: &[bool], w: usize, h: usize, r: usize, erode: bool) -> Vec<bool> {
        let mut out = vec![false; w * h];
        let r = r as isize;
        for y in 0..h as isize {
            for x in 0..w as isize {
                let mut acc = erode;
                for dy in -r..=r {
                    for dx in -r..=r {
                        let (xx, yy) = (x + dx, y + dy);
                        let inside = xx >= 0 && yy >= 0 && xx < w as isize && yy < h as isize;
                        let v = if inside {
                            src[yy as usize * w + xx as usize]
                        } else {
                            erode
                        };
                        if erode {
                            acc &= v;
                        } else {
                            acc |= v;
                        }
                    }
                }
                out[y as usize * w + x as usize] = acc;
            }
        }
        out
    }

    /// Open then close, as [`super::open_close`].
    pub fn open_close(src: &[bool], w: usize, h: usize, ro: usize, rc: usize) -> Vec<bool> {
        let a = morph(src, w, h, ro, true);
        let a = morph(&a, w, h, ro, false);
        let a = morph(&a, w, h, rc, false);
        morph(&a, w, h, rc, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn to_bits(v: &[bool], w: u32, h: u32) -> BitMask {
        let g: Vec<u8> = v.iter().map(|&b| if b { 255 } else { 0 }).collect();
        let mut m = BitMask::default();
        m.from_gray_into(&g, w, h);
        m
    }

    fn to_bools(m: &BitMask) -> Vec<bool> {
        let mut v = Vec::new();
        for y in 0..m.height() as i32 {
            for x in 0..m.width() as i32 {
                v.push(m.get(x, y));
            }
        }
        v
    }

    #[test]
    fn pack_unpack_round_trip() {
        let (w, h) = (130u32, 3u32);
        let g: Vec<u8> = (0..w * h)
            .map(|i| if i % 7 < 3 { 255 } else { 0 })
            .collect();
        let mut m = BitMask::default();
        m.from_gray_into(&g, w, h);
        let mut out = vec![7u8; g.len()];
        m.to_gray_into(&mut out);
        assert_eq!(out, g);
        assert_eq!(m.row(0)[2] & !m.last_word_mask(), 0);
    }

    #[test]
    fn full_mask_survives_open_close() {
        let (w, h) = (70u32, 9u32);
        let mut m = to_bits(&vec![true; (w * h) as usize], w, h);
        let mut s = MorphScratch::default();
        open_close(&mut m, 2, 3, &mut s);
        assert_eq!(m.count_ones(), (w * h) as u64);
    }

    #[test]
    fn empty_and_tiny_masks_do_not_panic() {
        let mut s = MorphScratch::default();
        for (w, h) in [(0, 0), (0, 5), (5, 0), (1, 1), (1, 7), (64, 1), (65, 2)] {
            let mut m = BitMask::new(w, h);
            open_close(&mut m, 2, 2, &mut s);
            assert_eq!(m.count_ones(), 0);
        }
    }

    proptest! {
        #[test]
        fn morphology_matches_reference(
            w in 1usize..140, h in 1usize..12, r in 0usize..4, erode_op in any::<bool>(),
            seed in any::<u64>(), density in 0.0f64..1.0,
        ) {
            let mut st = seed | 1;
            let src: Vec<bool> = (0..w * h).map(|_| {
                st ^= st << 13; st ^= st >> 7; st ^= st << 17;
                (st % 1000) as f64 / 1000.0 < density
            }).collect();
            let mut m = to_bits(&src, w as u32, h as u32);
            let mut s = MorphScratch::default();
            if erode_op { erode(&mut m, r as u32, &mut s) } else { dilate(&mut m, r as u32, &mut s) }
            let want = reference::morph(&src, w, h, r, erode_op);
            prop_assert_eq!(to_bools(&m), want);
            let lm = m.last_word_mask();
            for y in 0..h as u32 {
                prop_assert_eq!(m.row(y).last().unwrap() & !lm, 0);
            }
        }

        #[test]
        fn open_close_matches_reference(
            w in 1usize..100, h in 1usize..20, ro in 0usize..3, rc in 0usize..3, seed in any::<u64>(),
        ) {
            let mut st = seed | 1;
            let src: Vec<bool> = (0..w * h).map(|_| {
                st ^= st << 13; st ^= st >> 7; st ^= st << 17;
                st % 3 == 0
            }).collect();
            let mut m = to_bits(&src, w as u32, h as u32);
            let mut s = MorphScratch::default();
            open_close(&mut m, ro as u32, rc as u32, &mut s);
            prop_assert_eq!(to_bools(&m), reference::open_close(&src, w, h, ro, rc));
        }
    }
}
