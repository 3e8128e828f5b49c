//! Pixel-format conversions for cameras and virtual cameras: packed YUYV (4:2:2) to and
//! from RGB, RGB to planar YU12 (I420), and MJPEG decoding.
//!
//! YUV here is BT.601 with limited ("studio") range, which is what UVC webcams send
//! and what v4l2loopback consumers expect. The integer paths are checked against a
//! plain floating-point reference in the tests.
//!
//! ```
//! use dtm_io::camera::convert::{rgb_to_yuyv_into, yuyv_to_rgb_into};
//! let rgb = image::RgbImage::from_pixel(4, 2, image::Rgb([200, 100, 50]));
//! let mut yuyv = Vec::new();
//! rgb_to_yuyv_into(&rgb, &mut yuyv);
//! assert_eq!(yuyv.len(), 4 * 2 * 2);
//! let mut back = image::RgbImage::new(4, 2);
//! yuyv_to_rgb_into(&yuyv, 4 * 2, &mut back).unwrap();
//! let d = back.get_pixel(1, 1).0;
//! assert!((d[0] as i32 - 200).abs() <= 2 && (d[2] as i32 - 50).abs() <= 2);
//! ```

use image::{RgbImage, RgbaImage};

/// Errors of the conversions.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    /// The buffer is smaller than the frame size needs.
    #[error("buffer of {got} bytes is too short for a {width}×{height} frame ({need} bytes)")]
    Short {
        /// Bytes received.
        got: usize,
        /// Bytes needed.
        need: usize,
        /// Frame width.
        width: u32,
        /// Frame height.
        height: u32,
    },
    /// YUYV needs an even width.
    #[error("YUYV needs an even width, got {0}")]
    OddWidth(u32),
    /// The SIMD converter refused the frame.
    #[error("YUYV conversion failed: {0}")]
    Yuv(String),
    /// The JPEG data could not be decoded.
    #[error("cannot decode the MJPEG frame")]
    Jpeg(#[source] image::ImageError),
    /// The JPEG decoded to another size than negotiated.
    #[error("the MJPEG frame is {got:?}, the camera said {want:?}")]
    JpegSize {
        /// Decoded size.
        got: (u32, u32),
        /// Negotiated size.
        want: (u32, u32),
    },
}

#[inline(always)]
fn clamp8(v: i32) -> u8 {
    v.clamp(0, 255) as u8
}

#[inline(always)]
fn yuv_to_rgb(y: i32, u: i32, v: i32) -> [u8; 3] {
    let c = 298 * (y - 16) + 128;
    let d = u - 128;
    let e = v - 128;
    [
        clamp8((c + 409 * e) >> 8),
        clamp8((c - 100 * d - 208 * e) >> 8),
        clamp8((c + 516 * d) >> 8),
    ]
}

#[inline(always)]
fn rgb_to_y(p: [u8; 3]) -> i32 {
    ((66 * i32::from(p[0]) + 129 * i32::from(p[1]) + 25 * i32::from(p[2]) + 128) >> 8) + 16
}

