//! Pyramidal Kanade-Lucas-Tomasi point tracking (Bouguet's formulation, as OpenCV's
//! `calcOpticalFlowPyrLK`), with a per-point status and an optional forward-backward check.
//!
//! Each image is a window of the frame ([`KltPyramid`] keeps where it lies), so a tracker reads
//! only the pixels near its target. Derivatives are the 3 x 3 Scharr operator divided by 32
//! (intensity per pixel); intensities are sampled bilinearly with pixel centres at integers.

use crate::geometry::Point2;
use crate::imgproc::{FrameView, ImageF32, build_pyramid_owned, reflect101};

/// Options of [`track_points`]; the defaults are OpenCV's (`winSize` 21 x 21, `maxLevel` 3,
/// 30 iterations or a step under 0.01 px, `minEigThreshold` 1e-4).
#[derive(Debug, Clone, PartialEq)]
pub struct KltOptions {
    /// Side of the square integration window, pixels (odd).
    pub window: usize,
    /// Pyramid levels above the full-resolution image (at most: as OpenCV, a level smaller than
    /// the window in either direction is not used).
    pub levels: usize,
    /// Most Gauss-Newton iterations per level.
    pub max_iterations: usize,
    /// Stop when the update is shorter than this, pixels of the level.
    pub epsilon: f32,
    /// Smallest eigenvalue of the gradient matrix divided by the window's pixel count, in
    /// OpenCV's units (gradients of 8-bit intensities, `Σ g² / 1024`, although our gray is in
    /// `[0, 1]`: the conversion is made inside); below it a level is
    /// skipped, and at full resolution the point is refused.
    pub min_eigen: f32,
    /// Forward-backward check: a point whose backward track misses its start by more than this
    /// (pixels) is refused. `None` skips the check.
    pub forward_backward_px: Option<f32>,
}

impl Default for KltOptions {
    fn default() -> Self {
        KltOptions {
            window: 21,
            levels: 3,
            max_iterations: 30,
            epsilon: 0.01,
            min_eigen: 1e-4,
            forward_backward_px: Some(0.5),
        }
    }
}

/// The outcome of tracking one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointStatus {
    /// Tracked; the forward-backward error (pixels; 0 when the check is off).
    Tracked {
        /// Distance between the start and the backward track of the result, pixels.
        forward_backward_error: f32,
    },
    /// The point's window left the image window at some level.
    OutOfImage,
    /// The gradient matrix is too weak (flat or edge-only window).
    SmallEigenvalue {
        /// Its normalised smallest eigenvalue.
        eigenvalue: f32,
    },
    /// The forward-backward check failed.
    ForwardBackward {
        /// The forward-backward error, pixels.
        error: f32,
    },
}

impl PointStatus {
    /// True when tracked.
    pub fn is_tracked(&self) -> bool {
        matches!(self, PointStatus::Tracked { .. })
    }
}

/// An image pyramid of a window of a frame, with its Scharr derivatives.
#[derive(Debug, Clone)]
pub struct KltPyramid {
    /// Frame coordinates of the window's top-left pixel.
    pub origin: (isize, isize),
    levels: Vec<ImageF32>,
    grads: Vec<(ImageF32, ImageF32)>,
}

