//! The article's detector, steps 1-4 of §3.1 (see the parent module's docs).

use super::{
    CheckerboardDetection, CheckerboardError, CheckerboardOptions, HarrisStyle, Rect,
    SubpixelSurface, contrast, mean, scaled,
};
use crate::geometry::Point2;
use crate::imgproc::{
    FrameView, ImageF32, binarize, harris_response, harris_response_gaussian, local_maxima_3x3,
    newton_offset, otsu_threshold, quadratic_peak_offset, remove_small_components, sobel,
};

/// The article's steps 1-4 on a frame: corners and centre. `n` is the number of corners to
/// keep (16, 9 or 7 for the article's types; any number for a generic board): the `n`
/// strongest, or all of them when there are fewer but at least [`min_corners`].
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
    // MATLAB's `detectHarrisFeatures` keeps the maxima of at least `MinQuality` (0.01) of the
    // strongest and `selectStrongest(N)` returns up to N of them. On a noise-free frame a board
    // can have fewer corners than N inside the refined ROI (the outline's corners of tiles of
    // the class Otsu merged with the background are outside it): its corners are then all of
    // them, never noise maxima (on a noisy frame those filled the N and moved the mean of the
    // corners). Fewer than `min_tracked_fraction` of N, which would lose the target in the
    // next frame, is an error.
    let strongest = peaks.first().map_or(0.0, |p| p.response);
    let peaks: Vec<_> = peaks
        .into_iter()
        .take_while(|p| p.response >= o.harris_min_quality * strongest)
        .collect();
    let least = min_corners(n, o.min_tracked_fraction);
    if peaks.len() < least || peaks.is_empty() {
        return Err(CheckerboardError::TooFewCorners {
            required: least.max(1),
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
    let n = n.min(peaks.len());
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

/// The least number of corners a detection of `n` may have: `fraction` of them (rounded up), at
/// least one; a tracked target with fewer is lost.
pub(super) fn min_corners(n: usize, fraction: f64) -> usize {
    ((fraction * n as f64).ceil().max(1.0) as usize).min(n.max(1))
}
