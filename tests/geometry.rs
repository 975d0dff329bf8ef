//! Geometry core: analytic cases and property round trips with fixed seeds.

use nalgebra::{Rotation3, Unit};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use shaketrack::geometry::{
    Camera, Distortion, PhysicalCamera, Point2, Point3, Pose, Ray, Vector3, intersect_plane_z,
    reconstruct_on_plane,
};

/// A deterministic runner: the same cases on every machine and every run.
fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7u8; 32]),
    )
}

/// A strong real wide-angle lens (OpenCV calibration of a GoPro-class 2.7K action camera:
/// published-order-of-magnitude coefficients, barrel k1 ≈ −0.28).
fn wide_lens() -> Camera {
    Camera {
        fx: 1700.0,
        fy: 1702.5,
        cx: 1351.3,
        cy: 758.9,
        skew: 0.0,
        width: 2704,
        height: 1520,
        distortion: Distortion {
            k1: -0.284,
            k2: 0.112,
            p1: 0.00061,
            p2: -0.00042,
            k3: -0.0231,
            ..Distortion::NONE
        },
    }
}

/// The P1 with a mild calibrated distortion, as a Metashape self-calibration would give.
fn p1_distorted() -> Camera {
    Camera::default().with_distortion(Distortion {
        k1: -0.0213,
        k2: 0.0581,
        p1: 0.00012,
        p2: -0.00009,
        k3: -0.041,
        ..Distortion::NONE
    })
}

#[test]
fn zenmuse_p1_focal_length_in_pixels() {
    let cam = Camera::from_physical(&PhysicalCamera::ZENMUSE_P1_35MM_4K).unwrap();
    // 35 mm × 3840 px / 35.9 mm.
    assert!(
        (cam.fx - 3743.7325905292482).abs() < 1e-9,
        "fx = {}",
        cam.fx
    );
    assert_eq!(cam.fx, cam.fy);
    assert!((cam.fx - 3743.7).abs() < 0.05);
    // Principal point at the image centre in pixel-centre coordinates.
    assert_eq!((cam.cx, cam.cy), (1919.5, 1079.5));
    assert!(
        Camera::from_physical(&PhysicalCamera {
            focal_length_mm: 0.0,
            ..PhysicalCamera::ZENMUSE_P1_35MM_4K
        })
        .is_err()
    );
}

#[test]
fn analytic_projection_of_a_nadir_camera() {
    // A camera 55 m above the origin looking straight down: a ground point 1 m east lands
    // fx/55 pixels from the principal point.
    let cam = Camera::default();
    let pose = Pose::look_at(
        &Point3::new(0.0, 0.0, 55.0),
        &Point3::origin(),
        &Vector3::new(0.0, 1.0, 0.0),
    );
    let c = cam.project_world(&pose, &Point3::origin()).unwrap();
    assert!((c.x - cam.cx).abs() < 1e-9 && (c.y - cam.cy).abs() < 1e-9);
    let e = cam
        .project_world(&pose, &Point3::new(1.0, 0.0, 0.0))
        .unwrap();
    assert!((e.x - c.x - cam.fx / 55.0).abs() < 1e-9, "{e:?}");
    assert!((e.y - c.y).abs() < 1e-9);
    // North (+Y) is image up (−v) with up = +Y.
    let n = cam
        .project_world(&pose, &Point3::new(0.0, 1.0, 0.0))
        .unwrap();
    assert!((c.y - n.y - cam.fy / 55.0).abs() < 1e-9);
    // Ground sampling distance at 55 m: 14.69 mm/px.
    assert!((cam.gsd_at_depth(55.0) - 0.014691).abs() < 1e-6);
    // Behind the camera is an error.
    assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_err());
}