#[inline(always)]
fn rgb_to_uv(r: i32, g: i32, b: i32) -> (u8, u8) {
    // r, g, b: sums of two (or four) pixels, scaled by `n` in the caller.
    let u = ((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128;
    let v = ((112 * r - 94 * g - 18 * b + 128) >> 8) + 128;
    (clamp8(u), clamp8(v))
}

fn check_yuyv(src: &[u8], stride: usize, w: u32, h: u32) -> Result<usize, ConvertError> {
    if w % 2 != 0 {
        return Err(ConvertError::OddWidth(w));
    }
    let row_bytes = w as usize * 2;
    let stride = stride.max(row_bytes);
    let need = if h == 0 {
        0
    } else {
        stride * (h as usize - 1) + row_bytes
    };
    if src.len() < need {
        return Err(ConvertError::Short {
            got: src.len(),
            need,
            width: w,
            height: h,
        });
    }
    Ok(stride)
}

/// Converts a packed YUYV frame (`Y0 U Y1 V`, `stride` bytes per row) into `out`, whose
/// size is the frame's size. Nothing is allocated. SIMD through the `yuv` crate; checked
/// against [`yuyv_to_rgb_reference_into`].
pub fn yuyv_to_rgb_into(src: &[u8], stride: usize, out: &mut RgbImage) -> Result<(), ConvertError> {
    let (w, h) = out.dimensions();
    let stride = check_yuyv(src, stride, w, h)?;
    if w == 0 || h == 0 {
        return Ok(());
    }
    let full = stride * h as usize;
    if src.len() < full {
        // The last row is not padded: the SIMD path wants whole rows.
        return yuyv_to_rgb_reference_into(src, stride, out);
    }
    let packed = yuv::YuvPackedImage {
        yuy: &src[..full],
        yuy_stride: stride as u32,
        width: w,
        height: h,
    };
    yuv::yuyv422_to_rgb(
        &packed,
        out.as_mut(),
        w * 3,
        yuv::YuvRange::Limited,
        yuv::YuvStandardMatrix::Bt601,
    )
    .map_err(|e| ConvertError::Yuv(e.to_string()))
}

/// The plain integer version of [`yuyv_to_rgb_into`] (BT.601, limited range).
pub fn yuyv_to_rgb_reference_into(
    src: &[u8],
    stride: usize,
    out: &mut RgbImage,
) -> Result<(), ConvertError> {
    let (w, h) = out.dimensions();
    let stride = check_yuyv(src, stride, w, h)?;
    let row_bytes = w as usize * 2;
    let dst = out.as_mut();
    for y in 0..h as usize {
        let s = &src[y * stride..y * stride + row_bytes];
        let d = &mut dst[y * w as usize * 3..(y + 1) * w as usize * 3];
        for (q, o) in s.chunks_exact(4).zip(d.chunks_exact_mut(6)) {
            let u = i32::from(q[1]);
            let v = i32::from(q[3]);
            let a = yuv_to_rgb(i32::from(q[0]), u, v);
            let b = yuv_to_rgb(i32::from(q[2]), u, v);
            o[..3].copy_from_slice(&a);
            o[3..].copy_from_slice(&b);
        }
    }
    Ok(())
}

/// Converts a YUYV frame into a new image (allocates; see [`yuyv_to_rgb_into`]).
pub fn yuyv_to_rgb(
    src: &[u8],
    width: u32,
    height: u32,
    stride: usize,
) -> Result<RgbImage, ConvertError> {
    let mut out = RgbImage::new(width, height);
    yuyv_to_rgb_into(src, stride, &mut out)?;
    Ok(out)
}

/// Packs an RGB image as YUYV into `out` (resized to width × height × 2). The width
/// must be even.
pub fn rgb_to_yuyv_into(img: &RgbImage, out: &mut Vec<u8>) {
    let (w, h) = img.dimensions();
    debug_assert!(w % 2 == 0, "YUYV needs an even width");
    out.resize(w as usize * h as usize * 2, 0);
    let src = img.as_raw();
    for (p, o) in src.chunks_exact(6).zip(out.chunks_exact_mut(4)) {
        let a = [p[0], p[1], p[2]];
        let b = [p[3], p[4], p[5]];
        let (u, v) = rgb_to_uv(
            (i32::from(a[0]) + i32::from(b[0]) + 1) >> 1,
            (i32::from(a[1]) + i32::from(b[1]) + 1) >> 1,
            (i32::from(a[2]) + i32::from(b[2]) + 1) >> 1,
        );
        o[0] = clamp8(rgb_to_y(a));
        o[1] = u;
        o[2] = clamp8(rgb_to_y(b));
        o[3] = v;
    }
}

/// Writes an RGB image as planar YU12 / I420 (Y plane, then U and V at half
/// resolution) into `out`. Width and height must be even.
pub fn rgb_to_yu12_into(img: &RgbImage, out: &mut Vec<u8>) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    debug_assert!(w % 2 == 0 && h % 2 == 0, "YU12 needs even sizes");
    let (cw, ch) = (w / 2, h / 2);
    out.resize(w * h + 2 * cw * ch, 0);
    let (yp, rest) = out.split_at_mut(w * h);
    let (up, vp) = rest.split_at_mut(cw * ch);
    let src = img.as_raw();
    for (i, p) in src.chunks_exact(3).enumerate() {
        yp[i] = clamp8(rgb_to_y([p[0], p[1], p[2]]));
    }
    for cy in 0..ch {
        for cx in 0..cw {
            let mut s = [0i32; 3];
            for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                let o = ((cy * 2 + dy) * w + cx * 2 + dx) * 3;
                for c in 0..3 {
                    s[c] += i32::from(src[o + c]);
                }
            }
            let (u, v) = rgb_to_uv((s[0] + 2) >> 2, (s[1] + 2) >> 2, (s[2] + 2) >> 2);
            up[cy * cw + cx] = u;
            vp[cy * cw + cx] = v;
        }
    }
}

