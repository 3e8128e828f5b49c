//! Anti-aliased mattes from binary ones: a binary still alpha (from a mask, or a hard
//! alpha channel) is smoothed once before warping so that the warped matte's edge
//! moves by fractions of a pixel with the map, instead of jumping from pixel to pixel;
//! the warped alpha is then sharpened back to a narrow edge. At the still's own pixel
//! centres the softened alpha stays on the same side of ½ as the binary one, so an
//! identity warp gives the binary matte back exactly (docs/WARP.md).

use image::{GrayImage, Luma, RgbaImage};

/// At the still's pixel centres the softened alpha is at least this inside the
/// subject and at most `255 −` this outside (so [`sharpen_matte`] maps them to
/// exactly 255 and 0).
const KEEP_SIDE: u8 = 144;

/// Gain of [`sharpen_matte`] around ½ (an edge ≈ 0.3 px wide at σ = 1 px).
const SHARPEN_GAIN: f64 = 8.0;

/// Whether every alpha value is 0 or 255.
pub fn is_binary_matte(img: &RgbaImage) -> bool {
    img.pixels().all(|p| p.0[3] == 0 || p.0[3] == 255)
}

/// The still with its binary alpha smoothed by a Gaussian of `sigma_px` (pixels),
/// each pixel kept on its own side of ½; `None` when `sigma_px` is not positive or the
/// alpha is not binary (a soft alpha already carries its sub-pixel edge). Warp the
/// result instead of the still, then apply [`sharpen_matte`] to the output.
///
/// ```
/// use dtm_core::warp::{sharpen_matte, soften_matte};
/// use image::{Rgba, RgbaImage};
/// let still = RgbaImage::from_fn(16, 16, |x, y| {
///     Rgba([9, 9, 9, if (4..12).contains(&x) && (4..12).contains(&y) { 255 } else { 0 }])
/// });
/// let mut soft = soften_matte(&still, 1.0).expect("binary alpha");
/// assert!(soft.get_pixel(4, 8).0[3] < 255 && soft.get_pixel(3, 8).0[3] > 0);
/// sharpen_matte(&mut soft); // what an identity warp then gives
/// assert_eq!(soft, still);
/// ```
pub fn soften_matte(still: &RgbaImage, sigma_px: f64) -> Option<RgbaImage> {
    if !sigma_px.is_finite() || sigma_px <= 0.0 || !is_binary_matte(still) {
        return None;
    }
    let (w, h) = still.dimensions();
    let a = GrayImage::from_fn(w, h, |x, y| Luma([still.get_pixel(x, y).0[3]]));
    let b = image::imageops::blur(&a, sigma_px as f32);
    let mut out = still.clone();
    for (p, q) in out.pixels_mut().zip(b.pixels()) {
        let v = q.0[0];
        p.0[3] = if p.0[3] == 255 {
            v.max(KEEP_SIDE)
        } else {
            v.min(255 - KEEP_SIDE)
        };
    }
    Some(out)
}

/// The sharpening that goes with [`soften_matte`], on a warped image's alpha: values
/// move away from ½ by [`SHARPEN_GAIN`], so the softened alpha's side of ½ decides
/// (as it does for the thresholded matte) and the edge is a fraction of a pixel wide.
pub fn sharpen_matte(img: &mut RgbaImage) {
    let (w, h) = img.dimensions();
    sharpen_matte_in(img, [0, 0, w.saturating_sub(1), h.saturating_sub(1)]);
}

/// [`sharpen_matte`] within `rect` (`[x0, y0, x1, y1]` inclusive, clipped to the
/// image) only.
pub fn sharpen_matte_in(img: &mut RgbaImage, rect: [u32; 4]) {
    let lut = sharpen_lut();
    for_rows(img, rect, |row| {
        for p in row.chunks_exact_mut(4) {
            p[3] = lut[usize::from(p[3])];
        }
    });
}

fn sharpen_lut() -> &'static [u8; 256] {
    static LUT: std::sync::OnceLock<[u8; 256]> = std::sync::OnceLock::new();
    LUT.get_or_init(|| {
        std::array::from_fn(|a| {
            ((a as f64 - 127.5) * SHARPEN_GAIN + 127.5)
                .round()
                .clamp(0.0, 255.0) as u8
        })
    })
}

/// Calls `f` with each row's RGBA bytes within `rect` (`[x0, y0, x1, y1]` inclusive,
/// clipped to the image; nothing for an empty box).
pub(crate) fn for_rows(img: &mut RgbaImage, rect: [u32; 4], mut f: impl FnMut(&mut [u8])) {
    let (w, h) = img.dimensions();
    let [x0, y0, x1, y1] = rect;
    let (x1, y1) = (x1.min(w.saturating_sub(1)), y1.min(h.saturating_sub(1)));
    if w == 0 || h == 0 || x0 > x1 || y0 > y1 {
        return;
    }
    let stride = w as usize * 4;
    for row in img
        .chunks_exact_mut(stride)
        .skip(y0 as usize)
        .take((y1 - y0 + 1) as usize)
    {
        f(&mut row[x0 as usize * 4..(x1 as usize + 1) * 4]);
    }
}
