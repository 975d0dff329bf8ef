//! Test-local target patterns with exact coverage (the catalogue's `Pattern` implements the same
//! trait at merge), and small helpers shared by the render tests.
#![allow(dead_code)]

use std::sync::Arc;

use serde_json::Value;
use shaketrack::geometry::{
    Camera, Matrix3, Point2, Pose, Vector3, clip_rect, disc_polygon_area, polygon_area,
};
use shaketrack::render::{
    Coverage, Frame, Ground, Light, Mount, PlacedTarget, RenderOptions, RenderScene, Renderer,
    Roof, StaticMotion, SurfaceTexture, TargetPattern,
};

/// Linear white of the Mitsuba fixtures (204/255).
pub const WHITE: [f64; 3] = [0.8; 3];
/// Linear black (10/255).
pub const BLACK: [f64; 3] = [10.0 / 255.0; 3];
/// Linear red (153/255, 10/255, 10/255).
pub const RED: [f64; 3] = [0.6, 10.0 / 255.0, 10.0 / 255.0];

/// An n x n checkerboard of side `side` m; tile (i, j) counted from the (-x, -y) corner is
/// `dark` when `(i + j) % 2 == dark_parity`.
pub struct Checker {
    pub n: usize,
    pub side: f64,
    pub dark: [f64; 3],
    pub light: [f64; 3],
    pub dark_parity: usize,
}

impl TargetPattern for Checker {
    fn half_extent_m(&self) -> f64 {
        0.5 * self.side
    }
    fn coverage(&self, poly: &[Point2]) -> Coverage {
        let a = polygon_area(poly);
        if a <= 0.0 {
            return Coverage::MISS;
        }
        let h = 0.5 * self.side;
        let t = self.side / self.n as f64;
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in poly {
            xmin = xmin.min(p.x);
            xmax = xmax.max(p.x);
            ymin = ymin.min(p.y);
            ymax = ymax.max(p.y);
        }
        if xmax <= -h || xmin >= h || ymax <= -h || ymin >= h {
            return Coverage::MISS;
        }
        let idx = |v: f64| (((v + h) / t).floor().clamp(0.0, self.n as f64 - 1.0)) as usize;
        let mut rgb = [0.0; 3];
        let mut covered = 0.0;
        for j in idx(ymin)..=idx(ymax) {
            for i in idx(xmin)..=idx(xmax) {
                let x0 = -h + i as f64 * t;
                let y0 = -h + j as f64 * t;
                let part = polygon_area(&clip_rect(poly, x0, x0 + t, y0, y0 + t)) / a;
                if part == 0.0 {
                    continue;
                }
                let c = if (i + j) % 2 == self.dark_parity {
                    self.dark
                } else {
                    self.light
                };
                for k in 0..3 {
                    rgb[k] += c[k] * part;
                }
                covered += part;
            }
        }
        Coverage {
            covered_rgb: rgb,
            uncovered: (1.0 - covered).max(0.0),
        }
    }
    /// A polygon whose bounding box lies in one tile (closed) has that tile's colour.
    fn single_colour(&self, poly: &[Point2]) -> Option<[f64; 3]> {
        if polygon_area(poly) <= 0.0 {
            return None;
        }
        let (xmin, xmax, ymin, ymax) = bounds(poly);
        let h = 0.5 * self.side;
        let t = self.side / self.n as f64;
        if xmin < -h || xmax > h || ymin < -h || ymax > h {
            return None;
        }
        let idx = |v: f64| (((v + h) / t).floor().clamp(0.0, self.n as f64 - 1.0)) as usize;
        let (i, j) = (idx(xmin), idx(ymin));
        let (x0, y0) = (-h + i as f64 * t, -h + j as f64 * t);
        if xmax > x0 + t || ymax > y0 + t {
            return None;
        }
        Some(if (i + j) % 2 == self.dark_parity {
            self.dark
        } else {
            self.light
        })
    }
}

fn bounds(poly: &[Point2]) -> (f64, f64, f64, f64) {
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in poly {
        xmin = xmin.min(p.x);
        xmax = xmax.max(p.x);
        ymin = ymin.min(p.y);
        ymax = ymax.max(p.y);
    }
    (xmin, xmax, ymin, ymax)
}

/// A square of side `side` and colour `square`, with concentric discs (radius, colour), largest
/// first, each painted over the previous.
pub struct Rings {
    pub side: f64,
    pub square: [f64; 3],
    pub discs: Vec<(f64, [f64; 3])>,
}

