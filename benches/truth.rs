//! Truth for a 60 s CD Phase II test: the building response (Newmark at 1/1024 s, 18 DoFs), then
//! 38 roof targets at 3596 frames (59.94 fps) x 2 instants (top and bottom rows of a rolling
//! shutter), the camera pose at those instants, and 11 accelerometers at 256 Hz.
//!
//! `cargo bench --bench truth`; `TRUTH_ITERATIONS=20 cargo bench --bench truth` instead times 20
//! full runs with `Instant` and prints the mean wall time per part (run it under `time` to see the
//! CPU time on a loaded machine).

use criterion::{Criterion, criterion_group};
use std::hint::black_box;

use shaketrack::geometry::{Point3, Vector3};
use shaketrack::motion::accelerometer::{Accelerometer, SensorParams, record};
use shaketrack::motion::building::{
    Building, BuildingParams, BuildingResponse, NewmarkOptions, RECOMMENDED_STEP, TableMotion,
};
use shaketrack::motion::drift::{DriftParams, HoverDrift};

const DURATION: f64 = 60.0;
const FRAMES: usize = 3596;
const FPS: f64 = 59.94;
/// Rolling-shutter readout of a frame (s): the bottom row is exposed this much after the top row.
const READOUT: f64 = 1.0 / 60.0 * 0.9;

fn table() -> TableMotion {
    let n = (DURATION / RECOMMENDED_STEP) as usize + 1;
    let f = |t: f64, p: f64| {
        let env = (std::f64::consts::PI * t / DURATION).sin().powi(2);
        env * (4.0 * (5.5 * t + p).sin() + 3.0 * (9.1 * t + 2.0 * p).sin() + (23.0 * t).cos())
    };
    let ax: Vec<f64> = (0..n)
        .map(|i| f(i as f64 * RECOMMENDED_STEP, 0.0))
        .collect();
    let ay: Vec<f64> = (0..n)
        .map(|i| f(i as f64 * RECOMMENDED_STEP, 1.0))
        .collect();
    let az: Vec<f64> = (0..n)
        .map(|i| 0.2 * f(i as f64 * RECOMMENDED_STEP, 2.0))
        .collect();
    TableMotion::from_acceleration(RECOMMENDED_STEP, [&ax, &ay, &az]).unwrap()
}

fn targets() -> Vec<Point3> {
    (0..38)
        .map(|i| {
            let a = i as f64 / 38.0 * std::f64::consts::TAU;
            Point3::new(4.8 * a.cos(), 4.8 * a.sin(), 20.73)
        })
        .collect()
}

fn sensors() -> Vec<Accelerometer> {
    (0..11)
        .map(|i| Accelerometer {
            channel: format!("S{i}"),
            position: Point3::new(-5.0 + i as f64, 4.0 - 0.8 * i as f64, 20.73),
            axis: if i % 2 == 0 {
                Vector3::x()
            } else {
                Vector3::y()
            },
            bias: None,
            gain_error: None,
        })
        .collect()
}

/// Each target at the instants its top and bottom image rows are exposed (row fraction from its
/// Y position: the image's rows run along world -Y for a nadir camera with yaw 0), and the camera
/// pose at the frame's first and last rows.
fn targets_and_camera(r: &BuildingResponse, drift: &HoverDrift, targets: &[Point3]) -> f64 {
    let mut acc = 0.0;
    for k in 0..FRAMES {
        let t0 = k as f64 / FPS;
        for t in [t0, t0 + READOUT] {
            acc += drift.camera_from_world(t).translation.z;
        }
        for p in targets {
            let row = 0.5 - p.y / 40.0;
            for drow in [-0.004, 0.004] {
                let t = t0 + (row + drow) * READOUT;
                acc += r.roof_pose(t).transform_point(p).x;
            }
        }
    }
    acc
}

fn evaluate(
    r: &BuildingResponse,
    drift: &HoverDrift,
    targets: &[Point3],
    sensors: &[Accelerometer],
) -> f64 {
    let acc = targets_and_camera(r, drift, targets);
    let rec = record(
        sensors,
        r,
        &SensorParams::default(),
        (DURATION * 256.0) as usize,
        0,
    )
    .unwrap();
    acc + rec.channels[0].samples[100]
}

fn bench(c: &mut Criterion) {
    let building = Building::new(BuildingParams::default()).unwrap();
    let table = table();
    let drift = HoverDrift::new(DriftParams::default(), 0).unwrap();
    let (t, s) = (targets(), sensors());
    let mut g = c.benchmark_group("truth_60s");
    g.sample_size(10);
    g.bench_function("building_response", |b| {
        b.iter(|| {
            building
                .simulate(black_box(&table), &NewmarkOptions::default())
                .unwrap()
        })
    });
    let r = building
        .simulate(&table, &NewmarkOptions::default())
        .unwrap();
    g.bench_function("targets_and_camera", |b| {
        b.iter(|| targets_and_camera(black_box(&r), &drift, &t))
    });
    g.bench_function("sensors", |b| {
        b.iter(|| {
            record(
                &s,
                black_box(&r),
                &SensorParams::default(),
                (DURATION * 256.0) as usize,
                0,
            )
            .unwrap()
        })
    });
    g.bench_function("total", |b| {
        b.iter(|| {
            let r = building
                .simulate(black_box(&table), &NewmarkOptions::default())
                .unwrap();
            evaluate(&r, &drift, &t, &s)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
fn main() {
    if let Ok(n) = std::env::var("TRUTH_ITERATIONS") {
        let n: usize = n.parse().unwrap();
        let building = Building::new(BuildingParams::default()).unwrap();
        let table = table();
        let drift = HoverDrift::new(DriftParams::default(), 0).unwrap();
        let (t, s) = (targets(), sensors());
        let start = std::time::Instant::now();
        let mut parts = [0.0f64; 3];
        for _ in 0..n {
            let a = std::time::Instant::now();
            let r = building
                .simulate(black_box(&table), &NewmarkOptions::default())
                .unwrap();
            let b = std::time::Instant::now();
            black_box(targets_and_camera(&r, &drift, &t));
            let c = std::time::Instant::now();
            black_box(
                record(
                    &s,
                    &r,
                    &SensorParams::default(),
                    (DURATION * 256.0) as usize,
                    0,
                )
                .unwrap(),
            );
            let d = std::time::Instant::now();
            parts[0] += (b - a).as_secs_f64();
            parts[1] += (c - b).as_secs_f64();
            parts[2] += (d - c).as_secs_f64();
        }
        println!(
            "wall per iteration {:?}, parts {:?}",
            start.elapsed() / n as u32,
            parts.map(|p| p / n as f64)
        );
        return;
    }
    benches();
}
