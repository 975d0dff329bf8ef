//! Checkerboard targets: the article's detector and tracker (§3.1, [`Method::Article`]) and the
//! project's refined one ([`Method::Refined`]).
//!
//! **Article** (§3.1, as written). In a coarse `51 × 51` ROI around the user's initial centre:
//! 1. Otsu threshold of the gray ROI; pixels brighter than it ("white") are foreground;
//!    8-connected foreground components under 10 px are removed.
//! 2. Sobel edges of the binary image (pixels with a non-zero Sobel gradient).
//! 3. The bounding box of the edge points, expanded by 1.1 about the mean of the edge points
//!    (each side `s ↦ m + 1.1 (s − m)`), is the refined ROI.
//! 4. Harris-Stephens response (Eq. 1-2, Sobel gradients, `3 × 3` box window, `k = 0.04`) on
//!    the gray ROI; `3 × 3` non-maximum suppression; the `N` strongest maxima inside the
//!    refined ROI; each moved by the quadratic step of Eq. (3).
//!
//! *Reading of Eq. (3).* The article writes `(u, v) = (u0, v0) − [Ixx Ixy; Ixy Iyy]⁻¹ [Ix Iy]ᵀ`
//! with "`Ix`, `Iy` the spatial gradients at `(u0, v0)`, and `Ixx`, `Iyy`, `Ixy` the
//! derivatives of the spatial gradients": literally a Newton step to the stationary point of the
//! *intensity* surface, which at an X-junction is its saddle point. [`SubpixelSurface::Intensity`]
//! implements that reading (Sobel/8 gradients, Sobel/8 of those for the second derivatives); its
//! reference \[39\] (quadratic interpolation of the Harris detector) can also be read as the same
//! step on the *response* `Γ`, which [`SubpixelSurface::Response`] implements with central
//! differences. The default is the literal reading. A step longer than one pixel on an axis (a
//! non-saddle neighbourhood, e.g. a corner against the background) keeps the integer position.
//!
//! The centre is the mean of the corners. Tracking: pyramidal KLT ([`super::klt`]) of the corners
//! frame to frame; the centre of a frame is the mean of the corners tracked in it.
//!
//! *Corners KLT drops.* The article does not say what happens to a corner the tracker loses
//! (its status false, or a failed forward-backward check); it reports every target over every
//! test. Read strictly (`recover_corners = false`), the centre is the mean of whichever corners
//! survive, so it jumps by `(p − c) / (m − 1)` each time one of `m` corners is dropped (up to a
//! fifth of a tile for 9 or 16 corners), and a board whose corners are dropped one by
//! one (occlusion, glare, a corner sliding along an edge) is lost in the end. By default
//! (`recover_corners = true`) the centre
//! moves by the mean displacement of the corners tracked in both frames — the same value
//! while no corner is dropped, since the reference centre is the corners' mean — and after a
//! drop the article's detector (steps 1-4) is run again in a coarse ROI at the current centre
//! each frame, and a detected corner within `recover_radius_px` of where a dropped corner is
//! predicted (the centre plus that corner's offset when it was dropped) takes its place.
//!
//! **Refined** (the project's own). The article's steps 1-4 give the starting corners; then
//! - each corner is moved to the centre of *point symmetry* of the image around it: a checkerboard
//!   is symmetric under `d ↦ −d` about each of its X-junctions (opposite tiles have the same
//!   colour, and the symmetric lattice maps onto itself), under any affine view, any symmetric
//!   blur (lens, pixel box) and any monotone tone curve (gamma). The corner `c` minimises
//!   `Σ w(d) (I(c + d) − I(c − d))²` over integer offsets `d` in a disk of 0.8 tile (Gauss-Newton,
//!   bicubic samples: `c + d` and `c − d` fall at mirrored phases between pixels, where
//!   bilinear interpolation errors cancel only to second order and leave ~0.01 px);
//! - the `k × k` interior corners (`N = k²`) are put on their lattice (orientation from the
//!   fourth-harmonic gradient direction, rows and columns by rank) and a homography from lattice
//!   indices to pixels is fitted to all of them (normalised DLT); corners are reported on the
//!   fitted lattice and the centre is the lattice centre `H((k − 1)/2, (k − 1)/2)`;
//! - point symmetry does not make a checkerboard (a plain square, a blob are symmetric too): in
//!   the reference frame the fitted lattice must show tile contrast around its junctions, the two
//!   diagonal tile pairs differing by at least [`CheckerboardOptions::min_saddle_contrast`] of the
//!   window's contrast (`saddle_contrast`), or the board is not found;
//! - in every later frame KLT only predicts (the median displacement of the tracked corners), and
//!   the corners are measured again by symmetry and the lattice refitted: each frame is an
//!   absolute measurement, so error does not accumulate along the sequence;
//! - a board whose edges are sharp (its lattice lines' blur, fitted in the reference frame, under
//!   [`CheckerboardOptions::line_fit_max_sigma_px`]) is measured from its lattice lines instead,
//!   each fitted with a model of the pixel integral ([`super::edges`]): the interpolation of the
//!   symmetry fit cannot undo the aliasing of unblurred one-pixel edges (0.0185 px on the
//!   box-filtered Mitsuba frames, 0.0069 px from the lines), while on blurred frames the
//!   symmetry centres are within 0.005 px and are kept.
//!
//! **Lost targets.** A target whose window leaves the frame, whose contrast falls below
//! [`CheckerboardOptions::min_contrast`], whose tracked corners fall under
//! [`CheckerboardOptions::min_tracked_fraction`] or whose lattice fit fails is `Lost` from that
//! frame on: NaN positions and a warning, never a frozen or extrapolated value. In every later
//! frame it is searched for again, centred where other targets' motion puts it (the analysis
//! gives that) or at its last tracked centre, and re-acquired (`Reacquired`, then `Tracked`) when
//! it is found as it was last seen ([`CheckerboardTracker::track_predicted`]): a black or dropped
//! frame, a brief occlusion or a failed frame does not lose it for the rest of the video.

