//! The subject: a still image and its silhouette (alpha channel or a separate mask).

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbaImage};

use crate::segment::cleanup::BitMask;
use crate::segment::label::Labeler;
use crate::segment::{Silhouette, SilhouetteConfig};

/// The subject still, its matte and its silhouette.
#[derive(Clone, Debug)]
pub struct Subject {
    /// What was found odd but accepted (extra parts of the mask dropped), for the
    /// caller to show.
    pub warnings: Vec<String>,
    /// The still; its alpha is the subject's matte (255 inside).
    pub image: RgbaImage,
    /// The silhouette (one simple region, holes filled).
    pub silhouette: Silhouette,
}

/// Why a subject cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SubjectError {
    /// The file could not be read as an image.
    #[error("{path}: cannot read the subject image")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: image::ImageError,
    },
    /// No alpha and no mask.
    #[error("{0}: the subject has no silhouette: give an image with an alpha channel, or --subject-mask")]
    NoSilhouette(PathBuf),
    /// The mask is empty.
    #[error("{0}: the subject's silhouette is empty")]
    Empty(PathBuf),
    /// The mask's size differs from the image's.
    #[error("{path}: the mask is {mask:?} but the subject image is {image:?}")]
    MaskSize {
        /// The mask file.
        path: PathBuf,
        /// Mask size.
        mask: (u32, u32),
        /// Image size.
        image: (u32, u32),
    },
    /// The mask has two or more large separate parts (the second at least half the
    /// largest): which one is the subject cannot be told.
    #[error("{path}: the subject's silhouette has {count} large separate parts ({first}; {second}); the mask must show one person: erase the other part(s)")]
    Disjoint {
        /// The file holding the silhouette.
        path: PathBuf,
        /// Number of parts at least half the largest's size.
        count: usize,
        /// The largest part: size and position.
        first: String,
        /// The second largest part: size and position.
        second: String,
    },
    /// The mask covers the background rather than the subject.
    #[error("{path}: the mask looks inverted ({why}); white must be the subject: invert the mask")]
    Inverted {
        /// The file holding the silhouette.
        path: PathBuf,
        /// What gives it away.
        why: String,
    },
    /// Too small to triangulate.
    #[error("{0}: the subject's silhouette is too small")]
    TooSmall(PathBuf),
    /// Larger than an output frame may be.
    #[error("{path}: the subject image is {size:?} pixels; at most {MAX_SUBJECT_SIDE} per side and {MAX_SUBJECT_PIXELS} pixels in all (8K UHD) are supported: scale it down")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size as its header states it.
        size: (u32, u32),
    },
}

/// Largest subject side, pixels: the output has the still's size, and H.264's highest
/// level (6.2) stops at 8192 × 4320.
pub const MAX_SUBJECT_SIDE: u32 = 8192;

/// Largest subject area, pixels (8192 × 4320).
pub const MAX_SUBJECT_PIXELS: u64 = 8192 * 4320;

/// Reads an image; its size is checked from the header first, so that a huge (or
/// lying) header is refused before anything is decoded.
fn read(path: &Path) -> Result<image::DynamicImage, SubjectError> {
    let err = |source| SubjectError::Read {
        path: path.to_path_buf(),
        source,
    };
    let reader = image::ImageReader::open(path)
        .map_err(|e| err(image::ImageError::IoError(e)))?
        .with_guessed_format()
        .map_err(|e| err(image::ImageError::IoError(e)))?;
    let (w, h) = reader.into_dimensions().map_err(err)?;
    if w > MAX_SUBJECT_SIDE
        || h > MAX_SUBJECT_SIDE
        || u64::from(w) * u64::from(h) > MAX_SUBJECT_PIXELS
    {
        return Err(SubjectError::TooLarge {
            path: path.to_path_buf(),
            size: (w, h),
        });
    }
    // The default allocation limit (512 MiB) holds the largest accepted image at 16
    // bits per channel with alpha (283 MB).
    image::ImageReader::open(path)
        .map_err(|e| err(image::ImageError::IoError(e)))?
        .with_guessed_format()
        .map_err(|e| err(image::ImageError::IoError(e)))?
        .decode()
        .map_err(err)
}

