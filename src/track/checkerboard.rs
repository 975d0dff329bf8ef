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
//! frame on: NaN positions and a warning, never a frozen or extrapolated value.

use nalgebra::{Matrix3, Vector2, Vector3};

use super::klt::{KltOptions, KltPyramid, PointStatus, track_points};
use super::{LostReason, Method, TrackStatus};
use crate::geometry::Point2;
use crate::imgproc::{
    FrameView, ImageF32, binarize, gaussian_blur, gaussian_blur_valid, harris_response,
    harris_response_gaussian, local_maxima_3x3, newton_offset, otsu_threshold,
    quadratic_peak_offset, remove_small_components, sobel,
};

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

/// The article's steps 1-4 on a frame: corners and centre. `n` is the number of corners to
/// keep (16, 9 or 7 for the article's types; any number for a generic board).
pub fn detect_article(
    frame: &dyn FrameView,
    roi_centre: Point2,
    n: usize,
    o: &CheckerboardOptions,
) -> Result<CheckerboardDetection, CheckerboardError> {
    let s = o.roi_size;
    let half = (s / 2) as isize;
    let cx = roi_centre.x.round() as isize;
    let cy = roi_centre.y.round() as isize;
    let (x0, y0) = (cx - half, cy - half);
    if x0 < 0
        || y0 < 0
        || x0 + s as isize > frame.width() as isize
        || y0 + s as isize > frame.height() as isize
    {
        return Err(CheckerboardError::RoiOutOfFrame {
            x: roi_centre.x,
            y: roi_centre.y,
            width: frame.width(),
            height: frame.height(),
        });
    }
    let roi = frame.crop(x0, y0, s, s);
    let c = contrast(&roi);
    if c < o.min_contrast {
        return Err(CheckerboardError::LowContrast {
            contrast: c,
            minimum: o.min_contrast,
        });
    }
    // Step 1.
    let t = otsu_threshold(&roi);
    let mask = remove_small_components(&binarize(&roi, t), s, s, o.min_component_px);
    // Step 2: Sobel of the binary image; edge points have a non-zero gradient.
    let bin =
        ImageF32::from_vec(s, s, mask.iter().map(|&b| b as u8 as f32).collect()).expect("s*s mask");
    let (bx, by) = sobel(&bin);
    // Step 3.
    let (mut mx, mut my, mut count) = (0.0f64, 0.0f64, 0usize);
    let (mut ex0, mut ey0, mut ex1, mut ey1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for yy in 0..s {
        for xx in 0..s {
            if bx.get(xx, yy) != 0.0 || by.get(xx, yy) != 0.0 {
                let (fx, fy) = (xx as f64, yy as f64);
                mx += fx;
                my += fy;
                count += 1;
                ex0 = ex0.min(fx);
                ey0 = ey0.min(fy);
                ex1 = ex1.max(fx);
                ey1 = ey1.max(fy);
            }
        }
    }
    if count == 0 {
        return Err(CheckerboardError::TooFewCorners {
            required: n,
            found: 0,
        });
    }
    let (mx, my) = (mx / count as f64, my / count as f64);
    let e = o.roi_expansion;
    let (rx0, ry0) = (mx + e * (ex0 - mx), my + e * (ey0 - my));
    let (rx1, ry1) = (mx + e * (ex1 - mx), my + e * (ey1 - my));
    // Step 4.
    let resp = match o.harris_style {
        HarrisStyle::Matlab => harris_response_gaussian(&roi, o.harris_block, o.harris_k),
        HarrisStyle::OpenCv => harris_response(&roi, o.harris_block, o.harris_k),
    };
    let peaks = local_maxima_3x3(
        &resp,
        rx0.ceil().max(0.0) as usize,
        ry0.ceil().max(0.0) as usize,
        (rx1.floor() as usize + 1).min(s),
        (ry1.floor() as usize + 1).min(s),
    );
    if peaks.len() < n {
        return Err(CheckerboardError::TooFewCorners {
            required: n,
            found: peaks.len(),
        });
    }
    let derivs = match o.subpixel {
        SubpixelSurface::Intensity => {
            let (gx, gy) = sobel(&roi);
            let (gx, gy) = (scaled(&gx, 0.125), scaled(&gy, 0.125));
            let (gxx, gxy) = sobel(&gx);
            let (_, gyy) = sobel(&gy);
            Some((
                gx,
                gy,
                scaled(&gxx, 0.125),
                scaled(&gxy, 0.125),
                scaled(&gyy, 0.125),
            ))
        }
        SubpixelSurface::Response => None,
    };
    let mut corners = Vec::with_capacity(n);
    let mut responses = Vec::with_capacity(n);
    for p in peaks.iter().take(n) {
        let off = match &derivs {
            Some((gx, gy, gxx, gxy, gyy)) => newton_offset(
                [gx.get(p.x, p.y), gy.get(p.x, p.y)],
                gxx.get(p.x, p.y),
                gxy.get(p.x, p.y),
                gyy.get(p.x, p.y),
            ),
            None => quadratic_peak_offset(&resp, p.x, p.y),
        }
        .unwrap_or([0.0, 0.0]);
        corners.push(Point2::new(
            (x0 + p.x as isize) as f64 + off[0] as f64,
            (y0 + p.y as isize) as f64 + off[1] as f64,
        ));
        responses.push(p.response);
    }
    let centre = mean(&corners);
    let (fx0, fy0) = (x0 as f64, y0 as f64);
    Ok(CheckerboardDetection {
        corners,
        responses,
        centre,
        roi: Rect {
            x0: fx0,
            y0: fy0,
            x1: fx0 + s as f64 - 1.0,
            y1: fy0 + s as f64 - 1.0,
        },
        refined_roi: Rect {
            x0: fx0 + rx0,
            y0: fy0 + ry0,
            x1: fx0 + rx1,
            y1: fy0 + ry1,
        },
        otsu_threshold: t,
        lattice: None,
        tile_px: f64::NAN,
    })
}

fn scaled(img: &ImageF32, s: f32) -> ImageF32 {
    let mut o = img.clone();
    o.data_mut().iter_mut().for_each(|v| *v *= s);
    o
}

fn mean(p: &[Point2]) -> Point2 {
    let n = p.len() as f64;
    let (sx, sy) = p.iter().fold((0.0, 0.0), |(a, b), q| (a + q.x, b + q.y));
    Point2::new(sx / n, sy / n)
}

/// Catmull-Rom (Keys, a = −½) bicubic interpolation at `(x, y)`, pixel centres at integers,
/// borders replicated. Its error is third order in the sample spacing, against second order for
/// bilinear interpolation, which matters at c ± d where the two samples sit at different phases.
#[inline]
fn sample_cubic(img: &ImageF32, x: f32, y: f32) -> f32 {
    sample_cubic_grad(img, x, y).0
}

/// Keys (a = −½) weights of the four taps at phase `t` in `[0, 1)`, and their derivatives.
#[inline]
fn keys_weights(t: f32) -> ([f32; 4], [f32; 4]) {
    let t2 = t * t;
    let t3 = t2 * t;
    (
        [
            -0.5 * t3 + t2 - 0.5 * t,
            1.5 * t3 - 2.5 * t2 + 1.0,
            -1.5 * t3 + 2.0 * t2 + 0.5 * t,
            0.5 * t3 - 0.5 * t2,
        ],
        [
            -1.5 * t2 + 2.0 * t - 0.5,
            4.5 * t2 - 5.0 * t,
            -4.5 * t2 + 4.0 * t + 0.5,
            1.5 * t2 - t,
        ],
    )
}

/// [`sample_cubic`] and the gradient `(∂/∂x, ∂/∂y)` of the same interpolant, from the same 16
/// taps (read directly when they are inside the image, clamped otherwise).
#[inline]
fn sample_cubic_grad(img: &ImageF32, x: f32, y: f32) -> (f32, f32, f32) {
    let (x0, y0) = (x.floor(), y.floor());
    let ((wx, dwx), (wy, dwy)) = (keys_weights(x - x0), keys_weights(y - y0));
    let (xi, yi) = (x0 as isize, y0 as isize);
    let (w, h) = (img.width() as isize, img.height() as isize);
    let (mut v, mut gx, mut gy) = (0.0f32, 0.0f32, 0.0f32);
    if xi >= 1 && yi >= 1 && xi + 2 < w && yi + 2 < h {
        let stride = img.width();
        let data = img.data();
        for j in 0..4 {
            let base = (yi as usize + j - 1) * stride + xi as usize - 1;
            let r = &data[base..base + 4];
            let row = wx[0] * r[0] + wx[1] * r[1] + wx[2] * r[2] + wx[3] * r[3];
            let rowd = dwx[0] * r[0] + dwx[1] * r[1] + dwx[2] * r[2] + dwx[3] * r[3];
            v += wy[j] * row;
            gx += wy[j] * rowd;
            gy += dwy[j] * row;
        }
    } else {
        for j in 0..4 {
            let (mut row, mut rowd) = (0.0f32, 0.0f32);
            for i in 0..4 {
                let p = img.get_clamped(xi + i as isize - 1, yi + j as isize - 1);
                row += wx[i] * p;
                rowd += dwx[i] * p;
            }
            v += wy[j] * row;
            gx += wy[j] * rowd;
            gy += dwy[j] * row;
        }
    }
    (v, gx, gy)
}

/// A smoothed window of a frame with its gradients, for the symmetry fit.
struct SymmetryWindow {
    origin: (isize, isize),
    img: ImageF32,
    /// Sobel/8 gradients of `img` (only for the grid orientation, at detection).
    grads: Option<(ImageF32, ImageF32)>,
}

impl SymmetryWindow {
    fn new(
        frame: &dyn FrameView,
        origin: (isize, isize),
        w: usize,
        h: usize,
        sigma: f64,
        with_gradients: bool,
    ) -> Self {
        let crop = frame.crop(origin.0, origin.1, w, h);
        if with_gradients {
            let img = gaussian_blur(&crop, sigma);
            let (gx, gy) = sobel(&img);
            let grads = Some((scaled(&gx, 0.125), scaled(&gy, 0.125)));
            return SymmetryWindow { origin, img, grads };
        }
        // Without gradients (tracking) only the pixels the blur takes from the frame: the
        // window loses the blur's half-width on every side.
        let r = crate::imgproc::gaussian_radius(sigma) as isize * (sigma > 0.0) as isize;
        SymmetryWindow {
            origin: (origin.0 + r, origin.1 + r),
            img: gaussian_blur_valid(&crop, sigma),
            grads: None,
        }
    }

    /// The centre of point symmetry near `start` (frame pixels) over a disk of `radius` pixels;
    /// `None` when the fit is degenerate or wanders more than `radius / 2` away.
    #[cfg(test)]
    fn centre(&self, start: Point2, radius: f64) -> Option<Point2> {
        let disk = SymmetryDisk::new(radius);
        self.fit(start, &disk, &mut Vec::new()).map(|(p, _)| p)
    }

    /// [`Self::centre`] and its asymmetry: `Σ w r² / Σ w (I − Ī)²` at the solution (0 for a
    /// perfectly point-symmetric neighbourhood, about 2 for an unrelated one).
    fn centre_with_quality(&self, start: Point2, disk: &SymmetryDisk) -> Option<(Point2, f64)> {
        let (p, c) = self.fit(start, disk, &mut Vec::new())?;
        let (cx, cy) = (c.0 as f32, c.1 as f32);
        let (mut sr, mut sw, mut s1, mut s2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for &(dx, dy, w) in &disk.offsets {
            let a = sample_cubic(&self.img, cx + dx, cy + dy) as f64;
            let b = sample_cubic(&self.img, cx - dx, cy - dy) as f64;
            let w = w as f64;
            sr += w * (a - b) * (a - b);
            sw += 2.0 * w;
            s1 += w * (a + b);
            s2 += w * (a * a + b * b);
        }
        let var = s2 - s1 * s1 / sw;
        (var > 0.0).then(|| (p, sr / var))
    }

    /// The symmetry fit over `disk`: the centre in frame pixels and in window pixels.
    /// `scratch` is working memory (any contents; reused between calls).
    fn fit(
        &self,
        start: Point2,
        disk: &SymmetryDisk,
        scratch: &mut Vec<f32>,
    ) -> Option<(Point2, (f64, f64))> {
        let SymmetryDisk {
            r,
            rb,
            side,
            ref offsets,
            ref half_width,
            ref row_width,
        } = *disk;
        let (ox, oy) = (self.origin.0 as f64, self.origin.1 as f64);
        let mut c = (start.x - ox, start.y - oy);
        // Five scratch planes: the rows of the window the box's bicubic taps read, filtered
        // horizontally (`side + 3` rows of `side`, values and derivatives), and the box's values
        // and gradients. Every element read is written first in the same iteration.
        let (rows, plane) = ((side + 3) * side, side * side);
        scratch.resize(2 * rows + 3 * plane, 0.0);
        let (rows_v, rest) = scratch.split_at_mut(rows);
        let (rows_d, rest) = rest.split_at_mut(rows);
        let (val, rest) = rest.split_at_mut(plane);
        let (grad_x, grad_y) = rest.split_at_mut(plane);
        for _ in 0..30 {
            let (cx, cy) = (c.0 as f32, c.1 as f32);
            if cx - r as f32 - 2.0 < 0.0
                || cy - r as f32 - 2.0 < 0.0
                || cx + r as f32 + 2.0 > self.img.width() as f32 - 1.0
                || cy + r as f32 + 2.0 > self.img.height() as f32 - 1.0
            {
                return None;
            }
            let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
            // Every c ± d (integer d) has the phase of c: the bicubic weights and their
            // derivatives are computed once per iteration, and the interpolant and its gradient
            // at every c + d of the disk's bounding box are computed separably, rows first
            // (the same products summed in the same order as 4 x 4 taps per sample; the test
            // above keeps them inside the window).
            let (fx0, fy0) = (cx.floor(), cy.floor());
            let ((wx, dwx), (wy, dwy)) = (keys_weights(cx - fx0), keys_weights(cy - fy0));
            let (ix, iy) = (fx0 as usize, fy0 as usize);
            let stride = self.img.width();
            let data = self.img.data();
            for q in 0..side + 3 {
                let (lo, hi) = (rb - row_width[q], rb + row_width[q] + 1);
                let base = (iy + q - rb - 1) * stride + ix - rb - 1;
                let src = &data[base + lo..base + hi + 3];
                let (hv, hd) = (
                    &mut rows_v[q * side + lo..q * side + hi],
                    &mut rows_d[q * side + lo..q * side + hi],
                );
                for ((v, d), t) in hv.iter_mut().zip(hd.iter_mut()).zip(src.windows(4)) {
                    *v = wx[0] * t[0] + wx[1] * t[1] + wx[2] * t[2] + wx[3] * t[3];
                    *d = dwx[0] * t[0] + dwx[1] * t[1] + dwx[2] * t[2] + dwx[3] * t[3];
                }
            }
            for (s, &hw) in half_width.iter().enumerate() {
                // Only the disk's samples of the row (the offsets read no others).
                let (lo, hi) = (s * side + rb - hw, s * side + rb + hw + 1);
                let n = hi - lo;
                let (v, gx, gy) = (&mut val[lo..hi], &mut grad_x[lo..hi], &mut grad_y[lo..hi]);
                let hv: [&[f32]; 4] = std::array::from_fn(|j| &rows_v[lo + j * side..][..n]);
                let hd: [&[f32]; 4] = std::array::from_fn(|j| &rows_d[lo + j * side..][..n]);
                // Summed from zero in tap order, in registers.
                for x in 0..n {
                    let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
                    for j in 0..4 {
                        a += wy[j] * hv[j][x];
                        b += wy[j] * hd[j][x];
                        c += dwy[j] * hv[j][x];
                    }
                    v[x] = a;
                    gx[x] = b;
                    gy[x] = c;
                }
            }
            for &(dx, dy, w) in offsets {
                let (ddx, ddy) = (dx as isize, dy as isize);
                // Value and gradient of the same bicubic interpolant at both ends: the
                // Jacobian of the residual is exact, so Gauss-Newton converges in a few steps.
                let at = |sx: isize, sy: isize| {
                    ((sy + rb as isize) * side as isize + sx + rb as isize) as usize
                };
                let (p, m) = (at(ddx, ddy), at(-ddx, -ddy));
                let res = val[p] - val[m];
                let (jx, jy) = (grad_x[p] - grad_x[m], grad_y[p] - grad_y[m]);
                let (w, res, jx, jy) = (w as f64, res as f64, jx as f64, jy as f64);
                a11 += w * jx * jx;
                a12 += w * jx * jy;
                a22 += w * jy * jy;
                b1 += w * jx * res;
                b2 += w * jy * res;
            }
            let det = a11 * a22 - a12 * a12;
            if det <= 1e-12 * (a11 + a22).powi(2) || det == 0.0 {
                return None;
            }
            let step = (-(a22 * b1 - a12 * b2) / det, -(a11 * b2 - a12 * b1) / det);
            let step = (step.0.clamp(-1.0, 1.0), step.1.clamp(-1.0, 1.0));
            c = (c.0 + step.0, c.1 + step.1);
            if step.0 * step.0 + step.1 * step.1 < 1e-8 {
                break;
            }
        }
        let p = Point2::new(c.0 + ox, c.1 + oy);
        if (p - start).norm() > r * 0.5 {
            return None;
        }
        Some((p, c))
    }
}

/// The sample pattern of a symmetry fit of radius `r` (at least 1.5 px), the same for every
/// corner of a board: the half-disk offsets `(dx, dy, weight)` (the other half is their
/// reflection), the disk's bounding box `side = 2 rb + 1`, the disk's half-width in each box
/// row (`dx² + dy² <= r²`, as for the offsets) and the columns each horizontally filtered row is
/// needed for (it feeds box rows `q - 3 ..= q`).
struct SymmetryDisk {
    r: f64,
    rb: usize,
    side: usize,
    offsets: Vec<(f32, f32, f32)>,
    half_width: Vec<usize>,
    row_width: Vec<usize>,
}

impl SymmetryDisk {
    fn new(radius: f64) -> SymmetryDisk {
        let r = radius.max(1.5);
        let ri = r.ceil() as isize;
        let mut offsets = Vec::with_capacity(((ri + 1) * (2 * ri + 1)) as usize);
        for dy in 0..=ri {
            for dx in -ri..=ri {
                if dy == 0 && dx <= 0 {
                    continue;
                }
                let d2 = (dx * dx + dy * dy) as f64;
                if d2 <= r * r {
                    let w = (1.0 - d2 / (r * r)).powi(2);
                    offsets.push((dx as f32, dy as f32, w as f32));
                }
            }
        }
        let rb = r.floor() as usize;
        let side = 2 * rb + 1;
        let half_width: Vec<usize> = (0..side)
            .map(|s| {
                let dy = s as f64 - rb as f64;
                (0..=rb)
                    .rev()
                    .find(|&dx| (dx * dx) as f64 + dy * dy <= r * r)
                    .unwrap_or(0)
            })
            .collect();
        let row_width: Vec<usize> = (0..side + 3)
            .map(|q| {
                (q.saturating_sub(3)..=q.min(side - 1))
                    .map(|s| half_width[s])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        SymmetryDisk {
            r,
            rb,
            side,
            offsets,
            half_width,
            row_width,
        }
    }
}

/// Dominant edge orientation mod 90° (radians) of a window, from the fourth harmonic of the
/// gradient direction weighted by the squared gradient magnitude.
fn grid_orientation(win: &SymmetryWindow, around: Point2, half: f64) -> f64 {
    let (mut c, mut s) = (0.0f64, 0.0f64);
    let (ox, oy) = win.origin;
    let (wgx, wgy) = win
        .grads
        .as_ref()
        .expect("a window for the orientation has gradients");
    let x0 = ((around.x - half).floor() as isize - ox).max(0) as usize;
    let y0 = ((around.y - half).floor() as isize - oy).max(0) as usize;
    let x1 = (((around.x + half).ceil() as isize - ox) as usize).min(win.img.width() - 1);
    let y1 = (((around.y + half).ceil() as isize - oy) as usize).min(win.img.height() - 1);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (gx, gy) = (wgx.get(x, y) as f64, wgy.get(x, y) as f64);
            let m2 = gx * gx + gy * gy;
            let phi = gy.atan2(gx);
            c += m2 * (4.0 * phi).cos();
            s += m2 * (4.0 * phi).sin();
        }
    }
    s.atan2(c) / 4.0
}

/// Normalised DLT homography from `src` to `dst` (at least 4 pairs, not collinear).
pub fn fit_homography(src: &[Point2], dst: &[Point2]) -> Option<Matrix3<f64>> {
    let n = src.len();
    if n < 4 || dst.len() != n {
        return None;
    }
    let norm = |p: &[Point2]| {
        let m = mean(p);
        let d = p.iter().map(|q| (q - m).norm()).sum::<f64>() / n as f64;
        let s = if d > 0.0 {
            std::f64::consts::SQRT_2 / d
        } else {
            1.0
        };
        Matrix3::new(s, 0.0, -s * m.x, 0.0, s, -s * m.y, 0.0, 0.0, 1.0)
    };
    let (ts, td) = (norm(src), norm(dst));
    // AᵀA of the 2n x 9 DLT system, accumulated row by row (no heap matrix).
    let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    for i in 0..n {
        let p = ts * Vector3::new(src[i].x, src[i].y, 1.0);
        let q = td * Vector3::new(dst[i].x, dst[i].y, 1.0);
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        let r1 = nalgebra::SVector::<f64, 9>::from([-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u]);
        let r2 = nalgebra::SVector::<f64, 9>::from([0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]);
        ata += r1 * r1.transpose() + r2 * r2.transpose();
    }
    let h = smallest_eigenvector(&ata)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = td.try_inverse()? * hn * ts;
    (hm[(2, 2)].abs() > 0.0).then(|| hm / hm[(2, 2)])
}

/// The unit eigenvector of the symmetric positive semi-definite `m` with the smallest
/// eigenvalue (sign arbitrary). Inverse iteration on `m + δ I` (`δ` = 1e-12 of the mean
/// eigenvalue, so that an exactly singular `m` factorises): a DLT system's null vector is
/// separated from the rest of the spectrum by many orders of magnitude, so each step shrinks the
/// other components by that ratio and two or three reach rounding; the full symmetric
/// eigendecomposition when the factorisation fails or the iteration does not settle.
fn smallest_eigenvector(m: &nalgebra::SMatrix<f64, 9, 9>) -> Option<nalgebra::SVector<f64, 9>> {
    let full = || {
        let eig = nalgebra::SymmetricEigen::new(*m);
        let (imin, _) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        Some(eig.eigenvectors.column(imin).into_owned())
    };
    let delta = 1e-12 * m.trace() / 9.0;
    if delta.is_nan() || delta <= 0.0 {
        return full();
    }
    let Some(ch) = (m + nalgebra::SMatrix::<f64, 9, 9>::identity() * delta).cholesky() else {
        return full();
    };
    // A start with a component along every eigenvector of a generic matrix.
    let mut x = nalgebra::SVector::<f64, 9>::from([1.0, 0.7, -0.4, 0.6, 0.9, 0.3, -0.5, 0.2, 0.8]);
    x.normalize_mut();
    for _ in 0..8 {
        let mut y = ch.solve(&x);
        let n = y.norm();
        if !n.is_finite() || n <= 0.0 {
            return full();
        }
        y /= n;
        if y.dot(&x) < 0.0 {
            y = -y;
        }
        let change = (y - x).norm();
        x = y;
        if change < 1e-14 {
            return Some(x);
        }
    }
    full()
}

/// The least-squares affine map from lattice indices `g` to pixels `q`, or `None` when the
/// indices lie (nearly) on one line.
fn fit_affine(g: &[(f64, f64)], q: &[Point2]) -> Option<impl Fn(f64, f64) -> Point2> {
    let n = g.len() as f64;
    let (mu, mv) = g
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let mq = q.iter().fold(Vector2::zeros(), |a, p| a + p.coords / n);
    // Centred normal equations of the two slopes.
    let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
    let (mut sux, mut svx, mut suy, mut svy) = (0.0, 0.0, 0.0, 0.0);
    for (&(u, v), p) in g.iter().zip(q) {
        let (du, dv) = (u - mu, v - mv);
        let d = p.coords - mq;
        suu += du * du;
        suv += du * dv;
        svv += dv * dv;
        sux += du * d.x;
        svx += dv * d.x;
        suy += du * d.y;
        svy += dv * d.y;
    }
    let det = suu * svv - suv * suv;
    if det <= 1e-6 * (suu + svv).powi(2) || det == 0.0 {
        return None;
    }
    let (ax, bx) = ((svv * sux - suv * svx) / det, (suu * svx - suv * sux) / det);
    let (ay, by) = ((svv * suy - suv * svy) / det, (suu * svy - suv * suy) / det);
    Some(move |u: f64, v: f64| {
        let (du, dv) = (u - mu, v - mv);
        Point2::new(mq.x + ax * du + bx * dv, mq.y + ay * du + by * dv)
    })
}

/// Applies a homography to a point.
pub fn apply_homography(h: &Matrix3<f64>, p: Point2) -> Point2 {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    Point2::new(q.x / q.z, q.y / q.z)
}

/// Symmetry refinement of `start` corners and the lattice fit. `indices` are the lattice
/// indices of the starting corners; `warm_start`: `start` is a tracking prediction (see below).
fn refine_on_lattice(
    frame: &dyn FrameView,
    start: &[Point2],
    k: usize,
    tile_px: f64,
    indices: &[(usize, usize)],
    warm_start: bool,
    o: &CheckerboardOptions,
) -> Result<(Vec<Point2>, Lattice), CheckerboardError> {
    // A single corner (2 x 2 tiles): the whole target is symmetric about it, outline included.
    let radius = if k == 1 {
        1.5 * tile_px
    } else {
        o.symmetry_radius_tiles * tile_px
    };
    // Only the fits' disks are read: a fit may end `radius / 2` from where it starts, reads 2 px
    // past its disk for the bicubic taps, and the blur needs its own half-width (4 px at σ = 1)
    // beyond that to see the frame rather than the window's reflected border.
    let blur = crate::imgproc::gaussian_radius(o.symmetry_sigma) as f64;
    let pad =
        ((tile_px * 2.0 + 6.0).ceil() as isize).min((1.5 * radius + 4.0 + blur).ceil() as isize);
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in start {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    let ox = x0.floor() as isize - pad;
    let oy = y0.floor() as isize - pad;
    let w = (x1.ceil() as isize + pad - ox + 1) as usize;
    let h = (y1.ceil() as isize + pad - oy + 1) as usize;
    let win = SymmetryWindow::new(frame, (ox, oy), w, h, o.symmetry_sigma, false);
    let fail = |r: f64| CheckerboardError::LatticeFit {
        residual_px: r,
        limit_px: o.max_lattice_residual_px,
    };
    let disk = SymmetryDisk::new(radius);
    let mut scratch = Vec::new();
    // Tracking: the predicted corners' errors are mostly common to the board (the template
    // search's sub-pixel error), so each fit starts from its corner moved by the mean
    // correction of those fitted before it (when that is under a quarter of the radius), which
    // saves most fits one Gauss-Newton step; the fits converge to the same centres (within
    // their tolerance). Not at detection, whose starting corners are independent guesses.
    let mut measured = Vec::with_capacity(start.len());
    let mut correction = Vector2::zeros();
    for (i, &p) in start.iter().enumerate() {
        let mean = correction / i.max(1) as f64;
        let from = if warm_start && mean.norm() < 0.25 * radius {
            p + mean
        } else {
            p
        };
        let (q, _) = win
            .fit(from, &disk, &mut scratch)
            .ok_or_else(|| fail(f64::NAN))?;
        correction += q - p;
        measured.push(q);
    }
    // Fits that converged onto the same junction leave a degenerate lattice that a homography
    // can still fit closely (a row mapped to one point): every corner must be its own.
    for (i, a) in measured.iter().enumerate() {
        if let Some((j, b)) = measured[..i]
            .iter()
            .enumerate()
            .find(|(_, b)| (a - *b).norm() < 0.5 * tile_px)
        {
            return Err(CheckerboardError::CoincidentCorners {
                first: j,
                second: i,
                distance_px: (a - b).norm(),
            });
        }
    }
    if k == 1 {
        let c = measured[0];
        let h = Matrix3::new(1.0, 0.0, c.x, 0.0, 1.0, c.y, 0.0, 0.0, 1.0);
        return Ok((
            measured,
            Lattice {
                k,
                indices: vec![(0, 0)],
                homography: h,
                residual_px: 0.0,
                line_blur_px: None,
            },
        ));
    }
    let grid: Vec<Point2> = indices
        .iter()
        .map(|&(i, j)| Point2::new(i as f64, j as f64))
        .collect();
    let hmat = fit_homography(&grid, &measured).ok_or_else(|| fail(f64::NAN))?;
    let fitted: Vec<Point2> = grid.iter().map(|&g| apply_homography(&hmat, g)).collect();
    let rms = (fitted
        .iter()
        .zip(&measured)
        .map(|(a, b)| (a - b).norm_squared())
        .sum::<f64>()
        / fitted.len() as f64)
        .sqrt();
    if rms.is_nan() || rms > o.max_lattice_residual_px {
        return Err(fail(rms));
    }
    Ok((
        fitted,
        Lattice {
            k,
            indices: indices.to_vec(),
            homography: hmat,
            residual_px: rms,
            line_blur_px: None,
        },
    ))
}

/// A board's centre from its lattice lines ([`super::edges::refine_lattice_by_lines`]) and the
/// lines' median blur (`fixed_sigma_px`: held at a known blur); `h` maps the lattice indices of
/// `l` to pixels. `None` when a line fails.
fn centre_from_lines(
    frame: &dyn FrameView,
    h: &Matrix3<f64>,
    l: &Lattice,
    fixed_sigma_px: Option<f64>,
) -> Option<(Point2, f64)> {
    let k = l.k;
    let (junctions, sigma) = super::edges::refine_lattice_by_lines(
        frame,
        h,
        k,
        &super::edges::LineFitOptions {
            fixed_sigma_px,
            ..Default::default()
        },
    )?;
    if k == 1 {
        return Some((junctions[0], sigma));
    }
    let grid: Vec<Point2> = l
        .indices
        .iter()
        .map(|&(i, j)| Point2::new(i as f64, j as f64))
        .collect();
    let ordered: Vec<Point2> = l
        .indices
        .iter()
        .map(|&(i, j)| junctions[j * k + i])
        .collect();
    let hm = fit_homography(&grid, &ordered)?;
    let c = (k as f64 - 1.0) / 2.0;
    Some((apply_homography(&hm, Point2::new(c, c)), sigma))
}

fn lattice_centre(l: &Lattice) -> Point2 {
    let c = (l.k as f64 - 1.0) / 2.0;
    apply_homography(&l.homography, Point2::new(c, c))
}

/// The refined detector. The article's steps 1-3 give the refined ROI; the tile side comes from
/// its size and the grid orientation (`side = min(w, h) / 1.1 / (|cos θ| + |sin θ|)`,
/// `tile = side / (k + 1)`); the strongest `4N + 8` Harris maxima in it are each moved to their
/// centre of point symmetry, duplicates merged, and the `N` most symmetric (X-junctions, unlike
/// the corners and T-junctions of the outline) are put on the lattice. `n` = `k²` interior
/// corners.
pub fn detect_refined(
    frame: &dyn FrameView,
    roi_centre: Point2,
    n: usize,
    o: &CheckerboardOptions,
) -> Result<CheckerboardDetection, CheckerboardError> {
    let k = (n as f64).sqrt().round() as usize;
    if k == 0 || k * k != n {
        return Err(CheckerboardError::NotASquareLattice { n_corners: n });
    }
    let candidates = (4 * n + 8).max(n);
    let mut det = match detect_article(frame, roi_centre, candidates, o) {
        Ok(d) => d,
        Err(CheckerboardError::TooFewCorners { found, .. }) if found >= n => {
            detect_article(frame, roi_centre, found, o)?
        }
        Err(e) => return Err(e),
    };
    let r = det.refined_roi;
    let mut m = Point2::new(0.5 * (r.x0 + r.x1), 0.5 * (r.y0 + r.y1));
    let mut half = 0.5 * (r.x1 - r.x0).max(r.y1 - r.y0);
    // The refined ROI is stretched when it takes in a background edge (a panel seam, a shadow
    // line). A 2 x 2 board's single junction is predicted from the ROI alone, so there its
    // centre and size are checked against the strongest 9 Harris corners (the 3 x 3 lattice
    // with its outline: spacing t, RMS distance from their mean t·sqrt(8/6)) and those are used
    // when they disagree. Larger boards fit their lattice from many junctions and keep the ROI.
    let nl = ((k + 2) * (k + 2)).min(det.corners.len());
    let mut corner_tile = None;
    if k == 1 && nl >= 4 {
        let pts = &det.corners[..nl];
        let mc =
            Point2::from(pts.iter().map(|p| p.coords).sum::<nalgebra::Vector2<f64>>() / nl as f64);
        let spread = (pts.iter().map(|p| (p - mc).norm_squared()).sum::<f64>() / nl as f64).sqrt();
        let t_c = spread / ((((k + 2) * (k + 2)) as f64 - 1.0) / 6.0).sqrt();
        let bbox_tile = (r.x1 - r.x0).min(r.y1 - r.y0) / o.roi_expansion / (k as f64 + 1.0);
        if (m - mc).norm() > 0.5 * t_c || bbox_tile > 1.6 * t_c {
            m = mc;
            half = 0.5 * t_c * (k as f64 + 1.0) * o.roi_expansion * std::f64::consts::SQRT_2;
            corner_tile = Some(t_c);
        }
    }
    let pad = (half + 8.0).ceil() as isize;
    let origin = (m.x.floor() as isize - pad, m.y.floor() as isize - pad);
    let side_w = (2 * pad + 2) as usize;
    let win = SymmetryWindow::new(frame, origin, side_w, side_w, o.symmetry_sigma, true);
    let theta = grid_orientation(&win, m, half / o.roi_expansion);
    let tile_px = corner_tile.unwrap_or_else(|| {
        (r.x1 - r.x0).min(r.y1 - r.y0)
            / o.roi_expansion
            / (theta.cos().abs() + theta.sin().abs())
            / (k as f64 + 1.0)
    });
    let radius = if k == 1 {
        1.5 * tile_px
    } else {
        o.symmetry_radius_tiles * tile_px
    };
    // Symmetry centres of the candidates, merged within a third of a tile.
    let disk = SymmetryDisk::new(radius);
    let mut found: Vec<(Point2, f64, f32)> = Vec::new();
    for (p, &resp) in det.corners.iter().zip(&det.responses) {
        if let Some((q, asym)) = win.centre_with_quality(*p, &disk) {
            if let Some(f) = found.iter_mut().find(|f| (f.0 - q).norm() < tile_px / 3.0) {
                if asym < f.1 {
                    *f = (q, asym, resp);
                }
            } else {
                found.push((q, asym, resp));
            }
        }
    }
    found.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Lattice cells from the ROI centre, the orientation and the tile: each cell takes its most
    // symmetric candidate within 0.3 tile of the cell's predicted position.
    let (ca, sa) = (theta.cos(), theta.sin());
    let c0 = (k as f64 - 1.0) / 2.0;
    let mut cells: Vec<Option<usize>> = vec![None; n];
    for (i, f) in found.iter().enumerate() {
        let d = f.0 - m;
        let gu = (ca * d.x + sa * d.y) / tile_px + c0;
        let gv = (-sa * d.x + ca * d.y) / tile_px + c0;
        let (iu, iv) = (gu.round(), gv.round());
        if iu < 0.0 || iv < 0.0 || iu >= k as f64 || iv >= k as f64 {
            continue;
        }
        if (gu - iu).hypot(gv - iv) > 0.3 {
            continue;
        }
        let cell = iv as usize * k + iu as usize;
        if cells[cell].is_none() {
            cells[cell] = Some(i);
        }
    }
    let enough = if k == 1 { 1 } else { 4.max(n / 2) };
    if k >= 2 && cells.iter().flatten().count() < enough {
        // The ROI's centre and size can be a tile off when the board is turned near 45° and
        // its outline's corner tiles melt into the background; the junctions themselves then
        // say where the lattice is.
        if let Some(c) = cells_from_junctions(&found, k, tile_px, theta, m) {
            cells = c;
        }
    }
    let filled: Vec<(usize, usize)> = cells
        .iter()
        .enumerate()
        .filter_map(|(c, f)| f.map(|i| (c, i)))
        .collect();
    if filled.len() < enough {
        return Err(CheckerboardError::TooFewCorners {
            required: enough,
            found: filled.len(),
        });
    }
    // Missing cells are predicted from an affine map of the filled ones (a homography from a
    // few cells, three of them in a row, can be degenerate and send a whole row of starts to
    // one point), or from the ROI's grid when the filled cells lie on one line.
    let idx_all: Vec<(usize, usize)> = (0..n).map(|c| (c % k, c / k)).collect();
    let start: Vec<Point2> = if filled.len() == n {
        cells.iter().map(|c| found[c.expect("filled")].0).collect()
    } else {
        let g: Vec<(f64, f64)> = filled
            .iter()
            .map(|&(c, _)| ((c % k) as f64, (c / k) as f64))
            .collect();
        let q: Vec<Point2> = filled.iter().map(|&(_, i)| found[i].0).collect();
        let grid = |u: f64, v: f64| {
            let (du, dv) = ((u - c0) * tile_px, (v - c0) * tile_px);
            Point2::new(m.x + ca * du - sa * dv, m.y + sa * du + ca * dv)
        };
        let affine = fit_affine(&g, &q);
        idx_all
            .iter()
            .map(|&(u, v)| {
                let (u, v) = (u as f64, v as f64);
                affine.as_ref().map_or_else(|| grid(u, v), |a| a(u, v))
            })
            .collect()
    };
    let (mut corners, mut lattice) =
        refine_on_lattice(frame, &start, k, tile_px, &idx_all, false, o)?;
    // The fitted lattice gives the tile side better than the ROI: measure again with it.
    let mut tile_px = tile_px;
    if k >= 2 {
        let h = &lattice.homography;
        let c = (k as f64 - 1.0) / 2.0;
        let p = |u: f64, v: f64| apply_homography(h, Point2::new(u, v));
        tile_px =
            0.5 * ((p(c + 0.5, c) - p(c - 0.5, c)).norm() + (p(c, c + 0.5) - p(c, c - 0.5)).norm());
        (corners, lattice) = refine_on_lattice(frame, &corners, k, tile_px, &idx_all, false, o)?;
    }
    det.responses = cells
        .iter()
        .map(|c| c.map_or(f32::NAN, |i| found[i].2))
        .collect();
    if k == 1 {
        // A single junction's lattice is its translation; give it the tile and the grid
        // orientation too, so that its lines can be drawn (the line fit).
        let (c, s) = (theta.cos(), theta.sin());
        let h = &mut lattice.homography;
        h[(0, 0)] = tile_px * c;
        h[(0, 1)] = -tile_px * s;
        h[(1, 0)] = tile_px * s;
        h[(1, 1)] = tile_px * c;
    }
    let ratio = saddle_contrast(&win, &lattice);
    if ratio.is_nan() || ratio < o.min_saddle_contrast {
        return Err(CheckerboardError::NotASaddle {
            ratio,
            minimum: o.min_saddle_contrast,
        });
    }
    det.centre = lattice_centre(&lattice);
    if let Some(max_sigma) = o.line_fit_max_sigma_px
        && let Some((c, sigma)) = centre_from_lines(frame, &lattice.homography, &lattice, None)
        && sigma < max_sigma
    {
        lattice.line_blur_px = Some(sigma);
        det.centre = c;
    }
    det.corners = corners;
    det.lattice = Some(lattice);
    det.tile_px = tile_px;
    Ok(det)
}

/// How much a fitted lattice looks like a checkerboard's junctions: at each corner `(u, v)` the
/// smoothed window is read at the centres of its four tiles, `H(u ± ½, v ± ½)`; a junction's
/// diagonal tiles share a colour and its neighbours differ, so half the difference of the two
/// diagonal sums is the tile contrast there. Returned: the mean of its magnitude over the corners
/// over the window's [`contrast`] (about 1 for a board on a background darker than its light
/// tiles, about 0 for a plain square or a blob, which are as point-symmetric as a junction);
/// NaN for a window without contrast.
fn saddle_contrast(win: &SymmetryWindow, lattice: &Lattice) -> f64 {
    let range = contrast(&win.img) as f64;
    let h = &lattice.homography;
    let at = |u: f64, v: f64| {
        let p = apply_homography(h, Point2::new(u, v));
        sample_cubic(
            &win.img,
            (p.x - win.origin.0 as f64) as f32,
            (p.y - win.origin.1 as f64) as f32,
        ) as f64
    };
    let mut sum = 0.0;
    for &(u, v) in &lattice.indices {
        let (u, v) = (u as f64, v as f64);
        let diagonal = at(u + 0.5, v + 0.5) + at(u - 0.5, v - 0.5);
        let anti = at(u + 0.5, v - 0.5) + at(u - 0.5, v + 0.5);
        sum += 0.5 * (diagonal - anti).abs();
    }
    if range > 0.0 && !lattice.indices.is_empty() {
        sum / lattice.indices.len() as f64 / range
    } else {
        f64::NAN
    }
}

/// What a tracker reports for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckerboardFrame {
    /// Frame index (0 = the reference frame of `init`).
    pub frame: usize,
    /// The target centre; NaN when lost.
    pub centre: Point2,
    /// The corners; NaN where a corner is not tracked, all NaN when the target is lost.
    pub corners: Vec<Point2>,
    /// KLT status per corner (`None` in the reference frame and once lost).
    pub point_status: Vec<Option<PointStatus>>,
    /// Target status.
    pub status: TrackStatus,
    /// A warning for the log, in the frame the target is lost in (the pipeline prints it).
    pub warning: Option<String>,
}

/// One checkerboard target followed through a sequence.
#[derive(Debug, Clone)]
pub struct CheckerboardTracker {
    options: CheckerboardOptions,
    reference: CheckerboardDetection,
    frame: usize,
    /// Article: the last frame's pyramid (the refined method matches the reference template).
    prev: Option<KltPyramid>,
    points: Vec<Point2>,
    valid: Vec<bool>,
    /// Article: the centre in the last tracked frame.
    centre: Point2,
    /// Article: per corner, its offset from the centre in the frame before it was dropped.
    dropped: Vec<Option<(f64, f64)>>,
    /// Article: corners re-detected so far.
    recovered: usize,
    lost: Option<TrackStatus>,
    template: Option<Template>,
}

/// The reference frame's window around a refined target, searched for in later frames (the
/// images never change after the reference frame: clones of a tracker share them).
#[derive(Debug, Clone)]
struct Template {
    origin: (isize, isize),
    img: std::sync::Arc<ImageF32>,
    /// `img` at half resolution ([`half_resolution`]) for the coarse search.
    half: std::sync::Arc<ImageF32>,
    contrast: f32,
    /// Displacement of the target from the reference frame in the last tracked frame.
    displacement: (f64, f64),
}

/// `Σ (a − b)²` over equal-length slices, in eight lanes (SIMD-friendly) and a scalar tail.
#[inline]
fn ssd_row(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f32; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for l in 0..8 {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
    }
    let mut t = acc.iter().sum::<f32>();
    for (x, y) in ar.iter().zip(br) {
        let d = x - y;
        t += d * d;
    }
    t
}

/// The 2 x 2 box mean of `img` (`⌊w/2⌋ × ⌊h/2⌋`; pixel `(x, y)` averages `2x..2x+1`,
/// `2y..2y+1`).
fn half_resolution(img: &ImageF32) -> ImageF32 {
    let (w, h) = (img.width() / 2, img.height() / 2);
    let mut out = ImageF32::new(w, h, 0.0);
    for y in 0..h {
        let (a, b) = (img.row(2 * y), img.row(2 * y + 1));
        let o = &mut out.data_mut()[y * w..(y + 1) * w];
        for (x, v) in o.iter_mut().enumerate() {
            *v = 0.25 * (a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1]);
        }
    }
    out
}

/// SSD between `t` and the window of `win` at offset `(sx, sy)`.
#[inline]
fn ssd_at(t: &ImageF32, win: &ImageF32, sx: usize, sy: usize) -> f64 {
    let tw = t.width();
    (0..t.height())
        .map(|y| ssd_row(t.row(y), &win.row(y + sy)[sx..sx + tw]) as f64)
        .sum()
}

/// [`ssd_at`] when it is below `limit`, else `None`: the template's rows are summed in the
/// order `rows` gives (all of them, each once) and the sum abandoned as soon as it reaches
/// `limit`. In row order the value is [`ssd_at`]'s to the bit.
#[inline]
fn ssd_below(
    t: &ImageF32,
    win: &ImageF32,
    sx: usize,
    sy: usize,
    limit: f64,
    rows: impl IntoIterator<Item = usize>,
) -> Option<f64> {
    let tw = t.width();
    let mut acc = 0.0f64;
    for y in rows {
        acc += ssd_row(t.row(y), &win.row(y + sy)[sx..sx + tw]) as f64;
        if acc >= limit {
            return None;
        }
    }
    Some(acc)
}

/// The result of a template search.
struct TemplateMatch {
    /// Displacement from the reference frame, pixels.
    dx: f64,
    dy: f64,
    /// RMS difference at the best integer shift.
    rms: f32,
    /// Contrast of the frame under the template at the best integer shift.
    contrast: f32,
}

/// The shift `(sx, sy)` in `0..n` x `0..n` that locally minimises the SSD between `t` and the
/// window of `win` at that offset, by descent over single-pixel shifts from `start` until the
/// best shift has all eight neighbours evaluated (or lies on the border). `ssd` caches the
/// evaluated shifts, `n * n` long: NaN not yet evaluated, `Exact(v)` or `AtLeast(v)` (a sum
/// abandoned once it reached the best so far, which only falls, so such a shift never wins).
/// The best shift's four neighbours are exact on return, for the parabola.
fn descend_ssd(
    t: &ImageF32,
    win: &ImageF32,
    n: usize,
    start: (usize, usize),
    ssd: &mut [Ssd],
) -> (usize, usize) {
    let eval = |sx: usize, sy: usize, limit: f64, ssd: &mut [Ssd]| {
        let i = sy * n + sx;
        let v = match ssd[i] {
            Ssd::Unknown => match ssd_below(t, win, sx, sy, limit, 0..t.height()) {
                Some(v) => Ssd::Exact(v),
                None => Ssd::AtLeast(limit),
            },
            known => known,
        };
        ssd[i] = v;
        v
    };
    let (mut bx, mut by) = (start.0.min(n - 1), start.1.min(n - 1));
    for _ in 0..2 * n {
        let Ssd::Exact(c) = eval(bx, by, f64::INFINITY, ssd) else {
            unreachable!("a sum below infinity is exact")
        };
        let mut best = (c, bx, by);
        for ny in by.saturating_sub(1)..=(by + 1).min(n - 1) {
            for nx in bx.saturating_sub(1)..=(bx + 1).min(n - 1) {
                if let Ssd::Exact(v) = eval(nx, ny, best.0, ssd) {
                    if v < best.0 {
                        best = (v, nx, ny);
                    }
                }
            }
        }
        if (best.1, best.2) == (bx, by) {
            break;
        }
        (bx, by) = (best.1, best.2);
    }
    for (x, y) in [
        (bx.wrapping_sub(1), by),
        (bx + 1, by),
        (bx, by.wrapping_sub(1)),
        (bx, by + 1),
    ] {
        if x < n && y < n {
            if let Ssd::AtLeast(_) = ssd[y * n + x] {
                ssd[y * n + x] = Ssd::Exact(ssd_at(t, win, x, y));
            }
        }
    }
    (bx, by)
}

/// A cached sum of squared differences of [`descend_ssd`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ssd {
    Unknown,
    Exact(f64),
    AtLeast(f64),
}