impl TargetPattern for Rings {
    fn half_extent_m(&self) -> f64 {
        0.5 * self.side
    }
    fn coverage(&self, poly: &[Point2]) -> Coverage {
        let a = polygon_area(poly);
        if a <= 0.0 {
            return Coverage::MISS;
        }
        let h = 0.5 * self.side;
        let sq = clip_rect(poly, -h, h, -h, h);
        let a_sq = polygon_area(&sq);
        if a_sq == 0.0 {
            return Coverage::MISS;
        }
        let areas: Vec<f64> = self
            .discs
            .iter()
            .map(|(r, _)| disc_polygon_area(&sq, *r))
            .collect();
        let mut rgb = [0.0; 3];
        let mut add = |c: [f64; 3], area: f64| {
            for k in 0..3 {
                rgb[k] += c[k] * area / a;
            }
        };
        add(self.square, a_sq - areas.first().copied().unwrap_or(0.0));
        for (i, (_, c)) in self.discs.iter().enumerate() {
            let inner = areas.get(i + 1).copied().unwrap_or(0.0);
            add(*c, areas[i] - inner);
        }
        Coverage {
            covered_rgb: rgb,
            uncovered: (1.0 - a_sq / a).max(0.0),
        }
    }
    /// A polygon inside the square whose distances from the centre (vertices for the
    /// largest, the edges for the smallest) lie between two consecutive circles has that
    /// band's colour.
    fn single_colour(&self, poly: &[Point2]) -> Option<[f64; 3]> {
        if polygon_area(poly) <= 0.0 {
            return None;
        }
        let (xmin, xmax, ymin, ymax) = bounds(poly);
        let h = 0.5 * self.side;
        if xmin < -h || xmax > h || ymin < -h || ymax > h {
            return None;
        }
        let n = poly.len();
        let dmax = poly.iter().map(|p| p.x.hypot(p.y)).fold(0.0, f64::max);
        // The origin inside (all edges turn the same way around it): distance 0.
        let cross = |i: usize| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a.x * b.y - a.y * b.x
        };
        let inside = (0..n).all(|i| cross(i) >= 0.0) || (0..n).all(|i| cross(i) <= 0.0);
        let dmin = if inside {
            0.0
        } else {
            (0..n)
                .map(|i| {
                    let (a, b) = (poly[i], poly[(i + 1) % n]);
                    let (dx, dy) = (b.x - a.x, b.y - a.y);
                    let l2 = dx * dx + dy * dy;
                    let s = if l2 > 0.0 {
                        (-(a.x * dx + a.y * dy) / l2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    (a.x + s * dx).hypot(a.y + s * dy)
                })
                .fold(f64::INFINITY, f64::min)
        };
        // Bands from outside in: the square beyond the largest circle, then each disc's colour
        // down to the next circle.
        let mut outer = f64::INFINITY;
        let mut colour = self.square;
        for k in 0..=self.discs.len() {
            let inner = self.discs.get(k).map_or(0.0, |d| d.0);
            if dmin >= inner && dmax <= outer {
                return Some(colour);
            }
            if let Some(&(r, c)) = self.discs.get(k) {
                outer = r;
                colour = c;
            }
        }
        None
    }
}

/// Centroid (x, y) of weights `|v - b|` over a `w x h` window whose top-left pixel is `(x0, y0)`,
/// `b` the median of the window's border.
pub fn contrast_centroid(v: &[f64], w: usize, h: usize, x0: f64, y0: f64) -> (f64, f64) {
    let mut border: Vec<f64> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
                border.push(v[y * w + x]);
            }
        }
    }
    border.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let b = border[border.len() / 2];
    let (mut m, mut mx, mut my) = (0.0, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let wt = (v[y * w + x] - b).abs();
            m += wt;
            mx += wt * (x0 + x as f64);
            my += wt * (y0 + y as f64);
        }
    }
    (mx / m, my / m)
}

/// Centroid of weights `v - b` for a known background level `b` (linear in the image).
pub fn signed_centroid(v: &[f64], w: usize, h: usize, x0: f64, y0: f64, b: f64) -> (f64, f64) {
    let (mut m, mut mx, mut my) = (0.0, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let wt = v[y * w + x] - b;
            m += wt;
            mx += wt * (x0 + x as f64);
            my += wt * (y0 + y as f64);
        }
    }
    (mx / m, my / m)
}

