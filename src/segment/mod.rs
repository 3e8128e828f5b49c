//! The performer's silhouette (paper 2.1): a per-pixel adaptive mixture-of-Gaussians
//! background model, mask clean-up, the largest component with its holes filled, and
//! its outer contour. Plain library: no threads, no I/O.
//!
//! INTERFACE CONTRACT (used by the pipeline stage `background` and by `dtm`):
//! - [`Segmenter::new`]`(&BackgroundConfig, &SilhouetteConfig, width, height)`
//! - [`Segmenter::process`]`(&mut self, &RgbImage) -> Segmentation` (one call per frame)
//! - [`Segmenter::relearn`]`(&mut self)`: forget the background, learn it again.
//! - [`Silhouette::from_mask`]`(&GrayImage, &SilhouetteConfig) -> Option<Silhouette>`

use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

use crate::config::{Checker, Validate};

/// Parameters of the background model (`[background]`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BackgroundConfig {}

impl Validate for BackgroundConfig {
    fn validate(&self, _section: &str, _c: &mut Checker) {}
}

/// Parameters of mask clean-up and contour extraction (`[silhouette]`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SilhouetteConfig {}

impl Validate for SilhouetteConfig {
    fn validate(&self, _section: &str, _c: &mut Checker) {}
}

/// The performer's silhouette in one frame: one simple region without holes.
#[derive(Clone, Debug, PartialEq)]
pub struct Silhouette {
    /// 255 inside the silhouette, 0 elsewhere; the frame's size.
    pub mask: GrayImage,
    /// The outer boundary: the region's own boundary pixels as `[x, y]`, 8-connected,
    /// ordered, closed (the last is a neighbour of the first, the first is not
    /// repeated), starting at the topmost, then leftmost pixel, clockwise on screen
    /// (x right, y down).
    pub contour: Vec<[i32; 2]>,
    /// Number of pixels inside.
    pub area: u32,
    /// Bounding box `[x0, y0, x1, y1]`, inclusive.
    pub bbox: [u32; 4],
}

/// One frame's segmentation.
#[derive(Clone, Debug)]
pub struct Segmentation {
    /// The raw foreground mask (255 = foreground) before clean-up.
    pub foreground: GrayImage,
    /// The silhouette, or `None` when no performer is in view.
    pub silhouette: Option<Silhouette>,
    /// True while the model is still learning the empty scene.
    pub learning: bool,
}

/// Background model + silhouette extraction, frame after frame.
#[derive(Debug)]
pub struct Segmenter {
    width: u32,
    height: u32,
}

impl Segmenter {
    /// A segmenter for frames of `width × height`.
    pub fn new(_bg: &BackgroundConfig, _sil: &SilhouetteConfig, width: u32, height: u32) -> Self {
        Self { width, height }
    }

    /// Frame size this segmenter expects.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Processes one frame (placeholder until the model lands).
    pub fn process(&mut self, frame: &RgbImage) -> Segmentation {
        Segmentation {
            foreground: GrayImage::new(frame.width(), frame.height()),
            silhouette: None,
            learning: true,
        }
    }

    /// Forgets the background and learns it again from the next frames.
    pub fn relearn(&mut self) {}
}
