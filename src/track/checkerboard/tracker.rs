//! The checkerboard tracker: the reference detection, KLT prediction and template search frame
//! to frame, lost targets and recovered corners.

use super::article::{detect_article, min_corners};
use super::mean;
use super::refined::{centre_from_lines, detect_refined, lattice_centre, refine_on_lattice};
use super::{CheckerboardDetection, CheckerboardError, CheckerboardOptions, contrast, contrast_in};
use crate::geometry::Point2;
use crate::imgproc::{FrameView, ImageF32};
use crate::track::klt::{KltPyramid, PointStatus, track_points};
use crate::track::{LostReason, Method, TrackStatus};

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
    /// Corners tracked in a frame below which the target is lost ([`min_corners`] of the N
    /// asked for).
    required: usize,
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
/// evaluated shifts, `n * n` long (shared by descents from several starts): `Unknown`, `Exact(v)`
/// or `AtLeast(v)` (a sum abandoned once it reached the best so far of its descent, which only
/// falls, so such a shift never wins that descent).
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
        // A shift an earlier descent abandoned is summed in full when a descent stands on it.
        if let Ssd::AtLeast(_) = ssd[by * n + bx] {
            ssd[by * n + bx] = Ssd::Exact(ssd_at(t, win, bx, by));
        }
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
    /// box means, then descents over single-pixel shifts at full resolution ([`descend_ssd`])
    /// from the best coarse shift, from the predicted one (the last displacement) and from the
    /// best coarse shift in another basin, the lowest end winning. A board is periodic: a shift
    /// by a whole number of tiles matches its interior, and on sharp, aliased edges (noise-free
    /// frames, tiles of 4 px, 2 px at half resolution) the coarse level can rank such a shift
    /// first; the full-resolution sums, which see the outline, then tell them apart.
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
        // the others stop summing rows once they exceed the second basin's best so far, which
        // is above the best: the best is the exhaustive search's.
        let win2 = half_resolution(&win);
        let (t2w, t2h) = (self.half.width(), self.half.height());
        let m = radius / 2;
        // Rows from the middle out: the board's rows first, where a wrong shift differs most,
        // the margin's last (the same order for every shift, so the comparison is fair).
        let mid = t2h / 2;
        let mut order: Vec<usize> = (0..t2h).collect();
        order.sort_by_key(|&y| (y.abs_diff(mid), y));
        let centre = ssd_below(
            &self.half,
            &win2,
            m,
            m,
            f64::INFINITY,
            order.iter().copied(),
        )
        .expect("a sum below infinity");
        // The best coarse shift, and the best one at least two coarse steps from it (another
        // basin of the SSD), each (value, full-resolution shift).
        let mut coarse = (centre, 2 * m, 2 * m);
        let mut other: Option<(f64, usize, usize)> = None;
        let apart =
            |a: (usize, usize), b: (usize, usize)| a.0.abs_diff(b.0).max(a.1.abs_diff(b.1)) >= 4;
        let mut seen: Vec<(f64, usize, usize)> = Vec::new();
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
                let limit = other.map_or(f64::INFINITY, |o| o.0);
                if let Some(v) = ssd_below(&self.half, &win2, sx, sy, limit, order.iter().copied())
                {
                    seen.push((v, 2 * sx, 2 * sy));
                    if v < coarse.0 {
                        coarse = (v, 2 * sx, 2 * sy);
                    }
                    // The second basin: the best of the shifts seen apart from the best one.
                    other = seen
                        .iter()
                        .filter(|c| apart((c.1, c.2), (coarse.1, coarse.2)))
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                        .copied();
                }
            }
        }
        let mut ssd = vec![Ssd::Unknown; n * n];
        let mut starts = vec![(coarse.1, coarse.2), (radius, radius)];
        starts.extend(other.map(|o| (o.1, o.2)));
        let mut ends: Vec<(f64, usize, usize)> = Vec::new();
        for start in starts {
            if ends.iter().any(|e| (e.1, e.2) == start) {
                continue;
            }
            let (x, y) = descend_ssd(&self.img, &win, n, start, &mut ssd);
            ends.push((ssd[y * n + x].exact(), x, y));
        }
        let (_, bx, by) = ends
            .into_iter()
            .reduce(|a, b| if b.0 < a.0 { b } else { a })
            .expect("at least one descent");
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
            required: min_corners(n_corners, options.min_tracked_fraction),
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

    /// Tracks the target into the next frame; a lost target is searched for again at its last
    /// tracked centre ([`CheckerboardTracker::track_predicted`]).
    pub fn track(&mut self, frame: &dyn FrameView) -> CheckerboardFrame {
        self.track_predicted(frame, None)
    }

    /// True while the target is lost (its last frame reported `Lost`).
    pub fn is_lost(&self) -> bool {
        self.lost.is_some()
    }

    /// The centre in the last frame the target was tracked in.
    pub fn last_centre(&self) -> Point2 {
        match &self.template {
            Some(t) => Point2::new(
                self.reference.centre.x + t.displacement.0,
                self.reference.centre.y + t.displacement.1,
            ),
            None => self.centre,
        }
    }

    /// Tracks the target into the next frame. While it is lost, it is searched for again,
    /// centred on `predicted` (where other targets' motion puts it in this frame) or else on
    /// its last tracked centre, and re-acquired ([`TrackStatus::Reacquired`]) when it is found
    /// there as it was last seen: the refined method by the reference template and the lattice
    /// fit, the article's by its detector whose corners must match, in one translation, at
    /// least [`CheckerboardOptions::min_tracked_fraction`] of the corners last tracked.
    /// `predicted` is not used while the target is tracked.
    pub fn track_predicted(
        &mut self,
        frame: &dyn FrameView,
        predicted: Option<Point2>,
    ) -> CheckerboardFrame {
        self.frame += 1;
        let nan = Point2::new(f64::NAN, f64::NAN);
        if let Some(status) = self.lost.clone() {
            let at = predicted
                .filter(|p| p.x.is_finite() && p.y.is_finite())
                .unwrap_or_else(|| self.last_centre());
            if let Some(r) = self.reacquire(frame, at, &status) {
                return r;
            }
            return CheckerboardFrame {
                frame: self.frame,
                centre: nan,
                corners: vec![nan; self.points.len()],
                point_status: vec![None; self.points.len()],
                status,
                warning: None,
            };
        }
        let valid_pts = self.valid_points();
        if !self.inside(frame, &valid_pts) {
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
        let required = self.required;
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

    /// The target must stay inside the frame with room for the KLT window around `points`.
    fn inside(&self, frame: &dyn FrameView, points: &[Point2]) -> bool {
        let guard = (self.options.klt.window / 2 + 2) as f64;
        let (w, h) = (frame.width() as f64, frame.height() as f64);
        points.iter().all(|p| {
            p.x >= guard && p.y >= guard && p.x <= w - 1.0 - guard && p.y <= h - 1.0 - guard
        })
    }

    /// A lost target searched for centred on `at`: the frame's report when it is found (status
    /// `Reacquired`, the warning saying so), `None` (and the loss `lost` kept) otherwise.
    fn reacquire(
        &mut self,
        frame: &dyn FrameView,
        at: Point2,
        lost: &TrackStatus,
    ) -> Option<CheckerboardFrame> {
        let TrackStatus::Lost {
            frame: lost_frame, ..
        } = *lost
        else {
            return None;
        };
        let shift = (at.x - self.last_centre().x, at.y - self.last_centre().y);
        let expected: Vec<Point2> = if self.options.method == Method::Refined {
            let d = (
                at.x - self.reference.centre.x,
                at.y - self.reference.centre.y,
            );
            self.reference
                .corners
                .iter()
                .map(|p| Point2::new(p.x + d.0, p.y + d.1))
                .collect()
        } else {
            self.points_or_reference()
                .iter()
                .map(|p| Point2::new(p.x + shift.0, p.y + shift.1))
                .collect()
        };
        if !self.inside(frame, &expected) {
            return None;
        }
        self.lost = None;
        let r = match self.options.method {
            Method::Refined => {
                let t = self
                    .template
                    .as_mut()
                    .expect("refined tracker has a template");
                let last = t.displacement;
                t.displacement = (
                    at.x - self.reference.centre.x,
                    at.y - self.reference.centre.y,
                );
                let r = self.track_refined(frame);
                if !r.status.is_tracked() {
                    self.template.as_mut().expect("template").displacement = last;
                }
                r.status.is_tracked().then_some(r)
            }
            Method::Article => self.reacquire_article(frame, at),
        };
        let Some(mut r) = r else {
            self.lost = Some(lost.clone());
            return None;
        };
        r.status = TrackStatus::Reacquired { lost_frame };
        r.warning = Some(format!(
            "checkerboard target (reference centre {:.2}, {:.2}) re-acquired in frame {} (lost since frame {lost_frame})",
            self.reference.centre.x, self.reference.centre.y, self.frame
        ));
        Some(r)
    }

    /// Article: the corners last tracked (each at its last position, a dropped one at its offset
    /// from the centre when it was dropped) tracked by KLT from the last tracked frame into this
    /// one, starting from their positions moved by the predicted shift (`at` less the last
    /// centre), or when that fails by the shift of the article's detector (steps 1-4, in a
    /// coarse ROI centred on `at`) whose corners match most of them in one translation. The
    /// target is found when at least `min_tracked_fraction` of the corners are tracked (the
    /// forward-backward check) and move together, within `recover_radius_px` of their median
    /// displacement, over a window of enough contrast; the centre moves by their mean
    /// displacement, as in any frame, and the others count as dropped.
    fn reacquire_article(
        &mut self,
        frame: &dyn FrameView,
        at: Point2,
    ) -> Option<CheckerboardFrame> {
        let n = self.points.len();
        let c = self.centre;
        let slots: Vec<Point2> = (0..n)
            .map(|i| {
                let (ox, oy) = if self.valid[i] {
                    (self.points[i].x - c.x, self.points[i].y - c.y)
                } else {
                    self.dropped[i].unwrap_or((
                        self.reference.corners[i].x - self.reference.centre.x,
                        self.reference.corners[i].y - self.reference.centre.y,
                    ))
                };
                Point2::new(c.x + ox, c.y + oy)
            })
            .collect();
        let predicted = (at.x - c.x, at.y - c.y);
        if let Some(r) = self.klt_from_last(frame, &slots, predicted) {
            return Some(r);
        }
        let s = self.detected_shift(frame, at, &slots)?;
        self.klt_from_last(frame, &slots, s)
    }

    /// The translation from `slots` to the article detector's corners in a coarse ROI centred on
    /// `at` that puts most of them within `recover_radius_px` of one (the one nearest the shift
    /// to `at` on a tie); `None` when the detector fails or fewer than the required match.
    fn detected_shift(
        &self,
        frame: &dyn FrameView,
        at: Point2,
        slots: &[Point2],
    ) -> Option<(f64, f64)> {
        let det = detect_article(frame, at, slots.len(), &self.options).ok()?;
        let r2 = self.options.recover_radius_px.powi(2);
        let d2 = |a: Point2, b: Point2| (a.x - b.x).powi(2) + (a.y - b.y).powi(2);
        let count = |s: (f64, f64)| {
            let mut used = vec![false; det.corners.len()];
            let mut count = 0usize;
            for q in slots {
                let q = Point2::new(q.x + s.0, q.y + s.1);
                let best = det
                    .corners
                    .iter()
                    .enumerate()
                    .filter(|(j, p)| !used[*j] && d2(**p, q) <= r2)
                    .min_by(|a, b| d2(*a.1, q).total_cmp(&d2(*b.1, q)));
                if let Some((j, _)) = best {
                    used[j] = true;
                    count += 1;
                }
            }
            count
        };
        let c = self.centre;
        let predicted = (at.x - c.x, at.y - c.y);
        let mut best: Option<(usize, f64, (f64, f64))> = None;
        for q in slots {
            for p in &det.corners {
                let s = (p.x - q.x, p.y - q.y);
                let k = count(s);
                let off = (s.0 - predicted.0).hypot(s.1 - predicted.1);
                if best.is_none_or(|(bk, bo, _)| k > bk || (k == bk && off < bo)) {
                    best = Some((k, off, s));
                }
            }
        }
        let (k, _, s) = best?;
        (k >= self.required).then_some(s)
    }

    /// KLT of `slots` (positions in the last tracked frame) from that frame's pyramid into
    /// `frame`, each starting from its position moved by `shift`; see
    /// [`CheckerboardTracker::reacquire_article`].
    fn klt_from_last(
        &mut self,
        frame: &dyn FrameView,
        slots: &[Point2],
        shift: (f64, f64),
    ) -> Option<CheckerboardFrame> {
        let n = slots.len();
        let guesses: Vec<Point2> = slots
            .iter()
            .map(|q| Point2::new(q.x + shift.0, q.y + shift.1))
            .collect();
        if !self.inside(frame, &guesses) {
            return None;
        }
        let mut cover = slots.to_vec();
        cover.extend(guesses.iter().copied());
        let levels = self.options.klt.levels;
        let (origin, cw, ch) = pyramid_window(&cover, self.options.read_margin(), levels);
        let next = KltPyramid::from_frame(frame, origin, cw, ch, levels);
        let (to, tw, th) = window_around(&guesses, self.options.klt.window / 2);
        let contrast_here = contrast(&next.base().crop(to.0 - origin.0, to.1 - origin.1, tw, th));
        if contrast_here < self.options.min_contrast {
            return None;
        }
        let prev = self
            .prev
            .as_ref()
            .expect("the article's tracker keeps its last pyramid");
        let tracked = track_points(prev, &next, slots, Some(&guesses), &self.options.klt);
        let moved: Vec<Option<(f64, f64)>> = tracked
            .iter()
            .zip(slots)
            .map(|((q, st), p)| st.is_tracked().then(|| (q.x - p.x, q.y - p.y)))
            .collect();
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied()
        };
        let mx = median(moved.iter().flatten().map(|d| d.0).collect())?;
        let my = median(moved.iter().flatten().map(|d| d.1).collect())?;
        let r = self.options.recover_radius_px;
        let keep: Vec<bool> = moved
            .iter()
            .map(|d| d.is_some_and(|d| (d.0 - mx).hypot(d.1 - my) <= r))
            .collect();
        let kept = keep.iter().filter(|k| **k).count();
        if kept < self.required {
            return None;
        }
        let c = self.centre;
        let nan = Point2::new(f64::NAN, f64::NAN);
        let (mut sx, mut sy) = (0.0, 0.0);
        let mut points = vec![nan; n];
        for i in 0..n {
            if keep[i] {
                let q = tracked[i].0;
                sx += q.x - slots[i].x;
                sy += q.y - slots[i].y;
                points[i] = q;
                self.valid[i] = true;
                self.dropped[i] = None;
            } else {
                self.valid[i] = false;
                self.dropped[i] = Some((slots[i].x - c.x, slots[i].y - c.y));
            }
        }
        let centre = if self.options.recover_corners {
            Point2::new(c.x + sx / kept as f64, c.y + sy / kept as f64)
        } else {
            let v: Vec<Point2> = points.iter().copied().filter(|p| p.x.is_finite()).collect();
            mean(&v)
        };
        self.prev = Some(next);
        self.points = points.clone();
        self.centre = centre;
        Some(CheckerboardFrame {
            frame: self.frame,
            centre,
            point_status: tracked.into_iter().map(|(_, st)| Some(st)).collect(),
            corners: points,
            status: TrackStatus::Tracked,
            warning: None,
        })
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

    /// The corners KLT still tracks.
    fn valid_points(&self) -> Vec<Point2> {
        self.points
            .iter()
            .zip(&self.valid)
            .filter(|(_, v)| **v)
            .map(|(p, _)| *p)
            .collect()
    }

    fn points_or_reference(&self) -> Vec<Point2> {
        let v = self.valid_points();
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
}