/// Loads the subject from `image` (its alpha is the silhouette) or from `image` plus
/// `mask` (white = subject). Any image size; grey, 16-bit and palette images are
/// converted.
pub fn load_subject(
    image: &Path,
    mask: Option<&Path>,
    cfg: &SilhouetteConfig,
) -> Result<Subject, SubjectError> {
    let img = read(image)?;
    let (matte, from): (GrayImage, &Path) = match mask {
        Some(m) => {
            let mk = read(m)?;
            if mk.width() != img.width() || mk.height() != img.height() {
                return Err(SubjectError::MaskSize {
                    path: m.to_path_buf(),
                    mask: (mk.width(), mk.height()),
                    image: (img.width(), img.height()),
                });
            }
            let g = if mk.color().has_alpha()
                && !mk.color().has_color()
                && mk.to_luma8().pixels().all(|p| p.0[0] == 0)
            {
                // A grey+alpha mask drawn as alpha only. (Converted once: converting
                // per pixel made this quadratic in the image size.)
                let la = mk.to_luma_alpha8();
                GrayImage::from_fn(mk.width(), mk.height(), |x, y| {
                    image::Luma([la.get_pixel(x, y).0[1]])
                })
            } else {
                mk.to_luma8()
            };
            (
                GrayImage::from_fn(g.width(), g.height(), |x, y| {
                    image::Luma([if g.get_pixel(x, y).0[0] >= 128 {
                        255
                    } else {
                        0
                    }])
                }),
                m,
            )
        }
        None => {
            if !img.color().has_alpha() {
                return Err(SubjectError::NoSilhouette(image.to_path_buf()));
            }
            let rgba = img.to_rgba8();
            let g = GrayImage::from_fn(rgba.width(), rgba.height(), |x, y| {
                image::Luma([if rgba.get_pixel(x, y).0[3] >= 128 {
                    255
                } else {
                    0
                }])
            });
            if g.pixels().all(|p| p.0[0] == 255) {
                // Fully opaque: the alpha carries no silhouette.
                return Err(SubjectError::NoSilhouette(image.to_path_buf()));
            }
            (g, image)
        }
    };
    let (w, h) = matte.dimensions();
    let parts = parts(&matte);
    let Some(largest) = parts.first() else {
        return Err(SubjectError::Empty(from.to_path_buf()));
    };
    if let Some(why) = inverted(largest, w, h) {
        return Err(SubjectError::Inverted {
            path: from.to_path_buf(),
            why,
        });
    }
    if let Some(second) = parts.get(1).filter(|p| 2 * p.area >= largest.area) {
        return Err(SubjectError::Disjoint {
            path: from.to_path_buf(),
            count: parts.iter().filter(|p| 2 * p.area >= largest.area).count(),
            first: largest.to_string(),
            second: second.to_string(),
        });
    }
    let mut warnings = Vec::new();
    if parts.len() > 1 {
        let listed: Vec<String> = parts[1..].iter().take(5).map(Part::to_string).collect();
        let more = parts.len().saturating_sub(6);
        warnings.push(format!(
            "{}: the subject's mask has {} parts; keeping the largest ({largest}) and dropping {}{}",
            from.display(),
            parts.len(),
            listed.join(", "),
            if more > 0 { format!(" and {more} more") } else { String::new() }
        ));
    }
    let silhouette = Silhouette::from_mask(&matte, cfg)
        .ok_or_else(|| SubjectError::TooSmall(from.to_path_buf()))?;
    let mut rgba = img.to_rgba8();
    for (p, m) in rgba.pixels_mut().zip(silhouette.mask.pixels()) {
        p.0[3] = m.0[0];
    }
    Ok(Subject {
        warnings,
        image: rgba,
        silhouette,
    })
}

/// A connected part of the subject's mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Part {
    area: u32,
    /// Inclusive bounding box `[x0, y0, x1, y1]`.
    bbox: [u32; 4],
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [x0, y0, x1, y1] = self.bbox;
        write!(f, "{} px at x {x0}–{x1}, y {y0}–{y1}", self.area)
    }
}

/// The mask's 8-connected parts of at least 16 pixels, largest first.
fn parts(mask: &GrayImage) -> Vec<Part> {
    let (w, h) = mask.dimensions();
    let mut bits = BitMask::new(w, h);
    bits.from_gray_into(mask.as_raw(), w, h);
    let mut l = Labeler::default();
    l.label(&bits, 0, w, 0, h, false, true);
    let mut boxes = vec![[u32::MAX, u32::MAX, 0, 0]; l.runs.len()];
    for (r, &p) in l.runs.iter().zip(&l.parent) {
        let b = &mut boxes[p as usize];
        *b = [
            b[0].min(r.x0),
            b[1].min(r.y),
            b[2].max(r.x1 - 1),
            b[3].max(r.y),
        ];
    }
    let mut out: Vec<Part> = l
        .area
        .iter()
        .zip(&boxes)
        .filter(|(&a, _)| a >= 16)
        .map(|(&area, &bbox)| Part { area, bbox })
        .collect();
    out.sort_by(|a, b| b.area.cmp(&a.area));
    out
}

/// Why the largest part looks like the background rather than a person, if it does:
/// it covers most of the picture, or it touches all four borders.
fn inverted(largest: &Part, w: u32, h: u32) -> Option<String> {
    let share = f64::from(largest.area) / (f64::from(w) * f64::from(h)).max(1.0);
    let [x0, y0, x1, y1] = largest.bbox;
    if share > 0.75 {
        Some(format!("it covers {:.0} % of the picture", 100.0 * share))
    } else if x0 == 0 && y0 == 0 && x1 + 1 == w && y1 + 1 == h && w > 2 && h > 2 {
        Some("it touches all four borders".into())
    } else {
        None
    }
}