/// The 3 x 3 Scharr derivatives divided by 32, borders reflected (`BORDER_REFLECT_101`), one
/// row at a time (interior columns without index reflection).
fn scharr(img: &ImageF32) -> (ImageF32, ImageF32) {
    let (w, h) = (img.width(), img.height());
    let mut gx = ImageF32::new(w, h, 0.0);
    let mut gy = ImageF32::new(w, h, 0.0);
    const S: f32 = 1.0 / 32.0;
    for y in 0..h {
        let a = img.row(reflect101(y as isize - 1, h));
        let b = img.row(y);
        let c = img.row(reflect101(y as isize + 1, h));
        let ox = &mut gx.data_mut()[y * w..(y + 1) * w];
        let at = |x: usize| {
            let xm = reflect101(x as isize - 1, w);
            let xp = reflect101(x as isize + 1, w);
            let dx = 3.0 * (a[xp] - a[xm]) + 10.0 * (b[xp] - b[xm]) + 3.0 * (c[xp] - c[xm]);
            let dy = 3.0 * (c[xm] - a[xm]) + 10.0 * (c[x] - a[x]) + 3.0 * (c[xp] - a[xp]);
            (dx * S, dy * S)
        };
        if w >= 3 {
            for x in 1..w - 1 {
                ox[x] = (3.0 * (a[x + 1] - a[x - 1])
                    + 10.0 * (b[x + 1] - b[x - 1])
                    + 3.0 * (c[x + 1] - c[x - 1]))
                    * S;
            }
        }
        let (d0, _) = at(0);
        ox[0] = d0;
        let (dl, _) = at(w - 1);
        ox[w - 1] = dl;
        let oy = &mut gy.data_mut()[y * w..(y + 1) * w];
        if w >= 3 {
            for x in 1..w - 1 {
                oy[x] = (3.0 * (c[x - 1] - a[x - 1])
                    + 10.0 * (c[x] - a[x])
                    + 3.0 * (c[x + 1] - a[x + 1]))
                    * S;
            }
        }
        let (_, e0) = at(0);
        oy[0] = e0;
        let (_, el) = at(w - 1);
        oy[w - 1] = el;
    }
    (gx, gy)
}

/// `(Σ a b, Σ a c)` over equal-length slices, summed in order (the forward-backward check and
/// the minimum-eigenvalue test of near-edge points are sensitive to the rounding of these sums,
/// so they are kept exactly as a plain loop computes them).
#[inline]
fn dot2(a: &[f32], b: &[f32], c: &[f32]) -> (f32, f32) {
    let (mut tb, mut tc) = (0.0f32, 0.0f32);
    for ((x, y), z) in a.iter().zip(b).zip(c) {
        tb += x * y;
        tc += x * z;
    }
    (tb, tc)
}

/// `(Σ a², Σ a b, Σ b²)`, summed in order as [`dot2`].
#[inline]
fn gram(a: &[f32], b: &[f32]) -> (f32, f32, f32) {
    let mut t = (0.0f32, 0.0f32, 0.0f32);
    for (x, y) in a.iter().zip(b) {
        t.0 += x * x;
        t.1 += x * y;
        t.2 += y * y;
    }
    t
}

/// Per-call scratch windows of [`track_one`] (allocated once per [`track_points`] call).
struct Scratch {
    iwin: Vec<f32>,
    gxw: Vec<f32>,
    gyw: Vec<f32>,
    jwin: Vec<f32>,
    diff: Vec<f32>,
}

impl Scratch {
    fn new(n: usize) -> Scratch {
        Scratch {
            iwin: vec![0.0; n],
            gxw: vec![0.0; n],
            gyw: vec![0.0; n],
            jwin: vec![0.0; n],
            diff: vec![0.0; n],
        }
    }
}

impl KltPyramid {
    /// The pyramid of `window`, whose top-left pixel is `origin` in the frame.
    pub fn new(window: ImageF32, origin: (isize, isize), levels: usize) -> KltPyramid {
        let levels = build_pyramid_owned(window, levels);
        let grads = levels.iter().map(scharr).collect();
        KltPyramid {
            origin,
            levels,
            grads,
        }
    }

    /// The pyramid of the `w × h` window of `frame` at `origin`.
    pub fn from_frame(
        frame: &dyn FrameView,
        origin: (isize, isize),
        w: usize,
        h: usize,
        levels: usize,
    ) -> KltPyramid {
        KltPyramid::new(frame.crop(origin.0, origin.1, w, h), origin, levels)
    }

    /// Number of images (levels + 1, or fewer for a small window).
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Always false (a pyramid has its base image).
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }

    /// The full-resolution window.
    pub fn base(&self) -> &ImageF32 {
        &self.levels[0]
    }
}

