//! Shared helpers of the ring tests: the Mitsuba fixture frames, loaded once, read lazily.
#![allow(dead_code)]

use image::RgbImage;
use serde_json::Value;
use shaketrack::imgproc::ImageF32;
use shaketrack::track::rings::FrameView;
use std::sync::OnceLock;

/// The fixture folder.
pub const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/fixtures/mitsuba-roof-7"
);

/// The ring targets of the fixture.
pub const RING_TARGETS: [&str; 3] = ["R27", "R28", "R29"];

/// A decoded 8-bit sRGB frame, converted to gray only where a tracker looks: MATLAB's `rgb2gray`
/// weights (0.2989, 0.5870, 0.1140) on the gamma-encoded values, scaled to [0, 1].
pub struct RgbFrame(pub RgbImage);

impl FrameView for RgbFrame {
    fn width(&self) -> usize {
        self.0.width() as usize
    }
    fn height(&self) -> usize {
        self.0.height() as usize
    }
    fn crop(&self, x0: isize, y0: isize, w: usize, h: usize) -> ImageF32 {
        let (fw, fh) = (self.0.width() as isize, self.0.height() as isize);
        ImageF32::from_fn(w, h, |x, y| {
            let xx = (x0 + x as isize).clamp(0, fw - 1) as u32;
            let yy = (y0 + y as isize).clamp(0, fh - 1) as u32;
            let p = self.0.get_pixel(xx, yy).0;
            (0.2989 * p[0] as f32 + 0.5870 * p[1] as f32 + 0.1140 * p[2] as f32) / 255.0
        })
    }
}

/// fixture.json, parsed once.
pub fn fixture() -> &'static Value {
    static F: OnceLock<Value> = OnceLock::new();
    F.get_or_init(|| {
        let path = format!("{FIXTURE}/fixture.json");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
    })
}

/// The seven frames, decoded once per test binary.
pub fn frames() -> &'static [RgbFrame] {
    static F: OnceLock<Vec<RgbFrame>> = OnceLock::new();
    F.get_or_init(|| {
        (0..7)
            .map(|k| {
                let path = format!("{FIXTURE}/frame_{k:02}.png");
                let img = image::open(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
                RgbFrame(img.to_rgb8())
            })
            .collect()
    })
}

/// Exact projected centre of target `id` in frame `k` (OpenCV pixels).
pub fn truth_centre(k: usize, id: &str) -> [f64; 2] {
    let c = &fixture()["frames"][k]["targets"][id]["centre_px"];
    [c[0].as_f64().unwrap(), c[1].as_f64().unwrap()]
}

/// The ring radii in pixels in frame 0 (half the mean side of the projected outer square, times
/// 1, 2/3, 1/3): what a user would measure on the reference frame.
pub fn ring_radii_px(id: &str) -> [f64; 3] {
    let c = &fixture()["frames"][0]["targets"][id]["outer_corners_px"];
    let p: Vec<[f64; 2]> = (0..4)
        .map(|i| [c[i][0].as_f64().unwrap(), c[i][1].as_f64().unwrap()])
        .collect();
    let side: f64 = (0..4)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % 4]);
            (a[0] - b[0]).hypot(a[1] - b[1])
        })
        .sum::<f64>()
        / 4.0;
    let r = side / 2.0;
    [r, r * 2.0 / 3.0, r / 3.0]
}

/// A coarse initial ROI centre: the truth of frame 0 off by about a pixel, as a user's click.
pub fn coarse_click(id: &str) -> [f64; 2] {
    let t = truth_centre(0, id);
    [t[0] + 1.3, t[1] - 0.8]
}
