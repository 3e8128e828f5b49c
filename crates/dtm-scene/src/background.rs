//! Procedural, photographic-looking room backgrounds.

use super::rng::{fbm, hash_unit, value_noise, SplitMix64};
use image::RgbImage;
use serde::{Deserialize, Serialize};

/// Which room to paint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RoomStyle {
    /// The performer's room: warm beige plaster wall, wooden plank floor, a bookshelf
    /// on the left, a framed landscape picture and a chest of drawers on the right.
    Studio,
    /// The subject's room: cool grey-green wall, carpet, a window on the left, a sofa
    /// and a potted plant on the right.
    Lounge,
}

/// What is behind the figure: a painted room or a photograph.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum Backdrop {
    /// The painted [`RoomStyle::Studio`] room.
    #[default]
    Studio,
    /// The painted [`RoomStyle::Lounge`] room.
    Lounge,
    /// A photograph (PNG or JPEG, format guessed from the content), scaled to cover
    /// the frame keeping its aspect ratio and centre-cropped (see [`backdrop_image`]).
    Photo {
        /// Path of the image file (relative paths are relative to the working
        /// directory).
        path: String,
    },
}

/// The `width × height` background for `backdrop`:
/// - [`Backdrop::Studio`] / [`Backdrop::Lounge`]: [`render_room`] with that style and
///   `seed`;
/// - [`Backdrop::Photo`]: the image converted to RGB, resized (triangle filter) by the
///   smallest factor that makes it cover the frame in both directions, and
///   centre-cropped to `width × height`. When the file cannot be opened or decoded
///   (or is empty), falls back to `render_room(width, height, seed, default)`;
///   never panics.
///
/// Deterministic: the same arguments (and file contents) give the same image.
pub fn backdrop_image(
    b: &Backdrop,
    width: u32,
    height: u32,
    seed: u64,
    default: RoomStyle,
) -> RgbImage {
    match b {
        Backdrop::Studio => render_room(width, height, seed, RoomStyle::Studio),
        Backdrop::Lounge => render_room(width, height, seed, RoomStyle::Lounge),
        Backdrop::Photo { path } => load_cover(path, width, height)
            .unwrap_or_else(|| render_room(width, height, seed, default)),
    }
}

/// Loads `path` and scales it to cover `width × height`; `None` when it cannot be read.
fn load_cover(path: &str, width: u32, height: u32) -> Option<RgbImage> {
    let img = image::ImageReader::open(path)
        .ok()?
        .with_guessed_format()
        .ok()?
        .decode()
        .ok()?
        .to_rgb8();
    if img.width() == 0 || img.height() == 0 {
        return None;
    }
    Some(dtm_core::warp::cover(&img, width, height))
}

type C = [f64; 3];