/// Bilinear samples of the `(2 half + 1)²` window centred at `(x, y)` (row-major into `out`).
/// The interpolation weights are the same for every pixel of the window, so they are computed
/// once; a window inside the image reads rows directly, otherwise borders are replicated.
fn sample_window(img: &ImageF32, x: f32, y: f32, half: isize, out: &mut [f32]) {
    let (x0, y0) = (x.floor(), y.floor());
    let (ax, ay) = (x - x0, y - y0);
    let (w00, w10, w01, w11) = (
        (1.0 - ax) * (1.0 - ay),
        ax * (1.0 - ay),
        (1.0 - ax) * ay,
        ax * ay,
    );
    let (xi, yi) = (x0 as isize - half, y0 as isize - half);
    let side = (2 * half + 1) as usize;
    let (w, h) = (img.width() as isize, img.height() as isize);
    if xi >= 0 && yi >= 0 && xi + (side as isize) < w && yi + (side as isize) < h {
        let data = img.data();
        let stride = img.width();
        for r in 0..side {
            let base = (yi as usize + r) * stride + xi as usize;
            let row0 = &data[base..base + side + 1];
            let row1 = &data[base + stride..base + stride + side + 1];
            let o = &mut out[r * side..(r + 1) * side];
            for c in 0..side {
                o[c] = w00 * row0[c] + w10 * row0[c + 1] + w01 * row1[c] + w11 * row1[c + 1];
            }
        }
    } else {
        // Border replication = clamped indices, the same as `sample_bilinear` at each pixel.
        let xs: Vec<usize> = (0..=side as isize)
            .map(|c| (xi + c).clamp(0, w - 1) as usize)
            .collect();
        let ys: Vec<usize> = (0..=side as isize)
            .map(|r| (yi + r).clamp(0, h - 1) as usize)
            .collect();
        let data = img.data();
        let stride = img.width();
        for r in 0..side {
            let (b0, b1) = (ys[r] * stride, ys[r + 1] * stride);
            for c in 0..side {
                let (c0, c1) = (xs[c], xs[c + 1]);
                out[r * side + c] = w00 * data[b0 + c0]
                    + w10 * data[b0 + c1]
                    + w01 * data[b1 + c0]
                    + w11 * data[b1 + c1];
            }
        }
    }
}

fn inside(img: &ImageF32, x: f32, y: f32, half: f32) -> bool {
    x - half >= 0.0
        && y - half >= 0.0
        && x + half <= img.width() as f32 - 1.0
        && y + half <= img.height() as f32 - 1.0
}

