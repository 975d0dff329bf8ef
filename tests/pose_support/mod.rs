//! Helpers shared by the pose and reconstruction tests: the article's camera with a realistic
//! lens, the CD Phase II stationary targets, a hovering UAV, and the Mitsuba roof fixture.
#![allow(dead_code)]

use shaketrack::geometry::{Camera, Distortion, Point2, Point3, Pose, Vector3};
use shaketrack::random;

/// The article's P1 camera (fx = 3743.73 px, 3840 x 2160) with a realistic lens distortion
/// (about 40 px at the image corners).
pub fn camera() -> Camera {
    Camera::default().with_distortion(Distortion {
        k1: -0.08,
        k2: 0.05,
        p1: 2e-4,
        p2: -1e-4,
        k3: -0.01,
        ..Distortion::NONE
    })
}

/// 8 ground targets over ~48 x 30 m on Z = 0 and 2 tower tops at ~17 m.
pub fn stationary_targets() -> Vec<Point3> {
    vec![
        Point3::new(-24.0, -14.0, 0.0),
        Point3::new(-8.0, -15.0, 0.0),
        Point3::new(8.5, -13.0, 0.0),
        Point3::new(24.0, -14.5, 0.0),
        Point3::new(-23.0, 13.0, 0.0),
        Point3::new(-9.0, 14.0, 0.0),
        Point3::new(7.0, 15.0, 0.0),
        Point3::new(23.0, 12.5, 0.0),
        Point3::new(-14.0, 2.0, 17.2),
        Point3::new(15.0, -3.0, 16.8),
    ]
}

/// A hovering UAV 55 m above the platen, jittered per trial by up to ±0.5 m and ±0.3°, drawn
/// from the random stream `(seed, stream)`.
pub fn hovering_pose(seed: u64, stream: &str, trial: u64) -> Pose {
    let u = |c| random::uniform(random::key(seed, stream, &[trial]), c) * 2.0 - 1.0;
    let centre = Point3::new(1.0 + 0.5 * u(0), -2.0 + 0.5 * u(1), 55.0 + 0.5 * u(2));
    let base = Pose::look_at(&centre, &Point3::new(0.5, -1.0, 0.0), &Vector3::y());
    let tilt = nalgebra::Rotation3::new(Vector3::new(u(3), u(4), u(5)) * 0.3f64.to_radians());
    Pose::new(tilt * base.rotation, tilt * base.translation)
}

/// Rotation angle between two poses, radians, exact near zero.
pub fn angle(a: &Pose, b: &Pose) -> f64 {
    let d = (a.rotation.matrix() - b.rotation.matrix()).norm();
    2.0 * (d / (2.0 * 2f64.sqrt())).min(1.0).asin()
}

/// The independent Mitsuba roof fixture (`tests/fixtures/mitsuba-roof-7/fixture.json`):
/// exact K, R, t per frame and the targets' exact projections.
pub fn fixture() -> serde_json::Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/mitsuba-roof-7/fixture.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect(path)).expect(path)
}

/// A JSON `[x, y, z]`.
pub fn p3(v: &serde_json::Value) -> Point3 {
    Point3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

/// A JSON `[x, y]`.
pub fn p2(v: &serde_json::Value) -> Point2 {
    Point2::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}