/// Drops the alpha channel of `src` into `out` (resized when needed), padding to an
/// even size with the last column / row when `even` is set.
pub fn rgba_to_rgb_into(src: &RgbaImage, even: bool, out: &mut RgbImage) {
    let (w, h) = src.dimensions();
    let (ow, oh) = if even { (w + w % 2, h + h % 2) } else { (w, h) };
    if out.dimensions() != (ow, oh) {
        *out = RgbImage::new(ow, oh);
    }
    if w == 0 || h == 0 {
        return;
    }
    let (w, ow) = (w as usize, ow as usize);
    let src = src.as_raw();
    let dst = out.as_mut();
    for y in 0..oh as usize {
        let s = &src[y.min(h as usize - 1) * w * 4..][..w * 4];
        let d = &mut dst[y * ow * 3..][..ow * 3];
        for (p, q) in s.chunks_exact(4).zip(d.chunks_exact_mut(3)) {
            q.copy_from_slice(&p[..3]);
        }
        // Padding column: repeat the edge pixel.
        if ow > w {
            d.copy_within((w - 1) * 3..w * 3, w * 3);
        }
    }
}

/// Whether a JPEG stream reaches its first scan without a Huffman table (DHT), as
/// many UVC cameras send MJPEG frames.
fn lacks_huffman_tables(data: &[u8]) -> bool {
    let mut i = 2;
    while i + 4 <= data.len() {
        if data[i] != 0xFF {
            return false; // not a marker where one should be: let the decoder complain
        }
        match data[i + 1] {
            0xC4 => return false,
            0xDA => return true,
            0xFF => {
                i += 1;
                continue;
            }
            _ => {}
        }
        let len = usize::from(data[i + 2]) << 8 | usize::from(data[i + 3]);
        i += 2 + len;
    }
    false
}

/// An APP0 "AVI1" segment: tells the decoder to use the standard MJPEG Huffman tables.
const AVI1_APP0: [u8; 10] = [0xFF, 0xE0, 0x00, 0x08, b'A', b'V', b'I', b'1', 0, 0];

/// Makes an MJPEG frame without Huffman tables (as UVC cameras send them) decodable
/// with the standard tables, in place: an `AVI1` APP0 marker is inserted after SOI.
/// Frames that have their tables are left alone.
pub fn ensure_huffman_tables(frame: &mut Vec<u8>) {
    if frame.len() > 2 && lacks_huffman_tables(frame) {
        frame.splice(2..2, AVI1_APP0);
    }
}