impl Ssd {
    /// The exact value (the descent makes the best shift's neighbours exact).
    fn exact(self) -> f64 {
        match self {
            Ssd::Exact(v) => v,
            other => unreachable!("an SSD the parabola needs is {other:?}"),
        }
    }
}

impl Template {
    /// The best integer shift (around the last displacement) by the sum of squared differences,
    /// refined by a parabola per axis. Coarse to fine: every even shift of the radius on 2 x 2
    /// box means, then a descent over single-pixel shifts at full resolution from the best one
    /// ([`descend_ssd`]).
    fn search(&self, frame: &dyn FrameView, radius: usize) -> TemplateMatch {
        let r = radius as isize;
        let (dx0, dy0) = (
            self.displacement.0.round() as isize,
            self.displacement.1.round() as isize,
        );
        let (tw, th) = (self.img.width(), self.img.height());
        let wx = self.origin.0 + dx0 - r;
        let wy = self.origin.1 + dy0 - r;
        let win = frame.crop(wx, wy, tw + 2 * radius, th + 2 * radius);
        let n = 2 * radius + 1;
        // Coarse: shift 2s at full resolution is shift s of the half-resolution images. The
        // predicted shift (the last displacement, the middle of the range) is evaluated first;
        // the others stop summing rows once they exceed the best so far (they cannot win), so
        // the minimum is the exhaustive search's.
        let win2 = half_resolution(&win);
        let (t2w, t2h) = (self.half.width(), self.half.height());
        let m = radius / 2;
        // Rows from the middle out: the board's rows first, where a wrong shift differs most,
        // the margin's last (the same order for every shift, so the comparison is fair).
        let mid = t2h / 2;
        let mut order: Vec<usize> = (0..t2h).collect();
        order.sort_by_key(|&y| (y.abs_diff(mid), y));
        let mut coarse = (
            ssd_below(
                &self.half,
                &win2,
                m,
                m,
                f64::INFINITY,
                order.iter().copied(),
            )
            .expect("a sum below infinity"),
            2 * m,
            2 * m,
        );
        for sy in 0..=radius {
            if sy + t2h > win2.height() {
                break;
            }
            for sx in 0..=radius {
                if sx + t2w > win2.width() {
                    break;
                }
                if (sx, sy) == (m, m) {
                    continue;
                }
                if let Some(v) =
                    ssd_below(&self.half, &win2, sx, sy, coarse.0, order.iter().copied())
                {
                    coarse = (v, 2 * sx, 2 * sy);
                }
            }
        }
        let mut ssd = vec![Ssd::Unknown; n * n];
        let (bx, by) = descend_ssd(&self.img, &win, n, (coarse.1, coarse.2), &mut ssd);
        let best = by * n + bx;
        let parabola = |m: f64, c: f64, p: f64| {
            let den = m - 2.0 * c + p;
            if den > 0.0 {
                (0.5 * (m - p) / den).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        };
        let at = |x: usize, y: usize| ssd[y * n + x].exact();
        let fx = if bx > 0 && bx + 1 < n {
            parabola(at(bx - 1, by), at(bx, by), at(bx + 1, by))
        } else {
            0.0
        };
        let fy = if by > 0 && by + 1 < n {
            parabola(at(bx, by - 1), at(bx, by), at(bx, by + 1))
        } else {
            0.0
        };
        let rms = (ssd[best].exact() / (tw * th) as f64).sqrt() as f32;
        TemplateMatch {
            dx: (dx0 - r + bx as isize) as f64 + fx,
            dy: (dy0 - r + by as isize) as f64 + fy,
            rms,
            contrast: contrast_in(&win, bx, by, tw, th),
        }
    }
}

impl CheckerboardTracker {
    /// Detects the target in the reference frame (frame 0) from the user's ROI centre.
    /// `n_corners`: for the article's method the number of strongest corners kept; for the
    /// refined method the number `k²` of interior corners.
    pub fn init(
        frame: &dyn FrameView,
        roi_centre: Point2,
        n_corners: usize,
        options: CheckerboardOptions,
    ) -> Result<CheckerboardTracker, CheckerboardError> {
        let det = match options.method {
            Method::Article => detect_article(frame, roi_centre, n_corners, &options)?,
            Method::Refined => detect_refined(frame, roi_centre, n_corners, &options)?,
        };
        let prev = (options.method == Method::Article).then(|| {
            let (origin, w, h) =
                pyramid_window(&det.corners, options.read_margin(), options.klt.levels);
            KltPyramid::from_frame(frame, origin, w, h, options.klt.levels)
        });
        let template = (options.method == Method::Refined).then(|| {
            // The target with a tile of margin around its corners (the whole board for k = 1).
            let (to, tw, th) = window_around(&det.corners, (1.5 * det.tile_px).ceil() as usize + 1);
            let img = frame.crop(to.0, to.1, tw, th);
            Template {
                origin: to,
                contrast: contrast(&img),
                half: std::sync::Arc::new(half_resolution(&img)),
                img: std::sync::Arc::new(img),
                displacement: (0.0, 0.0),
            }
        });
        Ok(CheckerboardTracker {
            template,
            points: det.corners.clone(),
            valid: vec![true; det.corners.len()],
            centre: det.centre,
            dropped: vec![None; det.corners.len()],
            recovered: 0,
            reference: det,
            frame: 0,
            prev,
            options,
            lost: None,
        })
    }