#[test]
fn undistort_converges_to_1e_9_px_over_the_whole_image() {
    for cam in [wide_lens(), p1_distorted()] {
        let mut worst: f64 = 0.0;
        let step = 16;
        for row in (0..cam.height).step_by(step).chain([cam.height - 1]) {
            for col in (0..cam.width).step_by(step).chain([cam.width - 1]) {
                let px = Point2::new(f64::from(col), f64::from(row));
                let ideal = cam.undistort_pixel(px).unwrap();
                let back = cam.distort_pixel(ideal);
                worst = worst.max((back - px).norm());
            }
        }
        eprintln!(
            "{}x{}: worst distort(undistort(px)) residual {worst:e} px",
            cam.width, cam.height
        );
        assert!(
            worst < 1e-9,
            "worst distort(undistort(px)) residual {worst:e} px"
        );
    }
}

#[test]
fn distortion_jacobian_matches_finite_differences() {
    let d = wide_lens().distortion;
    for &(x, y) in &[(0.3, -0.2), (-0.7, 0.4), (0.01, 0.02), (0.75, 0.45)] {
        let (_, j) = d.distort_with_jacobian(Point2::new(x, y));
        let h = 1e-7;
        let fx = (d.distort(Point2::new(x + h, y)) - d.distort(Point2::new(x - h, y))) / (2.0 * h);
        let fy = (d.distort(Point2::new(x, y + h)) - d.distort(Point2::new(x, y - h))) / (2.0 * h);
        assert!((j[(0, 0)] - fx.x).abs() < 1e-7 && (j[(1, 0)] - fx.y).abs() < 1e-7);
        assert!((j[(0, 1)] - fy.x).abs() < 1e-7 && (j[(1, 1)] - fy.y).abs() < 1e-7);
    }
}

#[test]
fn rational_model_round_trip() {
    let cam = Camera {
        distortion: Distortion {
            k1: 0.35,
            k2: -0.1,
            k3: 0.02,
            k4: 0.4,
            k5: -0.05,
            k6: 0.01,
            p1: 0.001,
            p2: 0.0005,
        },
        ..wide_lens()
    };
    let mut runner = runner(512);
    runner
        .run(&(0.0..2703.0f64, 0.0..1519.0f64), |(u, v)| {
            let px = Point2::new(u, v);
            let back = cam.distort_pixel(cam.undistort_pixel(px).unwrap());
            prop_assert!((back - px).norm() < 1e-9);
            Ok(())
        })
        .unwrap();
}

#[test]
fn distort_then_undistort_property() {
    let cam = wide_lens();
    let mut runner = runner(1024);
    runner
        .run(&(-0.7..0.7f64, -0.42..0.42f64), |(x, y)| {
            let ideal = cam.normalized_to_pixel(Point2::new(x, y));
            let distorted = cam.distort_pixel(ideal);
            let back = cam.undistort_pixel(distorted).unwrap();
            prop_assert!((back - ideal).norm() < 1e-9, "{ideal:?} -> {back:?}");
            Ok(())
        })
        .unwrap();
}

#[test]
fn project_then_unproject_property() {
    let cam = p1_distorted();
    let mut runner = runner(1024);
    runner
        .run(
            &(-0.55..0.55f64, -0.31..0.31f64, 5.0..80.0f64),
            |(x, y, z)| {
                // Anywhere in the P1's field of view, at any depth.
                let p = Point3::new(x * z, y * z, z);
                let px = cam.project(&p).unwrap();
                let ray = cam.unproject(px).unwrap();
                let d = p.coords.normalize();
                let angle = ray.cross(&d).norm().atan2(ray.dot(&d));
                prop_assert!(angle < 1e-12, "angle {angle:e}");
                Ok(())
            },
        )
        .unwrap();
}

fn arb_pose() -> impl Strategy<Value = Pose> {
    (
        prop::array::uniform3(-3.0..3.0f64),
        prop::array::uniform3(-100.0..100.0f64),
    )
        .prop_map(|(r, t)| Pose::from_axis_angle(Vector3::from(r), Vector3::from(t)))
}

