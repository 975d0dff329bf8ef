//! The refined detector: symmetry centres put on a fitted lattice, the lattice-line centre and
//! the saddle-contrast check (see the parent module's docs).

use nalgebra::{Matrix3, Vector2};

use super::article::detect_article;
use super::homography::{apply_homography, fit_affine, fit_homography};
use super::symmetry::{SymmetryDisk, SymmetryWindow, grid_orientation, sample_cubic};
use super::{CheckerboardDetection, CheckerboardError, CheckerboardOptions, Lattice, contrast};
use crate::geometry::Point2;
use crate::imgproc::FrameView;
use crate::track::edges;

/// Symmetry refinement of `start` corners and the lattice fit. `indices` are the lattice
/// indices of the starting corners; `warm_start`: `start` is a tracking prediction (see below).
pub(super) fn refine_on_lattice(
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

/// A board's centre from its lattice lines ([`edges::refine_lattice_by_lines`]) and the
/// lines' median blur (`fixed_sigma_px`: held at a known blur); `h` maps the lattice indices of
/// `l` to pixels. `None` when a line fails.
pub(super) fn centre_from_lines(
    frame: &dyn FrameView,
    h: &Matrix3<f64>,
    l: &Lattice,
    fixed_sigma_px: Option<f64>,
) -> Option<(Point2, f64)> {
    let k = l.k;
    let (junctions, sigma) = edges::refine_lattice_by_lines(
        frame,
        h,
        k,
        &edges::LineFitOptions {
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

pub(super) fn lattice_centre(l: &Lattice) -> Point2 {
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

/// Lattice cells of a `k × k` board from its symmetry centres alone (`found`: centre, asymmetry,
/// response; sorted by asymmetry, most symmetric first), for when the ROI misplaces the lattice.
/// The most symmetric centre is taken as a junction; the tile side is the median distance from
/// each of the `k²` most symmetric centres to its nearest neighbour (when within 0.6-1.6 of the
/// ROI's `tile_px`); every centre within 0.3 tile of a lattice node relative to that junction
/// votes for its node, and the `k × k` block of nodes with the most votes (the one nearest `m`
/// on a tie) is the board. `None` when fewer than two centres agree.
pub(super) fn cells_from_junctions(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imgproc::ImageF32;
    use crate::track::Method;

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
}