    /// The reference-frame detection.
    pub fn reference(&self) -> &CheckerboardDetection {
        &self.reference
    }

    /// The reference frame as a report (frame 0).
    pub fn reference_frame(&self) -> CheckerboardFrame {
        CheckerboardFrame {
            frame: 0,
            centre: self.reference.centre,
            corners: self.reference.corners.clone(),
            point_status: vec![None; self.reference.corners.len()],
            status: TrackStatus::Tracked,
            warning: None,
        }
    }

    fn lose(&mut self, reason: LostReason) -> CheckerboardFrame {
        let status = TrackStatus::Lost {
            reason: reason.clone(),
            frame: self.frame,
        };
        self.lost = Some(status.clone());
        let nan = Point2::new(f64::NAN, f64::NAN);
        CheckerboardFrame {
            frame: self.frame,
            centre: nan,
            corners: vec![nan; self.points.len()],
            point_status: vec![None; self.points.len()],
            status,
            warning: Some(format!(
                "checkerboard target (reference centre {:.2}, {:.2}) lost in frame {}: {:?}",
                self.reference.centre.x, self.reference.centre.y, self.frame, reason
            )),
        }
    }

    /// Tracks the target into the next frame.
    pub fn track(&mut self, frame: &dyn FrameView) -> CheckerboardFrame {
        self.frame += 1;
        let nan = Point2::new(f64::NAN, f64::NAN);
        if let Some(status) = &self.lost {
            return CheckerboardFrame {
                frame: self.frame,
                centre: nan,
                corners: vec![nan; self.points.len()],
                point_status: vec![None; self.points.len()],
                status: status.clone(),
                warning: None,
            };
        }
        let valid_pts: Vec<Point2> = self
            .points
            .iter()
            .zip(&self.valid)
            .filter(|(_, v)| **v)
            .map(|(p, _)| *p)
            .collect();
        // The target must stay inside the frame with room for the KLT window.
        let guard = (self.options.klt.window / 2 + 2) as f64;
        let (w, h) = (frame.width() as f64, frame.height() as f64);
        if valid_pts
            .iter()
            .any(|p| p.x < guard || p.y < guard || p.x > w - 1.0 - guard || p.y > h - 1.0 - guard)
        {
            return self.lose(LostReason::OutOfFrame);
        }
        if self.options.method == Method::Refined {
            return self.track_refined(frame);
        }
        let (origin, cw, ch) = pyramid_window(
            &self.points_or_reference(),
            self.options.read_margin(),
            self.options.klt.levels,
        );
        let next = KltPyramid::from_frame(frame, origin, cw, ch, self.options.klt.levels);
        // Contrast where the target was (the KLT windows around its corners).
        let (to, tw, th) = window_around(&valid_pts, self.options.klt.window / 2);
        let c = contrast(&next.base().crop(to.0 - origin.0, to.1 - origin.1, tw, th));
        if c < self.options.min_contrast {
            return self.lose(LostReason::LowContrast { contrast: c });
        }
        let prev = self
            .prev
            .as_ref()
            .expect("the article's tracker keeps its last pyramid");
        let tracked = track_points(prev, &next, &self.points, None, &self.options.klt);
        let n = self.points.len();
        let required = (self.options.min_tracked_fraction * n as f64)
            .ceil()
            .max(1.0) as usize;
        let mut status = Vec::with_capacity(n);
        let mut new_points = Vec::with_capacity(n);
        // The centre moves by the mean displacement of the corners tracked in both frames; with
        // every corner tracked since the reference frame this is the mean of the corners.
        let (mut sx, mut sy, mut moved) = (0.0, 0.0, 0usize);
        for (i, (q, s)) in tracked.into_iter().enumerate() {
            let ok = self.valid[i] && s.is_tracked();
            if ok {
                sx += q.x - self.points[i].x;
                sy += q.y - self.points[i].y;
                moved += 1;
            } else if self.valid[i] {
                let p = self.points[i];
                self.dropped[i] = Some((p.x - self.centre.x, p.y - self.centre.y));
            }
            self.valid[i] = ok;
            new_points.push(if ok { q } else { nan });
            status.push(Some(s));
        }
        if moved == 0 {
            return self.lose(LostReason::TooFewFeatures { required, found: 0 });
        }
        let centre = if self.options.recover_corners {
            Point2::new(
                self.centre.x + sx / moved as f64,
                self.centre.y + sy / moved as f64,
            )
        } else {
            let v: Vec<Point2> = new_points
                .iter()
                .copied()
                .filter(|p| p.x.is_finite())
                .collect();
            mean(&v)
        };
        if self.options.recover_corners && moved < n {
            self.recover(frame, centre, &mut new_points);
        }
        let found = self.valid.iter().filter(|v| **v).count();
        if found < required {
            return self.lose(LostReason::TooFewFeatures { required, found });
        }
        self.points = new_points.clone();
        self.centre = centre;
        self.prev = Some(next);
        CheckerboardFrame {
            frame: self.frame,
            centre,
            corners: new_points,
            point_status: status,
            status: TrackStatus::Tracked,
            warning: None,
        }
    }

