//! Compositing the warped subject (alpha = its matte) over the output's backdrop.

use image::{RgbImage, RgbaImage};

use super::matte::for_rows;

/// What the output shows where the subject is not.
#[derive(Clone, Copy, Debug)]
pub enum Backdrop<'a> {
    /// An RGB image of the output's size (the still's own background, or a plate).
    Image(&'a RgbImage),
    /// One colour.
    Color([u8; 3]),
}

impl Backdrop<'_> {
    /// The backdrop's pixel `i` (row-major index).
    #[inline]
    fn at(&self, i: usize) -> [u8; 3] {
        match self {
            Backdrop::Image(b) => {
                let b = b.as_raw();
                [b[i * 3], b[i * 3 + 1], b[i * 3 + 2]]
            }
            Backdrop::Color(c) => *c,
        }
    }

    /// Whether it fits an output of `w × h`.
    fn fits(&self, w: u32, h: u32) -> bool {
        match self {
            Backdrop::Image(b) => b.dimensions() == (w, h),
            Backdrop::Color(_) => true,
        }
    }
}

/// Composites `img` over `backdrop`, in place: each pixel's colour becomes the blend of
/// its own and the backdrop's by its alpha, which is kept (the output's matte). An
/// image backdrop of another size leaves `img` unchanged.
pub fn composite(img: &mut RgbaImage, backdrop: Backdrop<'_>) {
    let (w, h) = img.dimensions();
    composite_in(
        img,
        backdrop,
        [0, 0, w.saturating_sub(1), h.saturating_sub(1)],
    );
}

/// [`composite`] within `rect` (`[x0, y0, x1, y1]` inclusive, clipped to the image)
/// only.
pub fn composite_in(img: &mut RgbaImage, backdrop: Backdrop<'_>, rect: [u32; 4]) {
    let (w, h) = img.dimensions();
    if !backdrop.fits(w, h) {
        return;
    }
    let (x0, mut y) = (rect[0] as usize, rect[1] as usize);
    for_rows(img, rect, |row| {
        let base = y * w as usize + x0;
        for (k, px) in row.chunks_exact_mut(4).enumerate() {
            blend(px, backdrop.at(base + k));
        }
        y += 1;
    });
}

/// One pixel over its backdrop colour.
#[inline]
fn blend(px: &mut [u8], under: [u8; 3]) {
    let a = u32::from(px[3]);
    if a == 255 {
        return;
    }
    if a == 0 {
        px[..3].copy_from_slice(&under);
        return;
    }
    for (p, u) in px[..3].iter_mut().zip(under) {
        *p = ((u32::from(*p) * a + u32::from(u) * (255 - a) + 127) / 255) as u8;
    }
}

/// What [`composite`] makes of a wholly transparent `w × h` image: the backdrop, with
/// alpha 0. An output starts as a copy of it when only the subject's box is drawn.
pub fn empty_output(backdrop: Backdrop<'_>, w: u32, h: u32) -> RgbaImage {
    let mut img = RgbaImage::new(w, h);
    composite(&mut img, backdrop);
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgba;

    fn textured(w: u32, h: u32, seed: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            let v = (x * 31 + y * 17 + seed * 7) % 256;
            let a = [0, 255, 128, 7, 250][((x + 2 * y + seed) % 5) as usize];
            Rgba([v as u8, (v * 3 % 256) as u8, (255 - v) as u8, a])
        })
    }

    #[test]
    fn the_box_gives_the_whole_images_pixels_inside_it_and_leaves_the_rest() {
        let plate = RgbImage::from_fn(9, 7, |x, y| image::Rgb([x as u8 * 20, y as u8 * 30, 99]));
        for bd in [Backdrop::Image(&plate), Backdrop::Color([10, 200, 30])] {
            let src = textured(9, 7, 3);
            let mut whole = src.clone();
            composite(&mut whole, bd);
            let mut part = src.clone();
            composite_in(&mut part, bd, [2, 1, 6, 4]);
            for (x, y, p) in part.enumerate_pixels() {
                let inside = (2..=6).contains(&x) && (1..=4).contains(&y);
                let want = if inside {
                    whole.get_pixel(x, y)
                } else {
                    src.get_pixel(x, y)
                };
                assert_eq!(p, want, "({x}, {y})");
            }
        }
    }

    #[test]
    fn opaque_pixels_stay_transparent_ones_become_the_backdrop_and_alpha_is_kept() {
        let mut img = RgbaImage::from_raw(3, 1, vec![1, 2, 3, 255, 4, 5, 6, 0, 200, 0, 0, 51])
            .expect("3 pixels");
        composite(&mut img, Backdrop::Color([100, 100, 100]));
        assert_eq!(img.get_pixel(0, 0).0, [1, 2, 3, 255]);
        assert_eq!(img.get_pixel(1, 0).0, [100, 100, 100, 0]);
        // 200·0.2 + 100·0.8 = 120; 0·0.2 + 100·0.8 = 80.
        assert_eq!(img.get_pixel(2, 0).0, [120, 80, 80, 51]);
    }

    #[test]
    fn boxes_outside_the_image_and_backdrops_of_another_size_change_nothing() {
        let src = textured(5, 4, 1);
        let mut img = src.clone();
        composite_in(&mut img, Backdrop::Color([0; 3]), [5, 0, 9, 3]);
        composite_in(&mut img, Backdrop::Color([0; 3]), [3, 2, 1, 3]);
        let other = RgbImage::new(4, 4);
        composite(&mut img, Backdrop::Image(&other));
        assert_eq!(img, src);
        assert_eq!(
            empty_output(Backdrop::Color([7, 8, 9]), 2, 1).as_raw(),
            &[7, 8, 9, 0, 7, 8, 9, 0]
        );
    }
}