fn lerp(a: C, b: C, t: f64) -> C {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn mul(a: C, k: f64) -> C {
    [a[0] * k, a[1] * k, a[2] * k]
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<C>,
}

impl Canvas {
    fn set(&mut self, x: usize, y: usize, c: C) {
        self.px[y * self.w + x] = c;
    }
    fn get(&self, x: usize, y: usize) -> C {
        self.px[y * self.w + x]
    }
    /// Fills a rectangle given in fractions of the frame with `f(x, y, u, v)` where
    /// `u, v` in [0, 1) are coordinates inside the rectangle.
    fn rect(
        &mut self,
        fx0: f64,
        fy0: f64,
        fx1: f64,
        fy1: f64,
        mut f: impl FnMut(usize, usize, f64, f64, C) -> C,
    ) {
        let (w, h) = (self.w as f64, self.h as f64);
        let x0 = (fx0 * w).round().clamp(0.0, w) as usize;
        let x1 = (fx1 * w).round().clamp(0.0, w) as usize;
        let y0 = (fy0 * h).round().clamp(0.0, h) as usize;
        let y1 = (fy1 * h).round().clamp(0.0, h) as usize;
        if x1 <= x0 || y1 <= y0 {
            return;
        }
        let (rw, rh) = ((x1 - x0) as f64, (y1 - y0) as f64);
        for y in y0..y1 {
            for x in x0..x1 {
                let u = (x - x0) as f64 / rw;
                let v = (y - y0) as f64 / rh;
                let old = self.get(x, y);
                let c = f(x, y, u, v, old);
                self.set(x, y, c);
            }
        }
    }
}

/// Paints a `width × height` room. The wall/floor boundary is at 66% of the height
/// (skirting board just above it). Deterministic in `seed`.
pub fn render_room(width: u32, height: u32, seed: u64, style: RoomStyle) -> RgbImage {
    let (w, h) = (width as usize, height as usize);
    let mut cv = Canvas {
        w,
        h,
        px: vec![[0.0; 3]; w * h],
    };
    if w == 0 || h == 0 {
        return RgbImage::new(width, height);
    }
    let s = (h as f64).max(1.0); // texture scale: frame height
    let floor_y = 0.66;
    let (wall_a, wall_b, floor_a, floor_b): (C, C, C, C) = match style {
        RoomStyle::Studio => (
            [222.0, 205.0, 178.0],
            [176.0, 158.0, 132.0],
            [150.0, 102.0, 62.0],
            [112.0, 74.0, 44.0],
        ),
        RoomStyle::Lounge => (
            [178.0, 192.0, 182.0],
            [124.0, 140.0, 134.0],
            [120.0, 112.0, 128.0],
            [92.0, 86.0, 100.0],
        ),
    };
    // Wall: diagonal gradient, plaster noise, faint wallpaper stripes.
    let wseed = seed ^ 0x3141;
    for y in 0..h {
        let fy = y as f64 / s;
        for x in 0..w {
            let fx = x as f64 / s;
            let g = ((fx * 0.5 + fy * 0.9) / 1.4).clamp(0.0, 1.0);
            let mut c = lerp(wall_a, wall_b, g);
            let n = fbm(wseed, fx * 9.0, fy * 9.0, 4);
            let fine = hash_unit(wseed, x as i64, y as i64);
            let stripe = if style == RoomStyle::Studio {
                1.0 + 0.025 * ((fx * 40.0 * std::f64::consts::PI).sin())
            } else {
                1.0 + 0.02 * (((fx * 22.0).floor() as i64).rem_euclid(2) as f64)
            };
            c = mul(c, (0.9 + 0.2 * n) * (0.985 + 0.03 * fine) * stripe);
            cv.set(x, y, c);
        }
    }
    // Floor.
    let fy0 = (floor_y * h as f64).round() as usize;
    let fseed = seed ^ 0x2718;
    for y in fy0.min(h)..h {
        let depth = (y - fy0) as f64 / (h - fy0).max(1) as f64; // 0 at wall, 1 at bottom
        for x in 0..w {
            let fx = x as f64 / s;
            let c = match style {
                RoomStyle::Studio => {
                    // Planks get taller towards the camera (perspective-ish).
                    let pv = depth.powf(0.7) * 9.0;
                    let row = pv.floor() as i64;
                    let plank_len = 0.9;
                    let off = hash_unit(fseed, row, 7) * plank_len;
                    let col = ((fx + off) / plank_len).floor() as i64;
                    let tone = hash_unit(fseed, row, col);
                    let mut c = lerp(floor_a, floor_b, tone);
                    let grain = fbm(fseed ^ (row as u64), fx * 3.0, pv * 40.0, 3);
                    c = mul(c, 0.85 + 0.3 * grain);
                    let fv = pv - pv.floor();
                    let fu = ((fx + off) / plank_len).fract();
                    if fv < 0.06 || fu < 0.004 {
                        c = mul(c, 0.6);
                    }
                    c
                }
                RoomStyle::Lounge => {
                    let n = fbm(fseed, fx * 30.0, y as f64 / s * 30.0, 3);
                    let fine = hash_unit(fseed, x as i64, y as i64);
                    mul(lerp(floor_a, floor_b, n), 0.9 + 0.15 * fine)
                }
            };
            // Darker near the wall (ambient occlusion) and towards the bottom corners.
            let ao = 0.8 + 0.2 * (depth * 6.0).min(1.0);
            cv.set(x, y, mul(c, ao));
        }
    }
    // Skirting board.
    let trim: C = if style == RoomStyle::Studio {
        [236.0, 232.0, 222.0]
    } else {
        [215.0, 215.0, 210.0]
    };
    cv.rect(0.0, floor_y - 0.028, 1.0, floor_y, |_, _, _, v, _| {
        let k = if v < 0.12 { 0.78 } else { 0.95 - 0.1 * v };
        mul(trim, k)
    });
    let mut rng = SplitMix64::new(seed ^ 0x9e37);
    match style {
        RoomStyle::Studio => studio_furniture(&mut cv, &mut rng, seed),
        RoomStyle::Lounge => lounge_furniture(&mut cv, &mut rng, seed),
    }
    // Soft light fall-off (vignette) from the upper left.
    let mut img = RgbImage::new(width, height);
    for y in 0..h {
        for x in 0..w {
            let dx = x as f64 / w as f64 - 0.35;
            let dy = y as f64 / h as f64 - 0.3;
            let k = 1.05 - 0.35 * (dx * dx + dy * dy);
            let c = mul(cv.get(x, y), k);
            img.put_pixel(
                x as u32,
                y as u32,
                image::Rgb([
                    (c[0] + 0.5).clamp(0.0, 255.0) as u8,
                    (c[1] + 0.5).clamp(0.0, 255.0) as u8,
                    (c[2] + 0.5).clamp(0.0, 255.0) as u8,
                ]),
            );
        }
    }
    img
}

fn wood(seed: u64, x: usize, y: usize, s: f64, base: C) -> C {
    let g = fbm(seed, x as f64 / s * 4.0, y as f64 / s * 60.0, 3);
    mul(base, 0.8 + 0.35 * g)
}

fn studio_furniture(cv: &mut Canvas, rng: &mut SplitMix64, seed: u64) {
    bookshelf(cv, rng, seed);
    landscape_picture(cv, seed);
    chest_of_drawers(cv, seed);
    light_switch(cv);
}

/// A bookshelf on the left, its books of random widths, heights and colours.
fn bookshelf(cv: &mut Canvas, rng: &mut SplitMix64, seed: u64) {
    let s = cv.h as f64;
    let shelf: C = [98.0, 64.0, 38.0];
    let (bx0, by0, bx1, by1) = (0.03, 0.2, 0.24, 0.7);
    cv.rect(bx0, by0, bx1, by1, |x, y, _, _, _| {
        wood(seed ^ 5, y, x, s, shelf)
    });
    let levels = 4;
    let inner_x0 = bx0 + 0.012;
    let inner_x1 = bx1 - 0.012;
    for l in 0..levels {
        let top = by0 + 0.015 + l as f64 * (by1 - by0 - 0.03) / levels as f64;
        let bot = top + (by1 - by0 - 0.03) / levels as f64 - 0.015;
        // Back panel, darker.
        cv.rect(inner_x0, top, inner_x1, bot, |x, y, _, v, _| {
            mul(wood(seed ^ 6, y, x, s, shelf), 0.45 + 0.2 * v)
        });
        // Books.
        let mut x = inner_x0 + 0.003;
        while x < inner_x1 - 0.01 {
            let bw = rng.range(0.007, 0.02);
            let x1 = (x + bw).min(inner_x1);
            let bh = rng.range(0.55, 0.95) * (bot - top);
            let col: C = [
                rng.range(40.0, 200.0),
                rng.range(30.0, 160.0),
                rng.range(30.0, 150.0),
            ];
            let lean_ok = rng.next_f64() < 0.85;
            if lean_ok {
                cv.rect(x, bot - bh, x1, bot, |_, _, u, v, _| {
                    let k = 0.75 + 0.35 * (std::f64::consts::PI * u).sin() - 0.1 * v;
                    let band = if (v - 0.15).abs() < 0.03 || (v - 0.85).abs() < 0.03 {
                        1.25
                    } else {
                        1.0
                    };
                    mul(col, k * band)
                });
            }
            x = x1 + 0.002;
        }
    }
}

/// A picture frame on the right wall: a landscape.
fn landscape_picture(cv: &mut Canvas, seed: u64) {
    let s = cv.h as f64;
    let (px0, py0, px1, py1) = (0.64, 0.12, 0.88, 0.36);
    let frame: C = [150.0, 112.0, 50.0];
    cv.rect(px0, py0, px1, py1, |x, y, u, v, _| {
        let e = u.min(1.0 - u).min(v.min(1.0 - v));
        mul(
            frame,
            0.7 + 0.5 * e.min(0.06) / 0.06 * 0.5 + 0.1 * hash_unit(seed, x as i64, y as i64),
        )
    });
    cv.rect(
        px0 + 0.012,
        py0 + 0.016,
        px1 - 0.012,
        py1 - 0.016,
        |x, y, u, v, _| {
            let hill = 0.62 + 0.08 * (u * 7.0).sin() + 0.05 * (u * 13.0 + 1.0).sin();
            let n = value_noise(seed ^ 77, x as f64 / s * 60.0, y as f64 / s * 60.0);
            if v > hill {
                mul([70.0, 120.0, 55.0], 0.75 + 0.4 * n - 0.2 * (v - hill))
            } else {
                let sun = ((u - 0.7).powi(2) + (v - 0.28).powi(2)).sqrt();
                if sun < 0.08 {
                    [250.0, 230.0, 160.0]
                } else {
                    lerp(
                        [95.0, 145.0, 210.0],
                        [220.0, 215.0, 200.0],
                        v / hill.max(0.01),
                    )
                }
            }
        },
    );
}

/// A chest of drawers on the right, standing on the floor, and a vase on it.
fn chest_of_drawers(cv: &mut Canvas, seed: u64) {
    let s = cv.h as f64;
    let (cx0, cy0, cx1, cy1) = (0.76, 0.47, 0.97, 0.72);
    let body: C = [132.0, 90.0, 58.0];
    cv.rect(cx0, cy0, cx1, cy1, |x, y, u, _, _| {
        mul(wood(seed ^ 9, x, y, s, body), 0.95 - 0.2 * u)
    });
    cv.rect(
        cx0 - 0.008,
        cy0 - 0.015,
        cx1 + 0.008,
        cy0,
        |x, y, _, v, _| mul(wood(seed ^ 10, x, y, s, body), 1.1 - 0.3 * v),
    );
    for k in 0..3 {
        let dy0 = cy0 + 0.02 + k as f64 * 0.075;
        let dy1 = dy0 + 0.06;
        cv.rect(cx0 + 0.012, dy0, cx1 - 0.012, dy1, |x, y, u, v, _| {
            let edge = if !(0.06..=0.94).contains(&v) || !(0.02..=0.98).contains(&u) {
                0.7
            } else {
                1.0
            };
            mul(
                wood(seed ^ (11 + k), x, y, s, body),
                edge * (1.05 - 0.15 * v),
            )
        });
        let kx = 0.5 * (cx0 + cx1);
        cv.rect(
            kx - 0.008,
            dy0 + 0.024,
            kx + 0.008,
            dy0 + 0.036,
            |_, _, u, _, _| mul([200.0, 180.0, 120.0], 0.8 + 0.3 * u),
        );
    }
    // A vase on the chest.
    cv.rect(0.84, 0.39, 0.875, 0.455, |_, _, u, v, old| {
        let r = (u - 0.5).abs() * 2.0;
        if r < 0.75 + 0.25 * (v * 3.0).sin() {
            mul([60.0, 110.0, 150.0], 0.6 + 0.5 * (1.0 - r))
        } else {
            old
        }
    });
}

fn light_switch(cv: &mut Canvas) {
    cv.rect(0.3, 0.4, 0.319, 0.43, |_, _, u, v, _| {
        let edge = if u < 0.1 || v < 0.1 {
            1.05
        } else if u > 0.9 || v > 0.9 {
            0.8
        } else {
            0.97
        };
        mul([235.0, 232.0, 225.0], edge)
    });
}

fn lounge_furniture(cv: &mut Canvas, rng: &mut SplitMix64, seed: u64) {
    let s = cv.h as f64;
    // Window on the left: sky, clouds, cross bars.
    cv.rect(0.06, 0.1, 0.32, 0.52, |_, _, u, v, _| {
        let e = u.min(1.0 - u).min(v.min(1.0 - v));
        mul([240.0, 240.0, 236.0], 0.85 + 0.15 * (e * 20.0).min(1.0))
    });
    cv.rect(0.075, 0.125, 0.305, 0.495, |x, y, u, v, _| {
        if (u - 0.5).abs() < 0.02 || (v - 0.5).abs() < 0.015 {
            [235.0, 235.0, 230.0]
        } else {
            let cloud = fbm(seed ^ 41, x as f64 / s * 8.0, y as f64 / s * 14.0, 4);
            let sky = lerp([110.0, 160.0, 225.0], [190.0, 215.0, 240.0], v);
            lerp(
                sky,
                [245.0, 245.0, 248.0],
                ((cloud - 0.55) * 3.0).clamp(0.0, 1.0),
            )
        }
    });
    // Sofa on the right: backrest, seat cushions, armrests, feet.
    let fabric: C = [150.0, 80.0, 60.0];
    let tex = |x: usize, y: usize| {
        0.85 + 0.2 * value_noise(seed ^ 43, x as f64 / s * 90.0, y as f64 / s * 90.0)
    };
    cv.rect(0.68, 0.43, 0.97, 0.57, |x, y, u, v, _| {
        let seam = if ((u * 3.0).fract() - 0.5).abs() > 0.47 {
            0.75
        } else {
            1.0
        };
        mul(
            fabric,
            tex(x, y) * seam * (0.8 + 0.15 * (std::f64::consts::PI * v).sin()),
        )
    });
    cv.rect(0.68, 0.56, 0.97, 0.64, |x, y, u, v, _| {
        let seam = if ((u * 3.0).fract() - 0.5).abs() > 0.48 {
            0.7
        } else {
            1.0
        };
        mul(fabric, tex(x, y) * seam * (1.12 - 0.3 * v))
    });
    for (ax0, ax1) in [(0.64, 0.69), (0.96, 1.0)] {
        cv.rect(ax0, 0.5, ax1, 0.66, |x, y, u, v, _| {
            let round = 0.8 + 0.3 * (std::f64::consts::PI * u).sin();
            mul(fabric, tex(x, y) * round * (1.05 - 0.2 * v))
        });
    }
    cv.rect(0.64, 0.66, 1.0, 0.69, |x, y, _, _, _| {
        mul(fabric, 0.55 * tex(x, y))
    });
    for fx in [0.66, 0.97] {
        cv.rect(fx, 0.69, fx + 0.015, 0.715, |_, _, _, _, _| {
            [50.0, 35.0, 25.0]
        });
    }
    // Potted plant below the window.
    cv.rect(0.1, 0.6, 0.18, 0.7, |_, _, u, v, _| {
        let rim = if v < 0.12 { 1.15 } else { 1.0 };
        mul(
            [170.0, 95.0, 60.0],
            rim * (0.7 + 0.4 * (std::f64::consts::PI * u).sin()),
        )
    });
    for _ in 0..45 {
        let cx = rng.range(0.07, 0.21);
        let cy = rng.range(0.42, 0.6);
        let r = rng.range(0.012, 0.028);
        let g: C = [
            rng.range(30.0, 70.0),
            rng.range(100.0, 150.0),
            rng.range(30.0, 60.0),
        ];
        cv.rect(cx - r, cy - r, cx + r, cy + r, |_, _, u, v, old| {
            let d = (u - 0.5).powi(2) + (v - 0.5).powi(2);
            if d < 0.2 {
                mul(g, 1.1 - d * 1.5)
            } else {
                old
            }
        });
    }
    // A small framed poster above the sofa.
    cv.rect(0.72, 0.14, 0.9, 0.32, |_, _, _, _, _| [40.0, 40.0, 45.0]);
    cv.rect(0.73, 0.155, 0.89, 0.305, |x, y, u, v, _| {
        let n = fbm(seed ^ 47, x as f64 / s * 20.0, y as f64 / s * 20.0, 3);
        lerp(
            [230.0, 190.0, 90.0],
            [200.0, 70.0, 90.0],
            (u * 0.6 + v * 0.4 + 0.3 * n).clamp(0.0, 1.0),
        )
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rooms_are_textured_and_deterministic() {
        for style in [RoomStyle::Studio, RoomStyle::Lounge] {
            let a = render_room(160, 120, 3, style);
            let b = render_room(160, 120, 3, style);
            assert_eq!(a, b);
            // Not flat: many distinct colours and a real spread.
            let mut vals: Vec<u32> = a
                .pixels()
                .map(|p| p.0[0] as u32 * 65536 + p.0[1] as u32 * 256 + p.0[2] as u32)
                .collect();
            vals.sort_unstable();
            vals.dedup();
            assert!(vals.len() > 1000, "{style:?}: {} colours", vals.len());
        }
        assert_ne!(
            render_room(64, 48, 1, RoomStyle::Studio),
            render_room(64, 48, 1, RoomStyle::Lounge)
        );
        assert_eq!(render_room(0, 5, 1, RoomStyle::Studio).dimensions(), (0, 5));
    }

    #[test]
    fn photo_backdrop_covers_the_frame_or_falls_back() {
        // Missing file: the fallback room.
        let missing = Backdrop::Photo {
            path: "/nonexistent/dtm-backdrop.png".into(),
        };
        assert_eq!(
            backdrop_image(&missing, 64, 48, 3, RoomStyle::Studio),
            render_room(64, 48, 3, RoomStyle::Studio)
        );
        assert_eq!(
            backdrop_image(&Backdrop::Lounge, 64, 48, 3, RoomStyle::Studio),
            render_room(64, 48, 3, RoomStyle::Lounge)
        );
        // A 40 × 20 photo, red left half and blue right half, into a 64 × 48 frame:
        // scaled ×2.4 to 96 × 48, then 16 columns cropped on each side.
        let photo = image::RgbImage::from_fn(40, 20, |x, _| {
            if x < 20 {
                image::Rgb([220, 20, 20])
            } else {
                image::Rgb([20, 20, 220])
            }
        });
        let path =
            std::env::temp_dir().join(format!("dtm-backdrop-test-{}.png", std::process::id()));
        photo.save(&path).unwrap();
        let b = Backdrop::Photo {
            path: path.to_string_lossy().into_owned(),
        };
        let img = backdrop_image(&b, 64, 48, 3, RoomStyle::Studio);
        let _ = std::fs::remove_file(&path);
        assert_eq!(img.dimensions(), (64, 48));
        for (x, _, p) in img.enumerate_pixels() {
            let [r, g, bl] = p.0;
            assert!(g < 40, "not from the photo at x = {x}: {:?}", p.0);
            if x < 30 {
                assert!(r > 200 && bl < 40, "x = {x}: {:?}", p.0);
            } else if x > 33 {
                assert!(bl > 200 && r < 40, "x = {x}: {:?}", p.0);
            }
        }
    }
}