    /// Article, `recover_corners`: the article's detector (steps 1-4) in a coarse ROI at the
    /// current centre; a dropped corner is put back at the detected corner nearest to where it
    /// is predicted (the centre plus its offset when it was dropped) if that is within
    /// `recover_radius_px` and no tracked corner is as close to it. A corner of an occluder or a
    /// spurious response elsewhere is never adopted; a failed detection changes nothing.
    fn recover(&mut self, frame: &dyn FrameView, centre: Point2, points: &mut [Point2]) {
        let Ok(det) = detect_article(frame, centre, points.len(), &self.options) else {
            return;
        };
        let r2 = self.options.recover_radius_px.powi(2);
        let d2 = |a: Point2, b: Point2| (a.x - b.x).powi(2) + (a.y - b.y).powi(2);
        for slot in 0..points.len() {
            let (false, Some((ox, oy))) = (self.valid[slot], self.dropped[slot]) else {
                continue;
            };
            let predicted = Point2::new(centre.x + ox, centre.y + oy);
            let best = det
                .corners
                .iter()
                .map(|&c| (d2(c, predicted), c))
                .filter(|(d, _)| *d <= r2)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let Some((d, c)) = best else {
                continue;
            };
            let taken = points
                .iter()
                .zip(&self.valid)
                .any(|(p, v)| *v && d2(*p, c) <= d);
            if !taken {
                points[slot] = c;
                self.valid[slot] = true;
                self.dropped[slot] = None;
                self.recovered += 1;
            }
        }
    }