use nalgebra::Matrix3;

use super::Method;
use super::klt::KltOptions;
use crate::geometry::Point2;
use crate::imgproc::ImageF32;

mod article;
mod homography;
mod refined;
mod symmetry;
mod tracker;

pub use article::detect_article;
pub use homography::{apply_homography, fit_homography};
pub use refined::detect_refined;
pub use tracker::{CheckerboardFrame, CheckerboardTracker};

/// Which surface the quadratic sub-pixel step of Eq. (3) is taken on (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SubpixelSurface {
    /// The gray intensity (the article's symbols read literally): its saddle point.
    #[default]
    Intensity,
    /// The Harris response `Γ`: its maximum.
    Response,
}

/// How the Harris response of step 4 is computed. The article gives "a 3 x 3 window" and
/// `k = 0.04`; its steps map one to one onto MATLAB's functions (`rgb2gray`, Otsu's
/// `graythresh`, `bwareaopen`, Sobel `edge`, `detectHarrisFeatures`, `vision.PointTracker`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HarrisStyle {
    /// MATLAB's `detectHarrisFeatures` with `FilterSize = 3`: central-difference gradients and
    /// a 3 x 3 Gaussian window of σ = 1.
    #[default]
    Matlab,
    /// OpenCV's `cornerHarris(blockSize = 3, ksize = 3)`: Sobel gradients, 3 x 3 box window.
    /// On sharp (box-filtered) X-junctions the Sobel smoothing cancels the gradients at the
    /// junction itself, and the response peaks about a pixel away from it.
    OpenCv,
}

