//! Cross-checks of the geometry core against OpenCV 4.6 (`--features opencv`).
#![cfg(feature = "opencv")]

use opencv::core::{Mat, Point2d, Point3d, TermCriteria, TermCriteria_Type, Vector, no_array};
use opencv::prelude::*;
use shaketrack::geometry::{Camera, Distortion, Point2, Point3, Pose, Vector3};

fn camera_mat(cam: &Camera) -> Mat {
    Mat::from_slice_2d(&[
        [cam.fx, cam.skew, cam.cx],
        [0.0, cam.fy, cam.cy],
        [0.0, 0.0, 1.0],
    ])
    .unwrap()
}

fn dist_mat(d: &Distortion) -> Mat {
    Mat::from_slice(&d.to_opencv())
        .unwrap()
        .try_clone()
        .unwrap()
}

fn cameras() -> Vec<Camera> {
    let p1 = Camera::default().with_distortion(Distortion {
        k1: -0.0213,
        k2: 0.0581,
        p1: 0.00012,
        p2: -0.00009,
        k3: -0.041,
        ..Distortion::NONE
    });
    let wide = Camera {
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
    };
    let rational = Camera {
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
        ..wide
    };
    vec![p1, wide, rational]
}

#[test]
fn project_points_agrees_with_opencv() {
    let pose = Pose::from_axis_angle(
        Vector3::new(3.05, 0.04, -0.02),
        Vector3::new(0.3, -0.2, 54.7),
    );
    for cam in cameras() {
        let mut world = Vector::<Point3d>::new();
        let mut ours = Vec::new();
        for i in 0..15 {
            for j in 0..9 {
                let p = Point3::new(
                    -20.0 + 40.0 * i as f64 / 14.0,
                    -11.0 + 22.0 * j as f64 / 8.0,
                    20.73 * ((i + j) % 2) as f64,
                );
                // Keep to the field of view of each camera.
                let pc = pose.transform_point(&p);
                if (pc.x / pc.z).abs() > 0.7 * cam.cx / cam.fx
                    || (pc.y / pc.z).abs() > 0.7 * cam.cy / cam.fy
                {
                    continue;
                }
                world.push(Point3d::new(p.x, p.y, p.z));
                ours.push(cam.project_world(&pose, &p).unwrap());
            }
        }
        let rvec = Mat::from_slice(pose.axis_angle().as_slice())
            .unwrap()
            .try_clone()
            .unwrap();
        let tvec = Mat::from_slice(pose.translation.as_slice())
            .unwrap()
            .try_clone()
            .unwrap();
        let mut theirs = Vector::<Point2d>::new();
        opencv::calib3d::project_points(
            &world,
            &rvec,
            &tvec,
            &camera_mat(&cam),
            &dist_mat(&cam.distortion),
            &mut theirs,
            &mut no_array(),
            0.0,
        )
        .unwrap();
        assert!(ours.len() > 20);
        let worst = ours
            .iter()
            .zip(theirs.iter())
            .map(|(a, b)| ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt())
            .fold(0.0f64, f64::max);
        eprintln!(
            "projectPoints: {} points, worst difference {worst:e} px",
            ours.len()
        );
        assert!(worst < 1e-6, "worst {worst:e} px");
    }
}

#[test]
fn undistort_points_agrees_with_opencv() {
    for cam in cameras() {
        let mut src = Vector::<Point2d>::new();
        let mut ours = Vec::new();
        for i in 0..=24 {
            for j in 0..=16 {
                // Inner 80 % of the frame, where OpenCV's fixed-point iteration converges.
                let px = Point2::new(
                    0.1 * cam.width as f64 + 0.8 * cam.width as f64 * i as f64 / 24.0,
                    0.1 * cam.height as f64 + 0.8 * cam.height as f64 * j as f64 / 16.0,
                );
                src.push(Point2d::new(px.x, px.y));
                ours.push(cam.undistort_pixel(px).unwrap());
            }
        }
        let mut theirs = Vector::<Point2d>::new();
        let k = camera_mat(&cam);
        let criteria = TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            1000,
            1e-15,
        )
        .unwrap();
        opencv::calib3d::undistort_points_iter(
            &src,
            &mut theirs,
            &k,
            &dist_mat(&cam.distortion),
            &no_array(),
            &k,
            criteria,
        )
        .unwrap();
        let worst = ours
            .iter()
            .zip(theirs.iter())
            .map(|(a, b)| ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt())
            .fold(0.0f64, f64::max);
        eprintln!(
            "undistortPoints: {} points, worst difference {worst:e} px",
            ours.len()
        );
        assert!(worst < 1e-6, "worst {worst:e} px");
    }
}