    /// Article: corners re-detected so far (`recover_corners`).
    pub fn recovered_corners(&self) -> usize {
        self.recovered
    }

    /// Refined: the reference template predicts, symmetry and the lattice measure.
    fn track_refined(&mut self, frame: &dyn FrameView) -> CheckerboardFrame {
        let t = self
            .template
            .as_ref()
            .expect("refined tracker has a template");
        let TemplateMatch {
            dx,
            dy,
            rms,
            contrast: c,
        } = t.search(frame, self.options.search_radius_px);
        if c < self.options.min_contrast {
            return self.lose(LostReason::LowContrast { contrast: c });
        }
        if rms > self.options.max_template_residual * t.contrast {
            let detail = format!(
                "template residual {rms:.1} exceeds {:.2} of its contrast {:.1}",
                self.options.max_template_residual, t.contrast
            );
            return self.lose(LostReason::TrackingFailure { detail });
        }
        let lattice = self
            .reference
            .lattice
            .as_ref()
            .expect("refined has a lattice");
        let predicted: Vec<Point2> = self
            .reference
            .corners
            .iter()
            .map(|p| Point2::new(p.x + dx, p.y + dy))
            .collect();
        let (k, indices) = (lattice.k, lattice.indices.clone());
        match refine_on_lattice(
            frame,
            &predicted,
            k,
            self.reference.tile_px,
            &indices,
            true,
            &self.options,
        ) {
            Ok((corners, l)) => {
                let mut centre = lattice_centre(&l);
                if let Some(blur) = lattice.line_blur_px {
                    // The single junction's lattice: the reference's tile and orientation.
                    let mut h = l.homography;
                    if k == 1 {
                        h = lattice.homography;
                        h[(0, 2)] = corners[0].x;
                        h[(1, 2)] = corners[0].y;
                    }
                    if let Some((c, _)) = centre_from_lines(frame, &h, &l, Some(blur)) {
                        centre = c;
                    }
                }
                let t = self.template.as_mut().expect("template");
                t.displacement = (
                    centre.x - self.reference.centre.x,
                    centre.y - self.reference.centre.y,
                );
                self.points = corners.clone();
                CheckerboardFrame {
                    frame: self.frame,
                    centre,
                    point_status: vec![None; corners.len()],
                    corners,
                    status: TrackStatus::Tracked,
                    warning: None,
                }
            }
            Err(e) => self.lose(LostReason::TrackingFailure {
                detail: e.to_string(),
            }),
        }
    }