/// Options of the checkerboard detector and tracker. The defaults are the article's values.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckerboardOptions {
    /// Which method.
    pub method: Method,
    /// Side of the coarse ROI around the initial centre, pixels (odd; article: 51).
    pub roi_size: usize,
    /// Foreground components smaller than this are removed (article: 10 px).
    pub min_component_px: usize,
    /// Expansion of the edge bounding box about the edge points' mean (article: 1.1).
    pub roi_expansion: f64,
    /// Harris `k` (article: 0.04).
    pub harris_k: f32,
    /// Harris window side (article: 3).
    pub harris_block: usize,
    /// Harris maxima below this fraction of the strongest one in the refined ROI are no corners
    /// (MATLAB's `detectHarrisFeatures` `MinQuality`, default 0.01). Without it the flat,
    /// noise-free parts of a frame have no maxima while every noisy frame has thousands.
    pub harris_min_quality: f32,
    /// Gradient and window conventions of the Harris response.
    pub harris_style: HarrisStyle,
    /// Surface of the Eq. (3) step.
    pub subpixel: SubpixelSurface,
    /// KLT options: OpenCV's (21 x 21 window, forward-backward check), with the pyramid depth
    /// of the article's tool: the article ran MATLAB R2023b's Computer Vision Toolbox (§5), whose
    /// point tracker defaults to `NumPyramidLevels = 3`, the frame and two coarser levels
    /// (OpenCV's `maxLevel` 3 is one more).
    pub klt: KltOptions,
    /// Least number of pixels read around the corners' bounding box in every frame; the
    /// article's tracker reads at least `(window / 2 + 2) · 2^levels` (see
    /// [`CheckerboardOptions::read_margin`]).
    pub crop_margin: usize,
    /// Fewer tracked corners than this fraction of `N` loses the target.
    pub min_tracked_fraction: f64,
    /// Article: keep the centre continuous when KLT drops corners and re-detect dropped ones
    /// (see the module docs, "Corners KLT drops"). `false` is the strictest reading of §3.1: the
    /// centre is the mean of whichever corners survive and a dropped corner never returns.
    pub recover_corners: bool,
    /// Article, with `recover_corners`: a re-detected corner takes a dropped corner's place only
    /// within this distance (pixels) of where that corner is predicted (its offset from the
    /// centre when it was dropped), and only when no tracked corner is as close to it.
    pub recover_radius_px: f64,
    /// Smallest contrast (95th minus 5th percentile of the target window, gray in `[0, 1]`)
    /// at which a target is measured (default 20 / 255, i.e. 20 8-bit levels).
    pub min_contrast: f32,
    /// Refined: Gaussian smoothing (σ, pixels) before the symmetry fit; symmetric, so it keeps
    /// the centre of symmetry and only reduces noise and aliasing.
    pub symmetry_sigma: f64,
    /// Refined: symmetry disk radius as a fraction of the tile side.
    pub symmetry_radius_tiles: f64,
    /// Refined: largest RMS residual of the lattice fit (pixels) before the target is lost.
    pub max_lattice_residual_px: f64,
    /// Refined: the reference template is searched this far (pixels, each axis) around the
    /// previous frame's position.
    pub search_radius_px: usize,
    /// Refined: largest RMS difference between the reference template and the best match, as a
    /// fraction of the template's contrast, before the target is lost (occlusion, damage).
    pub max_template_residual: f32,
    /// Refined: measure a board from its lattice lines, each fitted to the pixels along it with
    /// the pixel-integral model of [`super::edges`] (the centre from the lattice of their
    /// intersections), when the lines' blur fitted in the reference frame is under this many
    /// pixels: sharp, aliased edges, on which the symmetry fit's interpolation is biased (the
    /// Mitsuba frames: 0.0185 px RMS by symmetry, 0.007 px by lines). Decided once per board;
    /// a frame whose lines cannot be fitted falls back to the symmetry centres. `None` never
    /// fits lines; `Some(f64::INFINITY)` always does. Default 0.35 px: our renderer's default
    /// optics (σ = 0.52 px) keep the symmetry fit, which is within 0.005 px there.
    pub line_fit_max_sigma_px: Option<f64>,
    /// Refined: least saddle contrast of a detected board, as a fraction of its window's
    /// contrast (`saddle_contrast`): the point-symmetry fit alone also settles on the centre
    /// of a plain square or a blob, which is symmetric but no checkerboard junction.
    pub min_saddle_contrast: f64,
}