/// Decodes one JPEG image into `out`, which must have the negotiated size. For a
/// camera's MJPEG frame, call [`ensure_huffman_tables`] first.
pub fn mjpeg_to_rgb_into(data: &[u8], out: &mut RgbImage) -> Result<(), ConvertError> {
    use image::ImageDecoder;
    let dec = image::codecs::jpeg::JpegDecoder::new(std::io::Cursor::new(data))
        .map_err(ConvertError::Jpeg)?;
    let (w, h) = dec.dimensions();
    if (w, h) != out.dimensions() {
        return Err(ConvertError::JpegSize {
            got: (w, h),
            want: out.dimensions(),
        });
    }
    match dec.color_type() {
        image::ColorType::Rgb8 => dec.read_image(out.as_mut()).map_err(ConvertError::Jpeg),
        _ => {
            let img = image::DynamicImage::from_decoder(dec).map_err(ConvertError::Jpeg)?;
            *out = img.into_rgb8();
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook BT.601 limited-range formulas in floating point.
    fn ref_yuv_to_rgb(y: f64, u: f64, v: f64) -> [f64; 3] {
        let c = 255.0 / 219.0 * (y - 16.0);
        let d = 255.0 / 224.0 * (u - 128.0);
        let e = 255.0 / 224.0 * (v - 128.0);
        [
            (c + 1.402 * e).clamp(0.0, 255.0),
            (c - 0.344_136 * d - 0.714_136 * e).clamp(0.0, 255.0),
            (c + 1.772 * d).clamp(0.0, 255.0),
        ]
    }

    fn ref_rgb_to_yuv(p: [f64; 3]) -> [f64; 3] {
        let y = 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
        [
            16.0 + 219.0 / 255.0 * y,
            128.0 + 224.0 / 255.0 * (p[2] - y) / 1.772,
            128.0 + 224.0 / 255.0 * (p[0] - y) / 1.402,
        ]
    }

    fn test_image(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([
                (x * 255 / w.max(1)) as u8,
                (y * 255 / h.max(1)) as u8,
                ((x + y) * 7 % 256) as u8,
            ])
        })
    }

    #[test]
    fn yuyv_decoding_matches_the_reference_formula() {
        // Every Y with a grid of chroma values.
        let mut worst = 0.0f64;
        for y in (0..=255).step_by(3) {
            for u in (0..=255).step_by(17) {
                for v in (0..=255).step_by(17) {
                    let got = yuv_to_rgb(y, u, v);
                    let want = ref_yuv_to_rgb(y.into(), u.into(), v.into());
                    for c in 0..3 {
                        worst = worst.max((f64::from(got[c]) - want[c]).abs());
                    }
                }
            }
        }
        assert!(worst <= 1.5, "worst error {worst} levels");
    }

    #[test]
    fn the_fast_yuyv_path_matches_the_plain_one() {
        // Random legal limited-range samples (Y in [16, 235], chroma in [16, 240]; the
        // SIMD path clamps Y outside that range first, the plain one does not), rows
        // padded like a driver's.
        let (w, h, stride) = (62u32, 17u32, 140usize);
        let mut seed = 12345u64;
        let src: Vec<u8> = (0..stride * h as usize)
            .map(|i| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let r = (seed >> 33) as u32;
                if i % 2 == 0 {
                    (16 + r % 220) as u8
                } else {
                    (16 + r % 225) as u8
                }
            })
            .collect();
        let mut fast = RgbImage::new(w, h);
        let mut plain = RgbImage::new(w, h);
        yuyv_to_rgb_into(&src, stride, &mut fast).unwrap();
        yuyv_to_rgb_reference_into(&src, stride, &mut plain).unwrap();
        let diffs: Vec<(i32, usize)> = fast
            .as_raw()
            .iter()
            .zip(plain.as_raw())
            .enumerate()
            .map(|(i, (&a, &b))| ((i32::from(a) - i32::from(b)).abs(), i))
            .collect();
        let worst = diffs.iter().map(|d| d.0).max().unwrap();
        let mean = diffs.iter().map(|d| f64::from(d.0)).sum::<f64>() / diffs.len() as f64;
        assert!(worst <= 2, "fast and plain paths differ by {worst} levels");
        assert!(mean < 0.8, "mean difference {mean:.2} levels");
        assert!(matches!(
            yuyv_to_rgb_into(&src[..100], stride, &mut fast),
            Err(ConvertError::Short { .. })
        ));
    }

    #[test]
    fn yuyv_encoding_matches_the_reference_formula() {
        let img = test_image(64, 16);
        let mut yuyv = Vec::new();
        rgb_to_yuyv_into(&img, &mut yuyv);
        let mut worst = 0.0f64;
        for (i, q) in yuyv.chunks_exact(4).enumerate() {
            let a = img.as_raw()[i * 6..i * 6 + 3].iter().map(|&v| f64::from(v));
            let a: Vec<f64> = a.collect();
            let ya = ref_rgb_to_yuv([a[0], a[1], a[2]])[0];
            worst = worst.max((f64::from(q[0]) - ya).abs());
            let b: Vec<f64> = img.as_raw()[i * 6 + 3..i * 6 + 6]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            let m = [
                (a[0] + b[0]) / 2.0,
                (a[1] + b[1]) / 2.0,
                (a[2] + b[2]) / 2.0,
            ];
            let r = ref_rgb_to_yuv(m);
            worst = worst.max((f64::from(q[1]) - r[1]).abs());
            worst = worst.max((f64::from(q[3]) - r[2]).abs());
        }
        assert!(worst <= 1.5, "worst error {worst} levels");
    }

    #[test]
    fn yuyv_round_trip_keeps_the_picture() {
        // Smooth content: 4:2:2 halves the horizontal chroma resolution.
        let img = RgbImage::from_fn(640, 48, |x, y| {
            image::Rgb([
                (x * 255 / 640) as u8,
                (y * 5) as u8,
                ((x / 3 + y) % 256) as u8,
            ])
        });
        let mut yuyv = Vec::new();
        rgb_to_yuyv_into(&img, &mut yuyv);
        let mut back = RgbImage::new(640, 48);
        yuyv_to_rgb_into(&yuyv, 640 * 2, &mut back).unwrap();
        let mse: f64 = img
            .as_raw()
            .iter()
            .zip(back.as_raw())
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
            .sum::<f64>()
            / img.as_raw().len() as f64;
        let psnr = 10.0 * (255.0f64 * 255.0 / mse.max(1e-9)).log10();
        assert!(psnr > 38.0, "PSNR {psnr:.1} dB");
    }

    #[test]
    fn yuyv_honours_the_stride_and_rejects_short_buffers() {
        let img = test_image(8, 4);
        let mut packed = Vec::new();
        rgb_to_yuyv_into(&img, &mut packed);
        // Rows padded to 32 bytes (the driver's bytesperline).
        let mut padded = vec![0u8; 32 * 4];
        for y in 0..4 {
            padded[y * 32..y * 32 + 16].copy_from_slice(&packed[y * 16..y * 16 + 16]);
        }
        let a = yuyv_to_rgb(&packed, 8, 4, 16).unwrap();
        let b = yuyv_to_rgb(&padded, 8, 4, 32).unwrap();
        assert_eq!(a, b);
        assert!(matches!(
            yuyv_to_rgb(&packed[..40], 8, 4, 16),
            Err(ConvertError::Short { .. })
        ));
        assert!(matches!(
            yuyv_to_rgb(&packed, 7, 4, 16),
            Err(ConvertError::OddWidth(7))
        ));
    }

    #[test]
    fn yu12_planes_match_the_reference() {
        let img = test_image(16, 8);
        let mut out = Vec::new();
        rgb_to_yu12_into(&img, &mut out);
        assert_eq!(out.len(), 16 * 8 * 3 / 2);
        let p = img.get_pixel(5, 3).0.map(f64::from);
        let want = ref_rgb_to_yuv(p);
        assert!((f64::from(out[3 * 16 + 5]) - want[0]).abs() <= 1.5);
        // Chroma of the 2×2 block at (2, 1) → pixels (4..6, 2..4).
        let mut m = [0.0; 3];
        for (x, y) in [(4, 2), (5, 2), (4, 3), (5, 3)] {
            let q = img.get_pixel(x, y).0;
            for c in 0..3 {
                m[c] += f64::from(q[c]) / 4.0;
            }
        }
        let r = ref_rgb_to_yuv(m);
        let u = out[16 * 8 + 8 + 2];
        let v = out[16 * 8 + 32 + 8 + 2];
        assert!((f64::from(u) - r[1]).abs() <= 1.5, "u {u} vs {}", r[1]);
        assert!((f64::from(v) - r[2]).abs() <= 1.5, "v {v} vs {}", r[2]);
    }

    #[test]
    fn dropping_alpha_and_padding_matches_a_per_pixel_copy() {
        let src = RgbaImage::from_fn(5, 3, |x, y| {
            image::Rgba([x as u8 * 40, y as u8 * 70, 9, 128])
        });
        let mut out = RgbImage::new(0, 0);
        rgba_to_rgb_into(&src, true, &mut out);
        assert_eq!(out.dimensions(), (6, 4));
        for (x, y, p) in out.enumerate_pixels() {
            let q = src.get_pixel(x.min(4), y.min(2)).0;
            assert_eq!(p.0, [q[0], q[1], q[2]], "({x}, {y})");
        }
        rgba_to_rgb_into(&src, false, &mut out);
        assert_eq!(out.dimensions(), (5, 3));
    }

    #[test]
    fn mjpeg_decodes_a_reference_image() {
        let img = test_image(64, 48);
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode_image(&img)
            .unwrap();
        let mut out = RgbImage::new(64, 48);
        mjpeg_to_rgb_into(&jpeg, &mut out).unwrap();
        let mse: f64 = img
            .as_raw()
            .iter()
            .zip(out.as_raw())
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
            .sum::<f64>()
            / img.as_raw().len() as f64;
        let psnr = 10.0 * (255.0f64 * 255.0 / mse.max(1e-9)).log10();
        assert!(psnr > 32.0, "PSNR {psnr:.1} dB");
        let mut wrong = RgbImage::new(32, 48);
        assert!(matches!(
            mjpeg_to_rgb_into(&jpeg, &mut wrong),
            Err(ConvertError::JpegSize { .. })
        ));
        assert!(matches!(
            mjpeg_to_rgb_into(&jpeg[..100], &mut out),
            Err(ConvertError::Jpeg(_))
        ));
    }

    #[test]
    fn mjpeg_without_huffman_tables_decodes() {
        // UVC cameras omit the DHT segment and rely on the standard tables.
        let img = test_image(32, 16);
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode_image(&img)
            .unwrap();
        let mut stripped = strip_dht(&jpeg);
        assert!(stripped.len() < jpeg.len(), "the encoder wrote a DHT");
        ensure_huffman_tables(&mut stripped);
        let mut kept = jpeg.clone();
        ensure_huffman_tables(&mut kept);
        assert_eq!(kept, jpeg, "a frame with tables is left alone");
        let mut a = RgbImage::new(32, 16);
        let mut b = RgbImage::new(32, 16);
        mjpeg_to_rgb_into(&jpeg, &mut a).unwrap();
        // The image crate's encoder writes the standard tables, so decoding with the
        // built-in defaults must give the same picture.
        mjpeg_to_rgb_into(&stripped, &mut b).unwrap();
        assert_eq!(a, b);
    }

    fn strip_dht(j: &[u8]) -> Vec<u8> {
        let mut out = vec![0xFF, 0xD8];
        let mut i = 2;
        while i + 4 <= j.len() {
            assert_eq!(j[i], 0xFF);
            let marker = j[i + 1];
            if marker == 0xDA {
                out.extend_from_slice(&j[i..]);
                break;
            }
            let len = usize::from(j[i + 2]) << 8 | usize::from(j[i + 3]);
            if marker != 0xC4 {
                out.extend_from_slice(&j[i..i + 2 + len]);
            }
            i += 2 + len;
        }
        out
    }
}