/// The directory of the independent Mitsuba 3 set.
pub const ROOF7_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/mitsuba-roof-7");

/// A JSON array of numbers.
pub fn arr(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The fixture's PNG tile (i, j) from the PNG's top-left is dark when i + j is even; the
/// texture's rows run with local y, so tile (0, 0) is at the (-x, -y) corner of the target.
const DARK_PARITY: usize = 0;

fn roof7_pattern(t: &Value) -> Arc<dyn TargetPattern> {
    let size = t["size"].as_f64().unwrap();
    let light = if t["colour"] == "rw" { RED } else { BLACK };
    match t["pattern"].as_str().unwrap() {
        "checker" => Arc::new(Checker {
            n: t["tiles"].as_u64().unwrap() as usize,
            side: size,
            dark: light,
            light: WHITE,
            dark_parity: DARK_PARITY,
        }),
        _ => Arc::new(Rings {
            side: size,
            square: WHITE,
            discs: vec![
                (size / 2.0, BLACK),
                (size / 3.0, WHITE),
                (size / 6.0, BLACK),
            ],
        }),
    }
}

/// `fixture.json` of the Mitsuba set, and its scene as our renderer draws it: the pinhole
/// camera, the flat ground and roof, the 38 targets and the sun.
pub fn roof7_scene() -> (Value, RenderScene) {
    let fx: Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{ROOF7_DIR}/fixture.json")).unwrap(),
    )
    .unwrap();
    let k: Vec<Vec<f64>> = fx["K"].as_array().unwrap().iter().map(arr).collect();
    let size = arr(&fx["image_size"]);
    let camera = Camera::pinhole(
        k[0][0],
        k[1][1],
        k[0][2],
        k[1][2],
        size[0] as u32,
        size[1] as u32,
    );
    let half = arr(&fx["planes"]["building_half_extent_xy"]);
    let to_sun = arr(&fx["lighting"]["to_sun"]);
    let targets: Vec<PlacedTarget> = fx["targets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let c = arr(&t["centre"]);
            PlacedTarget {
                id: t["id"].as_str().unwrap().into(),
                pattern: roof7_pattern(t),
                mount: if t["on"] == "roof" {
                    Mount::Roof
                } else {
                    Mount::Ground
                },
                centre: [c[0], c[1]],
                yaw: t["rot_deg"].as_f64().unwrap().to_radians(),
            }
        })
        .collect();
    let scene = RenderScene {
        camera,
        ground: Ground {
            z_m: 0.0,
            texture: SurfaceTexture::flat([0.18; 3]),
        },
        roof: Some(Roof {
            z_m: fx["planes"]["roof_targets_Z"].as_f64().unwrap(),
            centre: [0.0, 0.0],
            size_m: [2.0 * half[0], 2.0 * half[1]],
            yaw: 0.0,
            texture: SurfaceTexture::flat([0.35; 3]),
        }),
        towers: vec![],
        targets,
        meshes: vec![],
        light: Light::sun_only([to_sun[0], to_sun[1], to_sun[2]]),
    };
    (fx, scene)
}

/// The exact camera and roof of frame `fi` of the Mitsuba set.
pub fn roof7_motion(fx: &Value, fi: usize) -> Arc<StaticMotion> {
    let f = &fx["frames"][fi];
    let r: Vec<Vec<f64>> = f["R"].as_array().unwrap().iter().map(arr).collect();
    let t = arr(&f["t"]);
    let rm = Matrix3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    );
    let d = arr(&f["roof_displacement_m"]);
    Arc::new(StaticMotion {
        camera_from_world: Pose::from_matrix(&rm, Vector3::new(t[0], t[1], t[2])),
        world_from_roof: Pose::new(
            nalgebra::Rotation3::identity(),
            Vector3::new(d[0], d[1], d[2]),
        ),
    })
}

/// The fixture's seven frames drawn by our renderer with `options` (lazily: only the tiles the
/// trackers read are rendered).
pub fn roof7_frames(options: &RenderOptions) -> Vec<Frame> {
    let (json, scene) = roof7_scene();
    (0..json["frames"].as_array().unwrap().len())
        .map(|fi| {
            let motion = roof7_motion(&json, fi);
            let r = Renderer::new(scene.clone(), motion, *options).unwrap();
            Frame::new(Arc::new(r), fi as u64)
        })
        .collect()
}