impl CheckerboardOptions {
    /// Pixels read around the corners' bounding box: `crop_margin`, and at least enough that the
    /// KLT window at the coarsest level sees the frame rather than the crop's replicated border
    /// (`(window / 2 + 2) · 2^levels`: 48 px for the default 21 x 21 window and 2 levels). The crop
    /// is an optimisation (only these pixels are read, or rendered); it must not change what KLT
    /// finds, and a tighter crop made KLT lose small boards whole.
    pub fn read_margin(&self) -> usize {
        self.crop_margin
            .max((self.klt.window / 2 + 2) << self.klt.levels)
    }
}

impl Default for CheckerboardOptions {
    fn default() -> Self {
        CheckerboardOptions {
            method: Method::Article,
            roi_size: 51,
            min_component_px: 10,
            roi_expansion: 1.1,
            harris_k: 0.04,
            harris_block: 3,
            harris_min_quality: 0.01,
            harris_style: HarrisStyle::default(),
            subpixel: SubpixelSurface::default(),
            klt: KltOptions {
                levels: 2,
                ..KltOptions::default()
            },
            crop_margin: 40,
            min_tracked_fraction: 0.5,
            recover_corners: true,
            recover_radius_px: 1.5,
            min_contrast: 20.0 / 255.0,
            symmetry_sigma: 1.0,
            symmetry_radius_tiles: 0.8,
            max_lattice_residual_px: 0.3,
            search_radius_px: 12,
            max_template_residual: 0.25,
            line_fit_max_sigma_px: Some(0.35),
            min_saddle_contrast: 0.25,
        }
    }
}

/// Errors of the detector (the first frame).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckerboardError {
    /// The coarse ROI is not inside the frame.
    #[error("ROI centred at ({x:.1}, {y:.1}) is not inside the {width} x {height} frame")]
    RoiOutOfFrame {
        /// Centre column.
        x: f64,
        /// Centre row.
        y: f64,
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
    },
    /// The ROI has too little contrast.
    #[error("ROI contrast {contrast:.1} is below the minimum {minimum:.1}")]
    LowContrast {
        /// Measured (8-bit units).
        contrast: f32,
        /// Required.
        minimum: f32,
    },
    /// Fewer corners than asked for.
    #[error("{found} corners found, {required} required")]
    TooFewCorners {
        /// Asked for.
        required: usize,
        /// Found.
        found: usize,
    },
    /// Refined: the fitted junctions are no checkerboard saddles (a plain square, a blob).
    #[error(
        "no checkerboard junction: saddle contrast {ratio:.2} of the window's contrast, at least {minimum:.2} required"
    )]
    NotASaddle {
        /// `saddle_contrast` of the detection.
        ratio: f64,
        /// Required.
        minimum: f64,
    },
    /// The refined method needs a square `k × k` lattice of interior corners.
    #[error("the refined method needs N = k^2 interior corners, got N = {n_corners}")]
    NotASquareLattice {
        /// The N given.
        n_corners: usize,
    },
    /// Two of the symmetry fits converged onto the same junction (a degenerate lattice, which a
    /// homography can still fit closely).
    #[error("corners {first} and {second} of the lattice coincide ({distance_px:.2} px apart)")]
    CoincidentCorners {
        /// Index of the earlier corner (row-major over the lattice).
        first: usize,
        /// Index of the later corner.
        second: usize,
        /// Their distance, pixels.
        distance_px: f64,
    },
    /// The lattice fit failed or its residual is too large.
    #[error("lattice fit residual {residual_px:.3} px exceeds {limit_px:.3} px")]
    LatticeFit {
        /// RMS residual (NaN when the fit failed).
        residual_px: f64,
        /// Limit.
        limit_px: f64,
    },
}