#[test]
fn pose_inverse_and_composition_properties() {
    let mut runner = runner(512);
    runner
        .run(
            &(
                arb_pose(),
                arb_pose(),
                prop::array::uniform3(-50.0..50.0f64),
            ),
            |(a, b, p)| {
                let p = Point3::from(p);
                let id = a.compose(&a.inverse());
                prop_assert!((id.transform_point(&p) - p).norm() < 1e-9);
                // (a ∘ b)(p) = a(b(p))
                let ab = a.compose(&b);
                prop_assert!(
                    (ab.transform_point(&p) - a.transform_point(&b.transform_point(&p))).norm()
                        < 1e-9
                );
                // axis-angle round trip
                let back = Pose::from_axis_angle(a.axis_angle(), a.translation);
                prop_assert!(back.rotation_angle_to(&a) < 1e-12);
                // The centre maps to the camera origin.
                prop_assert!(a.transform_point(&a.centre()).coords.norm() < 1e-9);
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn axis_angle_matches_rodrigues_by_hand() {
    // 90° about Z maps X to Y.
    let pose = Pose::from_axis_angle(
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        Vector3::zeros(),
    );
    let p = pose.transform_point(&Point3::new(1.0, 0.0, 0.0));
    assert!((p - Point3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0)), 0.7);
    let pose = Pose::new(r, Vector3::zeros());
    let aa = pose.axis_angle();
    assert!((aa.norm() - 0.7).abs() < 1e-14);
    assert!((aa.normalize() - Vector3::new(1.0, 2.0, 3.0).normalize()).norm() < 1e-14);
}

#[test]
fn back_projection_onto_a_plane_recovers_the_point() {
    // Eq. (8)-(9) and the ray form agree, and both recover the projected world point.
    let cam = p1_distorted();
    let pose = Pose::look_at(
        &Point3::new(1.3, -0.8, 55.0),
        &Point3::new(0.2, 0.1, 0.0),
        &Vector3::new(0.05, 1.0, 0.0),
    );
    let k_inv = cam.k().try_inverse().unwrap();
    let mut runner = runner(512);
    runner
        .run(&(-5.2..5.2f64, -5.2..5.2f64), |(x, y)| {
            let w = Point3::new(x, y, 20.73);
            let px = cam.project_world(&pose, &w).unwrap();
            let ray = Ray::through_pixel(&cam, &pose, px).unwrap();
            let hit = intersect_plane_z(&ray, 20.73).unwrap();
            prop_assert!((hit - w).norm() < 1e-9, "ray: {hit:?} vs {w:?}");
            let ideal = cam.undistort_pixel(px).unwrap();
            let eq9 = reconstruct_on_plane(&k_inv, &pose, ideal, 20.73).unwrap();
            prop_assert!((eq9 - w).norm() < 1e-9, "eq9: {eq9:?} vs {w:?}");
            Ok(())
        })
        .unwrap();
    // A plane behind the camera has no intersection.
    let ray = Ray::through_pixel(&cam, &pose, Point2::new(cam.cx, cam.cy)).unwrap();
    assert!(intersect_plane_z(&ray, 80.0).is_none());
}

#[test]
fn project_jacobian_matches_finite_differences() {
    let cam = wide_lens();
    let p = Point3::new(0.8, -0.5, 3.0);
    let (_, j) = cam.project_jacobian(&p).unwrap();
    let h = 1e-6;
    for axis in 0..3 {
        let mut dp = Vector3::zeros();
        dp[axis] = h;
        let d = (cam.project(&(p + dp)).unwrap() - cam.project(&(p - dp)).unwrap()) / (2.0 * h);
        assert!((j[(0, axis)] - d.x).abs() < 1e-5, "axis {axis}");
        assert!((j[(1, axis)] - d.y).abs() < 1e-5, "axis {axis}");
    }
}

#[test]
fn opencv_coefficient_vector_round_trip() {
    let d = wide_lens().distortion;
    assert_eq!(Distortion::from_opencv(&d.to_opencv()), Some(d));
    assert_eq!(
        Distortion::from_opencv(&[0.1, 0.2, 0.0, 0.0]).unwrap().k1,
        0.1
    );
    assert!(Distortion::from_opencv(&[0.1, 0.2, 0.3]).is_none());
}