/// Tracks one point from `prev` to `next`, starting from the guess `guess` (frame coordinates).
fn track_one(
    prev: &KltPyramid,
    next: &KltPyramid,
    p: Point2,
    guess: Point2,
    o: &KltOptions,
    sc: &mut Scratch,
) -> Result<Point2, PointStatus> {
    let half = (o.window / 2) as isize;
    let n = ((2 * half + 1) * (2 * half + 1)) as f32;
    // As OpenCV's `buildOpticalFlowPyramid`, a level is used only while both images are larger
    // than the window (a coarser level would hold little more than replicated border).
    let side = (2 * half + 1) as usize;
    let fits = |l: usize| {
        [&prev.levels[l], &next.levels[l]]
            .iter()
            .all(|i| i.width() > side && i.height() > side)
    };
    let top = (1..prev.len().min(next.len()))
        .take_while(|&l| fits(l))
        .last()
        .unwrap_or(0);
    // Displacement carried between levels, in pixels of the current level.
    let d0 = ((guess.x - p.x) as f32, (guess.y - p.y) as f32);
    let mut g = (d0.0 / (1 << top) as f32, d0.1 / (1 << top) as f32);
    let Scratch {
        iwin,
        gxw,
        gyw,
        jwin,
        diff,
    } = sc;
    for level in (0..=top).rev() {
        let s = 1.0 / (1 << level) as f32;
        let (ip, (gx, gy)) = (&prev.levels[level], &prev.grads[level]);
        let jn = &next.levels[level];
        let px = (p.x as f32 - prev.origin.0 as f32) * s;
        let py = (p.y as f32 - prev.origin.1 as f32) * s;
        // Offset between the two windows' origins at this level.
        let ox = (prev.origin.0 - next.origin.0) as f32 * s;
        let oy = (prev.origin.1 - next.origin.1) as f32 * s;
        // At level 0 the whole window must lie in the image; at coarser levels the point must,
        // and samples outside replicate the border (OpenCV pads its pyramids).
        let need = if level == 0 { half as f32 } else { 0.0 };
        if !inside(ip, px, py, need) {
            if level == 0 {
                return Err(PointStatus::OutOfImage);
            }
            g = (2.0 * g.0, 2.0 * g.1);
            continue;
        }
        sample_window(ip, px, py, half, iwin);
        sample_window(gx, px, py, half, gxw);
        sample_window(gy, px, py, half, gyw);
        let (a11, a12, a22) = gram(gxw, gyw);
        let det = a11 * a22 - a12 * a12;
        // OpenCV's units: raw Scharr (32 x the derivative of 8-bit intensities) products
        // scaled by 2^-20, i.e. Σ g² / 1024 for our derivatives g; then divided by the
        // window's pixel count. Our gray is in [0, 1], so g is 1/255 of the 8-bit derivative.
        let scale = 255.0 * 255.0 / 1024.0;
        let min_eig =
            (a11 + a22 - ((a11 - a22) * (a11 - a22) + 4.0 * a12 * a12).sqrt()) / (2.0 * n) * scale;
        if min_eig < o.min_eigen || det.abs() <= 1e-12 * (a11 + a22) * (a11 + a22) {
            if level == 0 {
                return Err(PointStatus::SmallEigenvalue {
                    eigenvalue: min_eig,
                });
            }
            // As OpenCV: a coarse level without texture keeps the guess and passes it down.
            g = (2.0 * g.0, 2.0 * g.1);
            continue;
        }
        let mut v = (0.0f32, 0.0f32);
        let mut prev_delta = (0.0f32, 0.0f32);
        for it in 0..o.max_iterations {
            let qx = px + ox + g.0 + v.0;
            let qy = py + oy + g.1 + v.1;
            if !inside(jn, qx, qy, need) {
                return Err(PointStatus::OutOfImage);
            }
            sample_window(jn, qx, qy, half, jwin);
            for ((d, i), j) in diff.iter_mut().zip(iwin.iter()).zip(jwin.iter()) {
                *d = i - j;
            }
            let (b1, b2) = dot2(diff, gxw, gyw);
            let delta = ((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det);
            v.0 += delta.0;
            v.1 += delta.1;
            if delta.0 * delta.0 + delta.1 * delta.1 <= o.epsilon * o.epsilon {
                break;
            }
            // OpenCV: an oscillation between two positions is resolved by taking the middle.
            if it > 0
                && (delta.0 + prev_delta.0).abs() < 0.01
                && (delta.1 + prev_delta.1).abs() < 0.01
            {
                v.0 -= 0.5 * delta.0;
                v.1 -= 0.5 * delta.1;
                break;
            }
            prev_delta = delta;
        }
        if level > 0 {
            g = (2.0 * (g.0 + v.0), 2.0 * (g.1 + v.1));
        } else {
            g = (g.0 + v.0, g.1 + v.1);
        }
    }
    Ok(Point2::new(p.x + g.0 as f64, p.y + g.1 as f64))
}

/// Tracks `points` (frame coordinates) from the window pyramid `prev` to `next`, each starting
/// from its own position (zero-motion guess) or from `guesses` when given. Returns the tracked
/// positions (NaN where refused) and a status per point.
pub fn track_points(
    prev: &KltPyramid,
    next: &KltPyramid,
    points: &[Point2],
    guesses: Option<&[Point2]>,
    options: &KltOptions,
) -> Vec<(Point2, PointStatus)> {
    let nan = Point2::new(f64::NAN, f64::NAN);
    let side = 2 * (options.window / 2) + 1;
    let mut sc = Scratch::new(side * side);
    points
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let guess = guesses.map_or(p, |g| g[i]);
            match track_one(prev, next, p, guess, options, &mut sc) {
                Err(s) => (nan, s),
                Ok(q) => match options.forward_backward_px {
                    None => (
                        q,
                        PointStatus::Tracked {
                            forward_backward_error: 0.0,
                        },
                    ),
                    Some(limit) => match track_one(next, prev, q, p, options, &mut sc) {
                        Err(s) => (nan, s),
                        Ok(back) => {
                            let e = ((back - p).norm()) as f32;
                            if e > limit {
                                (nan, PointStatus::ForwardBackward { error: e })
                            } else {
                                (
                                    q,
                                    PointStatus::Tracked {
                                        forward_backward_error: e,
                                    },
                                )
                            }
                        }
                    },
                },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blob(cx: f64, cy: f64) -> ImageF32 {
        // A smooth, well-textured pattern: two crossed Gaussian-modulated ramps.
        ImageF32::from_fn(96, 96, |x, y| {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            let r2 = (dx * dx + dy * dy) / (2.0 * 12.0 * 12.0);
            ((40.0 + 150.0 * (-r2).exp() * (0.5 + 0.5 * (0.3 * dx).sin() * (0.25 * dy).cos()))
                / 255.0) as f32
        })
    }

    #[test]
    fn recovers_a_smooth_subpixel_translation() {
        let a = blob(48.0, 48.0);
        let b = blob(48.0 + 3.37, 48.0 - 2.21);
        let pa = KltPyramid::new(a, (0, 0), 3);
        let pb = KltPyramid::new(b, (0, 0), 3);
        let pts = [Point2::new(48.0, 48.0), Point2::new(44.0, 52.0)];
        let out = track_points(&pa, &pb, &pts, None, &KltOptions::default());
        for ((q, s), p) in out.iter().zip(&pts) {
            assert!(s.is_tracked(), "{s:?}");
            assert!(
                (q.x - p.x - 3.37).abs() < 0.02 && (q.y - p.y + 2.21).abs() < 0.02,
                "{q:?}"
            );
        }
    }

    #[test]
    fn windows_at_different_origins_agree_with_the_frame() {
        let a = blob(48.0, 48.0);
        let b = blob(50.5, 47.25);
        let pa = KltPyramid::new(a.crop(10, 12, 70, 72), (10, 12), 2);
        let pb = KltPyramid::new(b.crop(14, 8, 70, 72), (14, 8), 2);
        let out = track_points(
            &pa,
            &pb,
            &[Point2::new(48.0, 48.0)],
            None,
            &KltOptions::default(),
        );
        let (q, s) = out[0];
        assert!(s.is_tracked());
        assert!(
            (q.x - 50.5).abs() < 0.03 && (q.y - 47.25).abs() < 0.03,
            "{q:?}"
        );
    }

    #[test]
    fn levels_smaller_than_the_window_are_not_used() {
        // OpenCV's rule: a 96 px window gives levels of 48, 24 and 12 px; with a 21 px window
        // the 12 px level is not used, so asking for 3 levels is asking for 2, to the bit.
        let a = blob(48.0, 48.0);
        let b = blob(48.9, 47.6);
        let pts = [Point2::new(48.0, 48.0), Point2::new(40.0, 55.0)];
        let run = |levels: usize| {
            let pa = KltPyramid::new(a.clone(), (0, 0), levels);
            let pb = KltPyramid::new(b.clone(), (0, 0), levels);
            track_points(&pa, &pb, &pts, None, &KltOptions::default())
        };
        assert_eq!(run(3), run(2));
        assert_ne!(run(2), run(1));
    }

    #[test]
    fn a_small_target_in_a_tight_window_is_tracked_for_many_frames() {
        // A 20 px, 4 x 4 checkerboard drifting by sub-pixel steps, read through 60 x 60 windows
        // (20 px around its corners, a tight crop like the article tracker's): the 3 levels
        // asked for would put a 21 px window on levels of 15 and 8 px. Every corner stays tracked, and
        // within 0.1 px of the truth after 200 frames (frame-to-frame tracking accumulates).
        let board = |cx: f64, cy: f64| {
            ImageF32::from_fn(220, 220, |x, y| {
                let mut acc = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let u = (x as f64 - 0.375 + 0.25 * sx as f64 - cx) / 5.0;
                        let v = (y as f64 - 0.375 + 0.25 * sy as f64 - cy) / 5.0;
                        let inside = u.abs() < 2.0 && v.abs() < 2.0;
                        let dark = inside
                            && ((u + 2.0).floor() as i64 + (v + 2.0).floor() as i64) % 2 == 0;
                        acc += if !inside {
                            0.55
                        } else if dark {
                            0.1
                        } else {
                            0.9
                        };
                    }
                }
                (acc / 16.0) as f32
            })
        };
        let path = |k: usize| {
            let t = k as f64;
            (
                110.0 + 6.0 * (0.031 * t).sin(),
                110.0 + 4.0 * (0.047 * t).cos(),
            )
        };
        let (c0x, c0y) = path(0);
        let mut pts: Vec<Point2> = (-1..=1)
            .flat_map(|j| {
                (-1..=1).map(move |i| Point2::new(c0x + 5.0 * i as f64, c0y + 5.0 * j as f64))
            })
            .collect();
        let window = |c: (f64, f64)| ((c.0 as isize - 30, c.1 as isize - 30), 60, 60);
        let (o, w, h) = window((c0x, c0y));
        let mut prev = KltPyramid::new(board(c0x, c0y).crop(o.0, o.1, w, h), o, 3);
        for k in 1..=200 {
            let c = path(k);
            let (o, w, h) = window(path(k - 1));
            let next = KltPyramid::new(board(c.0, c.1).crop(o.0, o.1, w, h), o, 3);
            let out = track_points(&prev, &next, &pts, None, &KltOptions::default());
            for (i, (q, s)) in out.iter().enumerate() {
                assert!(s.is_tracked(), "frame {k} corner {i}: {s:?}");
                pts[i] = *q;
            }
            prev = next;
        }
        let c = path(200);
        for (i, p) in pts.iter().enumerate() {
            let (ex, ey) = (c.0 - c0x, c.1 - c0y);
            let (gx, gy) = (
                c0x + 5.0 * (i % 3) as f64 - 5.0,
                c0y + 5.0 * (i / 3) as f64 - 5.0,
            );
            assert!(
                (p.x - gx - ex).abs() < 0.1 && (p.y - gy - ey).abs() < 0.1,
                "corner {i}: {p:?} vs ({}, {})",
                gx + ex,
                gy + ey
            );
        }
    }

    #[test]
    fn a_flat_window_is_refused() {
        let f = ImageF32::new(64, 64, 100.0 / 255.0);
        let p = KltPyramid::new(f.clone(), (0, 0), 2);
        let out = track_points(
            &p,
            &p,
            &[Point2::new(32.0, 32.0)],
            None,
            &KltOptions::default(),
        );
        assert!(matches!(out[0].1, PointStatus::SmallEigenvalue { .. }));
        assert!(out[0].0.x.is_nan());
    }
}

#[cfg(test)]
mod window_tests {
    use super::*;

    #[test]
    fn window_sampling_matches_bilinear_everywhere() {
        let img = ImageF32::from_fn(17, 13, |x, y| {
            ((x * 7 + y * 13) % 11) as f32 + 0.1 * x as f32
        });
        let mut out = vec![0.0; 49];
        for &(x, y) in &[
            (8.3f32, 6.7f32),
            (1.2, 1.9),
            (-2.5, 3.25),
            (15.9, 12.4),
            (3.0, 3.0),
        ] {
            sample_window(&img, x, y, 3, &mut out);
            for r in 0..7 {
                for c in 0..7 {
                    let want = img.sample_bilinear(x + c as f32 - 3.0, y + r as f32 - 3.0);
                    assert!((out[r * 7 + c] - want).abs() < 1e-4, "({x}, {y}) {r} {c}");
                }
            }
        }
    }
}