/// An axis-aligned rectangle in frame pixels (`x0 ≤ x ≤ x1`, `y0 ≤ y ≤ y1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Left.
    pub x0: f64,
    /// Top.
    pub y0: f64,
    /// Right.
    pub x1: f64,
    /// Bottom.
    pub y1: f64,
}

/// The corner lattice of a refined detection.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    /// Interior corners per side.
    pub k: usize,
    /// Lattice indices `(column, row)` of each reported corner.
    pub indices: Vec<(usize, usize)>,
    /// Homography from lattice indices `(column, row)` to frame pixels (for `k = 1` the
    /// translation to the single corner).
    pub homography: Matrix3<f64>,
    /// RMS distance of the measured corners from the fitted lattice, pixels.
    pub residual_px: f64,
    /// The blur of the lattice lines fitted in the reference frame, pixels, when the board is
    /// measured from its lines (`CheckerboardOptions::line_fit_max_sigma_px`); `None`: from the
    /// symmetry centres alone.
    pub line_blur_px: Option<f64>,
}

/// A detection in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckerboardDetection {
    /// The corners, frame pixels (article: strongest first; refined: lattice order).
    pub corners: Vec<Point2>,
    /// Harris response of each corner's integer maximum (article: strongest first; refined:
    /// of the candidate chosen for each lattice cell, NaN for a cell predicted by the lattice).
    pub responses: Vec<f32>,
    /// The target centre.
    pub centre: Point2,
    /// The coarse ROI.
    pub roi: Rect,
    /// The refined ROI of step 3.
    pub refined_roi: Rect,
    /// Otsu level of step 1.
    pub otsu_threshold: f32,
    /// Refined method only.
    pub lattice: Option<Lattice>,
    /// Tile side in pixels estimated from the corners (refined method; NaN for the article's).
    pub tile_px: f64,
}

/// Contrast of a window: the range (max − min) of its 3 x 3 box means, 8-bit units (the box
/// mean keeps single noisy pixels from counting as contrast).
pub fn contrast(img: &ImageF32) -> f32 {
    contrast_in(img, 0, 0, img.width(), img.height())
}

/// [`contrast`] of the `w x h` region of `img` at `(x0, y0)` (inside it), without copying it.
fn contrast_in(img: &ImageF32, x0: usize, y0: usize, w: usize, h: usize) -> f32 {
    if w < 3 || h < 3 {
        return 0.0;
    }
    // Horizontal 3-sums of every row, then vertical sums of three of them.
    let mut hs = vec![0.0f32; w * h];
    for y in 0..h {
        let r = &img.row(y0 + y)[x0..x0 + w];
        let o = &mut hs[y * w..(y + 1) * w];
        for x in 1..w - 1 {
            o[x] = r[x - 1] + r[x] + r[x + 1];
        }
    }
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    for y in 1..h - 1 {
        let (a, b, c) = (
            &hs[(y - 1) * w..y * w],
            &hs[y * w..(y + 1) * w],
            &hs[(y + 1) * w..(y + 2) * w],
        );
        for x in 1..w - 1 {
            let m = (a[x] + b[x] + c[x]) / 9.0;
            lo = lo.min(m);
            hi = hi.max(m);
        }
    }
    hi - lo
}

/// `img` with every value multiplied by `s`.
fn scaled(img: &ImageF32, s: f32) -> ImageF32 {
    let mut o = img.clone();
    o.data_mut().iter_mut().for_each(|v| *v *= s);
    o
}

/// The mean of points (NaN for none).
fn mean(p: &[Point2]) -> Point2 {
    let n = p.len() as f64;
    let (sx, sy) = p.iter().fold((0.0, 0.0), |(a, b), q| (a + q.x, b + q.y));
    Point2::new(sx / n, sy / n)
}