    fn points_or_reference(&self) -> Vec<Point2> {
        let v: Vec<Point2> = self
            .points
            .iter()
            .zip(&self.valid)
            .filter(|(_, v)| **v)
            .map(|(p, _)| *p)
            .collect();
        if v.is_empty() {
            self.reference.corners.clone()
        } else {
            v
        }
    }
}

/// [`window_around`] with the origin moved down to a multiple of `2^levels` (and the size grown
/// to match), so that every pyramid level of the window samples the frame on the same grid in
/// every frame, as a pyramid of the whole frame would: pyramids of windows at different phases
/// alias differently and the coarse levels of KLT then disagree.
fn pyramid_window(
    points: &[Point2],
    margin: usize,
    levels: usize,
) -> ((isize, isize), usize, usize) {
    let ((ox, oy), w, h) = window_around(points, margin);
    let step = 1isize << levels;
    let (ax, ay) = (ox.div_euclid(step) * step, oy.div_euclid(step) * step);
    ((ax, ay), w + (ox - ax) as usize, h + (oy - ay) as usize)
}

/// Lattice cells of a `k × k` board from its symmetry centres alone (`found`: centre, asymmetry,
/// response; sorted by asymmetry, most symmetric first), for when the ROI misplaces the lattice.
/// The most symmetric centre is taken as a junction; the tile side is the median distance from
/// each of the `k²` most symmetric centres to its nearest neighbour (when within 0.6-1.6 of the
/// ROI's `tile_px`); every centre within 0.3 tile of a lattice node relative to that junction
/// votes for its node, and the `k × k` block of nodes with the most votes (the one nearest `m`
/// on a tie) is the board. `None` when fewer than two centres agree.
fn cells_from_junctions(
    found: &[(Point2, f64, f32)],
    k: usize,
    tile_px: f64,
    theta: f64,
    m: Point2,
) -> Option<Vec<Option<usize>>> {
    let n = k * k;
    let anchor = found.first()?.0;
    let best: Vec<Point2> = found.iter().take(n).map(|f| f.0).collect();
    let mut nn: Vec<f64> = best
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            best.iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, q)| (*p - *q).norm())
                .min_by(f64::total_cmp)
        })
        .collect();
    nn.sort_by(f64::total_cmp);
    let t = match nn.get(nn.len() / 2) {
        Some(&d) if (0.6 * tile_px..=1.6 * tile_px).contains(&d) => d,
        _ => tile_px,
    };
    let (ca, sa) = (theta.cos(), theta.sin());
    let grid = |p: Point2| {
        let d = p - anchor;
        ((ca * d.x + sa * d.y) / t, (-sa * d.x + ca * d.y) / t)
    };
    // Node of each centre (relative to the anchor), if it sits on one.
    let nodes: Vec<Option<(i64, i64)>> = found
        .iter()
        .map(|f| {
            let (u, v) = grid(f.0);
            let (iu, iv) = (u.round(), v.round());
            ((u - iu).hypot(v - iv) <= 0.3).then_some((iu as i64, iv as i64))
        })
        .collect();
    let kk = k as i64;
    let (gm_u, gm_v) = grid(m);
    let mut choice: Option<(usize, f64, i64, i64)> = None;
    for ou in -kk + 1..=0 {
        for ov in -kk + 1..=0 {
            let votes = nodes
                .iter()
                .flatten()
                .filter(|(u, v)| (ou..ou + kk).contains(u) && (ov..ov + kk).contains(v))
                .count();
            let c = (kk - 1) as f64 / 2.0;
            let dist = (ou as f64 + c - gm_u).hypot(ov as f64 + c - gm_v);
            let better = match choice {
                None => true,
                Some((bv, bd, ..)) => votes > bv || (votes == bv && dist < bd),
            };
            if better {
                choice = Some((votes, dist, ou, ov));
            }
        }
    }
    let (votes, _, ou, ov) = choice?;
    if votes < 2 {
        return None;
    }
    let mut cells = vec![None; n];
    for (i, node) in nodes.iter().enumerate() {
        let Some((u, v)) = *node else { continue };
        let (cu, cv) = (u - ou, v - ov);
        if (0..kk).contains(&cu) && (0..kk).contains(&cv) {
            let cell = cv as usize * k + cu as usize;
            if cells[cell].is_none() {
                cells[cell] = Some(i);
            }
        }
    }
    Some(cells)
}

