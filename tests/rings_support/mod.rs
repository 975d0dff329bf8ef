//! Shared helpers of the ring tests: the Mitsuba fixture frames, loaded once, read lazily.
#![allow(dead_code)]

use image::RgbImage;
use serde_json::Value;
use shaketrack::imgproc::FrameView;
use shaketrack::imgproc::ImageF32;
use std::sync::OnceLock;

/// The fixture folder.
pub const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/mitsuba-roof-7");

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

fn mat3(v: &Value) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::from_fn(|i, j| v[i][j].as_f64().unwrap())
}

/// The camera matrix K.
pub fn k_matrix() -> nalgebra::Matrix3<f64> {
    mat3(&fixture()["K"])
}

/// `camera_from_world` rotation R and translation t of frame `k`.
pub fn pose(k: usize) -> (nalgebra::Matrix3<f64>, nalgebra::Vector3<f64>) {
    let f = &fixture()["frames"][k];
    let t = &f["t"];
    (
        mat3(&f["R"]),
        nalgebra::Vector3::new(
            t[0].as_f64().unwrap(),
            t[1].as_f64().unwrap(),
            t[2].as_f64().unwrap(),
        ),
    )
}

/// The image vanishing line `K⁻ᵀ R (0, 0, 1)` of the horizontal roof plane in frame `k`.
pub fn vanishing_line(k: usize) -> [f64; 3] {
    let (r, _) = pose(k);
    let l = k_matrix().try_inverse().unwrap().transpose() * r.column(2);
    [l[0], l[1], l[2]]
}

/// The exact image ellipse centre of the circle of radius `rho` (metres) of target `id` in frame
/// `k`, from the image conic `H⁻ᵀ diag(1, 1, -ρ²) H⁻¹`, `H = K [r1 r2 (R X0 + t)]`.
pub fn exact_ellipse_centre(k: usize, id: &str, rho: f64) -> [f64; 2] {
    let f = &fixture()["frames"][k]["targets"][id]["centre"];
    let x0 = nalgebra::Vector3::new(
        f[0].as_f64().unwrap(),
        f[1].as_f64().unwrap(),
        f[2].as_f64().unwrap(),
    );
    let (r, t) = pose(k);
    let mut h = nalgebra::Matrix3::zeros();
    h.set_column(0, &r.column(0));
    h.set_column(1, &r.column(1));
    h.set_column(2, &(r * x0 + t));
    let hinv = (k_matrix() * h).try_inverse().unwrap();
    let c = hinv.transpose()
        * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, -rho * rho))
        * hinv;
    // Ellipse centre: the quadratic part's solve.
    let det = c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(0, 1)];
    [
        (-c[(1, 1)] * c[(0, 2)] + c[(0, 1)] * c[(1, 2)]) / det,
        (c[(0, 1)] * c[(0, 2)] - c[(0, 0)] * c[(1, 2)]) / det,
    ]
}
