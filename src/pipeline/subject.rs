//! The subject: a still image and its silhouette (alpha channel or a separate mask).

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbaImage};

use crate::segment::cleanup::BitMask;
use crate::segment::label::Labeler;
use crate::segment::{Silhouette, SilhouetteConfig};

/// The subject still, its matte and its silhouette.
#[derive(Clone, Debug)]
pub struct Subject {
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
    /// The mask has several separate parts.
    #[error("{path}: the subject's silhouette has {count} separate parts; it must be one person in one piece")]
    Disjoint {
        /// The file holding the silhouette.
        path: PathBuf,
        /// Number of significant parts.
        count: usize,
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
    let count = significant_parts(&matte);
    if count == 0 {
        return Err(SubjectError::Empty(from.to_path_buf()));
    }
    if count > 1 {
        return Err(SubjectError::Disjoint {
            path: from.to_path_buf(),
            count,
        });
    }
    let silhouette = Silhouette::from_mask(&matte, cfg)
        .ok_or_else(|| SubjectError::TooSmall(from.to_path_buf()))?;
    let mut rgba = img.to_rgba8();
    for (p, m) in rgba.pixels_mut().zip(silhouette.mask.pixels()) {
        p.0[3] = m.0[0];
    }
    Ok(Subject {
        image: rgba,
        silhouette,
    })
}

/// Parts of the mask larger than 2% of the largest (specks are ignored).
fn significant_parts(mask: &GrayImage) -> usize {
    let (w, h) = mask.dimensions();
    let mut bits = BitMask::new(w, h);
    bits.from_gray_into(mask.as_raw(), w, h);
    let mut l = Labeler::default();
    l.label(&bits, 0, w, 0, h, false, true);
    let Some((_, largest)) = l.largest() else {
        return 0;
    };
    l.area
        .iter()
        .filter(|&&a| a > 0 && u64::from(a) * 50 >= u64::from(largest))
        .count()
}