/// The window (origin, width, height) covering `points` with `margin` pixels around.
fn window_around(points: &[Point2], margin: usize) -> ((isize, isize), usize, usize) {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in points.iter().filter(|p| p.x.is_finite()) {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    let m = margin as isize;
    let ox = x0.floor() as isize - m;
    let oy = y0.floor() as isize - m;
    let w = (x1.ceil() as isize + m - ox + 1) as usize;
    let h = (y1.ceil() as isize + m - oy + 1) as usize;
    ((ox, oy), w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bicubic_gradient_is_the_derivative_of_the_interpolant() {
        let img = ImageF32::from_fn(12, 10, |x, y| {
            ((x as f32 * 0.7).sin() + (y as f32 * 0.45).cos() * 0.5) * 0.3 + 0.5
        });
        for &(x, y) in &[(4.3f32, 5.7f32), (5.0, 4.0), (6.91, 3.02), (0.4, 8.8)] {
            let (v, gx, gy) = sample_cubic_grad(&img, x, y);
            let h = 1e-2;
            let nx = (sample_cubic(&img, x + h, y) - sample_cubic(&img, x - h, y)) / (2.0 * h);
            let ny = (sample_cubic(&img, x, y + h) - sample_cubic(&img, x, y - h)) / (2.0 * h);
            assert!(
                (gx - nx).abs() < 2e-3 && (gy - ny).abs() < 2e-3,
                "({x}, {y})"
            );
            // At pixel centres the interpolant passes through the samples.
            if x.fract() == 0.0 && y.fract() == 0.0 {
                assert!((v - img.get(x as usize, y as usize)).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn abandoned_ssd_sums_agree_with_the_full_ones() {
        // `ssd_below` is `ssd_at` when that is under the limit and `None` otherwise, at every
        // shift of a window and for limits on both sides of each value.
        let t = ImageF32::from_fn(13, 9, |x, y| ((x * 5 + y * 3) % 7) as f32 * 0.1);
        let win = ImageF32::from_fn(21, 17, |x, y| ((x * 3 + y * 5) % 9) as f32 * 0.08);
        for sy in 0..=8 {
            for sx in 0..=8 {
                let full = ssd_at(&t, &win, sx, sy);
                assert_eq!(
                    ssd_below(&t, &win, sx, sy, full * 1.0001 + 1e-9, 0..9),
                    Some(full)
                );
                assert_eq!(ssd_below(&t, &win, sx, sy, full, 0..9), None);
                assert_eq!(ssd_below(&t, &win, sx, sy, 0.5 * full, 0..9), None);
            }
        }
    }

    #[test]
    fn symmetry_fit_sums_the_same_bicubic_samples_as_per_sample_taps() {
        // The fit filters the disk's bounding box separably; each of its Gauss-Newton steps must
        // equal the one summed from [`sample_cubic_grad`] at every c ± d, to the bit (same
        // products, same order). A reference loop of such steps, on an asymmetric image so that
        // every tap counts, and at radii whose boxes reach past the disk.
        let img = ImageF32::from_fn(41, 37, |x, y| {
            let (u, v) = (x as f64 - 19.6, y as f64 - 17.3);
            let (a, b) = (0.8 * u + 0.6 * v, -0.6 * u + 0.8 * v);
            (0.5 + 0.4 * (a / 2.5).tanh() * (b / 3.5).tanh() + 0.002 * u * v.abs()) as f32
        });
        let win = SymmetryWindow {
            origin: (0, 0),
            img: img.clone(),
            grads: None,
        };
        for (start, radius) in [
            ((20.3, 16.9), 5.0),
            ((19.1, 17.8), 6.6),
            ((20.0, 17.0), 3.2),
        ] {
            let disk = SymmetryDisk::new(radius);
            // Scratch memory left dirty by another fit must not matter.
            let mut scratch = vec![f32::NAN; 4096];
            let (p, _) = win
                .fit(Point2::new(start.0, start.1), &disk, &mut scratch)
                .expect("fit");
            let offsets = &disk.offsets;
            let mut c = start;
            for _ in 0..30 {
                let (cx, cy) = (c.0 as f32, c.1 as f32);
                let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
                for &(dx, dy, w) in offsets {
                    let (vp, gxp, gyp) = sample_cubic_grad(
                        &img,
                        cx.floor() + dx + (cx - cx.floor()),
                        cy.floor() + dy + (cy - cy.floor()),
                    );
                    let (vm, gxm, gym) = sample_cubic_grad(
                        &img,
                        cx.floor() - dx + (cx - cx.floor()),
                        cy.floor() - dy + (cy - cy.floor()),
                    );
                    let (w, res) = (w as f64, (vp - vm) as f64);
                    let (jx, jy) = ((gxp - gxm) as f64, (gyp - gym) as f64);
                    a11 += w * jx * jx;
                    a12 += w * jx * jy;
                    a22 += w * jy * jy;
                    b1 += w * jx * res;
                    b2 += w * jy * res;
                }
                let det = a11 * a22 - a12 * a12;
                let step = (-(a22 * b1 - a12 * b2) / det, -(a11 * b2 - a12 * b1) / det);
                let step = (step.0.clamp(-1.0, 1.0), step.1.clamp(-1.0, 1.0));
                c = (c.0 + step.0, c.1 + step.1);
                if step.0 * step.0 + step.1 * step.1 < 1e-8 {
                    break;
                }
            }
            assert_eq!((p.x, p.y), c, "start {start:?}, radius {radius}");
        }
    }

    #[test]
    fn warm_started_tracking_fits_converge_to_the_cold_ones() {
        // A smooth 4 x 4 lattice of X-junctions (tile 10 px, turned by 0.2 rad), point-symmetric
        // about each junction; the predicted corners share an error of (0.35, -0.25) px plus a
        // little of their own. Starting each fit from the mean correction of the earlier ones
        // must end where the fits from the predictions end (within the fits' tolerance: their
        // last step is under 1e-4 px), and on the junctions.
        let (t, th) = (10.0f64, 0.2f64);
        let (c, s) = (th.cos(), th.sin());
        let o = (31.3, 29.6);
        let img = ImageF32::from_fn(90, 90, |x, y| {
            let (dx, dy) = (x as f64 - o.0, y as f64 - o.1);
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            let f = |a: f64| (2.5 * (std::f64::consts::PI * a / t).sin()).tanh();
            (0.5 + 0.4 * f(u) * f(v)) as f32
        });
        let k = 4;
        let idx: Vec<(usize, usize)> = (0..k * k).map(|i| (i % k, i / k)).collect();
        let truth: Vec<Point2> = idx
            .iter()
            .map(|&(i, j)| {
                let (u, v) = (i as f64 * t, j as f64 * t);
                Point2::new(o.0 + c * u - s * v, o.1 + s * u + c * v)
            })
            .collect();
        let start: Vec<Point2> = truth
            .iter()
            .enumerate()
            .map(|(n, p)| {
                let e = 0.02 * ((n * 37 % 11) as f64 / 5.0 - 1.0);
                Point2::new(p.x + 0.35 + e, p.y - 0.25 - e)
            })
            .collect();
        let o = CheckerboardOptions {
            method: Method::Refined,
            ..Default::default()
        };
        let (cold, _) = refine_on_lattice(&img, &start, k, t, &idx, false, &o).unwrap();
        let (warm, _) = refine_on_lattice(&img, &start, k, t, &idx, true, &o).unwrap();
        for ((a, b), p) in cold.iter().zip(&warm).zip(&truth) {
            assert!((a - b).norm() < 1e-5, "{a} {b}");
            assert!((a - p).norm() < 0.02, "{a} {p}");
        }
    }

    #[test]
    fn affine_prediction_of_missing_cells() {
        // Three cells in a row and one off it (where a homography from four cells is
        // degenerate): the affine map is recovered exactly; cells on one line give none.
        let map = |u: f64, v: f64| Point2::new(100.0 + 9.0 * u - 2.0 * v, 50.0 + 1.5 * u + 8.5 * v);
        let g = [(0.0, 1.0), (1.0, 1.0), (2.0, 1.0), (1.0, 0.0)];
        let q: Vec<Point2> = g.iter().map(|&(u, v)| map(u, v)).collect();
        let a = fit_affine(&g, &q).expect("spans the plane");
        for (u, v) in [(0.0, 0.0), (2.0, 2.0), (0.0, 2.0)] {
            assert!((a(u, v) - map(u, v)).norm() < 1e-9);
        }
        assert!(fit_affine(&g[..3], &q[..3]).is_none());
    }

    #[test]
    fn a_lattice_whose_corners_coincide_is_rejected() {
        // A smooth 3 x 3 lattice of X-junctions with a little pixel noise (so that the middle
        // row's fitted corners are not exactly collinear, as in a real frame); the starts of
        // two rows all at one junction, where their fits converge. On a real frame a
        // homography had fitted such corners to 0.016 px (rows 0 and 2 to one point); the
        // lattice must be refused for what it is.
        let t = 10.0f64;
        let o = (31.3, 29.6);
        let img = ImageF32::from_fn(80, 80, |x, y| {
            let (u, v) = (x as f64 - o.0, y as f64 - o.1);
            let f = |a: f64| (2.5 * (std::f64::consts::PI * a / t).sin()).tanh();
            let h = (x as u64 * 73_856_093) ^ (y as u64 * 19_349_663);
            let noise = (h % 1000) as f64 / 1000.0 - 0.5;
            (0.5 + 0.4 * f(u) * f(v) + 0.01 * noise) as f32
        });
        let k = 3;
        let idx: Vec<(usize, usize)> = (0..k * k).map(|i| (i % k, i / k)).collect();
        let at = |i: usize, j: usize| Point2::new(o.0 + t * i as f64, o.1 + t * j as f64);
        let good: Vec<Point2> = idx.iter().map(|&(i, j)| at(i, j)).collect();
        let collapsed: Vec<Point2> = idx
            .iter()
            .map(|&(i, j)| if j == 1 { at(i, 1) } else { at(1, 0) })
            .collect();
        let opts = CheckerboardOptions {
            method: Method::Refined,
            ..Default::default()
        };
        assert!(refine_on_lattice(&img, &good, k, t, &idx, false, &opts).is_ok());
        assert!(matches!(
            refine_on_lattice(&img, &collapsed, k, t, &idx, false, &opts),
            Err(CheckerboardError::CoincidentCorners {
                first: 0,
                second: 1,
                ..
            })
        ));
    }

    #[test]
    fn symmetry_centre_of_a_smooth_saddle_is_found() {
        // A smooth X-junction at a known sub-pixel position, point-symmetric about it. The
        // Keys interpolation error of the samples moves the fitted centre by (0.002, -0.004)
        // px here (by about 0.01 px with edges half as wide): a wrong tap or phase would be
        // off by tenths of a pixel.
        let (cx, cy) = (20.37f64, 18.81f64);
        let img = ImageF32::from_fn(40, 38, |x, y| {
            let (u, v) = (x as f64 - cx, y as f64 - cy);
            let (a, b) = (0.8 * u + 0.6 * v, -0.6 * u + 0.8 * v);
            (0.5 + 0.4 * (a / 3.0).tanh() * (b / 3.0).tanh()) as f32
        });
        let win = SymmetryWindow {
            origin: (3, -2),
            img: img.clone(),
            grads: None,
        };
        let p = win
            .centre(Point2::new(cx + 3.0 + 0.8, cy - 2.0 - 0.6), 5.0)
            .expect("fit");
        assert!(
            (p.x - (cx + 3.0)).abs() < 0.01 && (p.y - (cy - 2.0)).abs() < 0.01,
            "{p:?}"
        );
    }

    #[test]
    fn homography_is_recovered_from_a_lattice() {
        let h = Matrix3::new(5.2, -0.7, 100.3, 0.9, 4.8, 50.1, 1e-3, -2e-3, 1.0);
        let grid: Vec<Point2> = (0..16)
            .map(|i| Point2::new((i % 4) as f64, (i / 4) as f64))
            .collect();
        let img: Vec<Point2> = grid.iter().map(|&g| apply_homography(&h, g)).collect();
        let fit = fit_homography(&grid, &img).unwrap();
        for (g, p) in grid.iter().zip(&img) {
            assert!((apply_homography(&fit, *g) - p).norm() < 1e-9);
        }
    }

    #[test]
    fn smallest_eigenvector_matches_the_full_decomposition() {
        // Noisy DLT systems (the lattice fits' case), an exact one (a singular matrix) and a
        // matrix whose two smallest eigenvalues are close (the fallback's case).
        let h = Matrix3::new(5.2, -0.7, 100.3, 0.9, 4.8, 50.1, 1e-3, -2e-3, 1.0);
        for noise in [0.0, 1e-3, 0.05] {
            let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
            for i in 0..16 {
                let g = Point2::new((i % 4) as f64 / 3.0, (i / 4) as f64 / 3.0);
                let mut q = apply_homography(&h, g) / 50.0;
                q.x += noise * ((i * 7919 % 13) as f64 / 6.0 - 1.0);
                q.y += noise * ((i * 104729 % 11) as f64 / 5.0 - 1.0);
                let r1 = nalgebra::SVector::<f64, 9>::from([
                    -g.x,
                    -g.y,
                    -1.0,
                    0.0,
                    0.0,
                    0.0,
                    q.x * g.x,
                    q.x * g.y,
                    q.x,
                ]);
                let r2 = nalgebra::SVector::<f64, 9>::from([
                    0.0,
                    0.0,
                    0.0,
                    -g.x,
                    -g.y,
                    -1.0,
                    q.y * g.x,
                    q.y * g.y,
                    q.y,
                ]);
                ata += r1 * r1.transpose() + r2 * r2.transpose();
            }
            let eig = nalgebra::SymmetricEigen::new(ata);
            let imin = (0..9)
                .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
                .unwrap();
            let want = eig.eigenvectors.column(imin);
            let got = smallest_eigenvector(&ata).unwrap();
            let d = (got - want).norm().min((got + want).norm());
            assert!(d < 1e-9, "noise {noise}: {d}");
        }
        let m =
            nalgebra::SMatrix::<f64, 9, 9>::from_diagonal(&nalgebra::SVector::<f64, 9>::from([
                3.0,
                2.0,
                1.0,
                1.0 + 1e-9,
                5.0,
                6.0,
                7.0,
                8.0,
                9.0,
            ]));
        let got = smallest_eigenvector(&m).unwrap();
        assert!((got[2].abs() - 1.0).abs() < 1e-12, "{got}");
    }
}
