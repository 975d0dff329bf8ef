//! The detection overlay of the reference frame (the article's Figure 7): one magnified tile per
//! target, read from the frame through [`FrameView`] windows (so it costs a lazily rendered frame
//! only the pixels around the targets), with the survey ROI (yellow), the detected corners
//! (green), the expected ring circles (cyan) and the detected centre (red).

use std::path::Path;

use plotters::prelude::*;

use super::analysis::ReferenceMarks;
use crate::geometry::Point2;
use crate::imgproc::FrameView;

/// Pixels of the frame shown around each target's centre (per axis).
const WINDOW: usize = 64;
/// Magnification of each tile.
const ZOOM: usize = 4;
/// Tiles per row of the mosaic.
const COLUMNS: usize = 8;
/// Height of a tile's label strip.
const LABEL: usize = 22;
/// Height of the legend at the top.
const HEADER: usize = 28;

fn put(img: &mut image::RgbImage, x: f64, y: f64, c: [u8; 3]) {
    if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, image::Rgb(c));
    }
}

/// Draws the mosaic of `marks` (one tile per target, labelled with its id, `fixed` or `roof`
/// and its detected centre in frame `frame_index`) from `frame` into `path` (PNG). `roi_size`
/// is the side of the survey ROI in pixels.
pub fn write_overlay<F: FrameView + ?Sized>(
    path: &Path,
    frame: &F,
    frame_index: usize,
    marks: &[ReferenceMarks],
    roi_size: usize,
) -> Result<(), String> {
    let tile = WINDOW * ZOOM;
    let rows = marks.len().div_ceil(COLUMNS).max(1);
    let (w, h) = (COLUMNS * tile, HEADER + rows * (tile + LABEL));
    let mut img = image::RgbImage::from_pixel(w as u32, h as u32, image::Rgb([255, 255, 255]));
    for (i, m) in marks.iter().enumerate() {
        let (ox, oy) = (
            (i % COLUMNS) * tile,
            HEADER + (i / COLUMNS) * (tile + LABEL) + LABEL,
        );
        let x0 = m.roi_centre.x.round() as isize - (WINDOW / 2) as isize;
        let y0 = m.roi_centre.y.round() as isize - (WINDOW / 2) as isize;
        let crop = frame.crop(x0, y0, WINDOW, WINDOW);
        for y in 0..tile {
            for x in 0..tile {
                let v = (crop.get(x / ZOOM, y / ZOOM).clamp(0.0, 1.0) * 255.0).round() as u8;
                img.put_pixel((ox + x) as u32, (oy + y) as u32, image::Rgb([v, v, v]));
            }
        }
        // Frame pixel p (centre convention) maps to tile coordinates (p - x0 + 0.5) * ZOOM.
        let to_tile = |p: Point2| {
            (
                ox as f64 + (p.x - x0 as f64 + 0.5) * ZOOM as f64,
                oy as f64 + (p.y - y0 as f64 + 0.5) * ZOOM as f64,
            )
        };
        let inside = |x: f64, y: f64| {
            x >= ox as f64 && x < (ox + tile) as f64 && y >= oy as f64 && y < (oy + tile) as f64
        };
        let mut mark = |x: f64, y: f64, c: [u8; 3]| {
            if inside(x, y) {
                put(&mut img, x, y, c);
            }
        };
        // ROI square.
        let half = roi_size as f64 / 2.0;
        let (ax, ay) = to_tile(Point2::new(m.roi_centre.x - half, m.roi_centre.y - half));
        let side = roi_size as f64 * ZOOM as f64;
        for s in 0..(side as usize) {
            let s = s as f64;
            for (x, y) in [
                (ax + s, ay),
                (ax + s, ay + side),
                (ax, ay + s),
                (ax + side, ay + s),
            ] {
                mark(x, y, [240, 200, 0]);
            }
        }
        // Ring circles.
        for &r in &m.ring_radii_px {
            let (cx, cy) = to_tile(m.centre);
            let n = (2.0 * std::f64::consts::PI * r * ZOOM as f64).ceil() as usize * 2;
            for k in 0..n {
                let a = k as f64 / n as f64 * std::f64::consts::TAU;
                mark(
                    cx + r * ZOOM as f64 * a.cos(),
                    cy + r * ZOOM as f64 * a.sin(),
                    [0, 200, 230],
                );
            }
        }
        // Corners: small green squares.
        for &c in &m.corners {
            let (cx, cy) = to_tile(c);
            for dy in -2..=2 {
                for dx in -2..=2 {
                    mark(cx + dx as f64, cy + dy as f64, [0, 190, 60]);
                }
            }
        }
        // Centre: a red cross.
        let (cx, cy) = to_tile(m.centre);
        for d in -8..=8 {
            mark(cx + d as f64, cy, [230, 20, 20]);
            mark(cx, cy + d as f64, [230, 20, 20]);
        }
    }
    // Labels.
    crate::report::plot::register_font();
    let mut buf = img.into_raw();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        let style = ("sans-serif", 16).into_font().color(&BLACK);
        root.draw_text(
            &format!(
                "Reference frame {frame_index}: survey ROI (yellow), detected corners (green), \
                 expected rings (cyan), detected centre (red); {ZOOM}x, {WINDOW} px around each ROI"
            ),
            &("sans-serif", 19).into_font().color(&BLACK),
            (6, 5),
        )
        .map_err(|e| e.to_string())?;
        for (i, m) in marks.iter().enumerate() {
            let (ox, oy) = (
                (i % COLUMNS) * tile,
                HEADER + (i / COLUMNS) * (tile + LABEL),
            );
            let role = if m.stationary { "fixed" } else { "roof" };
            let text = if m.centre.x.is_finite() && m.centre.y.is_finite() {
                format!("{} {role} ({:.1}, {:.1})", m.id, m.centre.x, m.centre.y)
            } else {
                format!("{} {role} NOT FOUND", m.id)
            };
            root.draw_text(&text, &style, (ox as i32 + 4, oy as i32 + 3))
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    image::RgbImage::from_raw(w as u32, h as u32, buf)
        .expect("buffer size")
        .save(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}
