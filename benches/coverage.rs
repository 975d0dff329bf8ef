//! Exact pattern coverage of pixel footprints (what the renderer integrates) against the
//! alternative a renderer would otherwise use: supersampling `reflectance_at` on a 4 x 4 grid.
//!
//! `cargo bench --bench coverage -- --quick`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use shaketrack::geometry::Point2;
use shaketrack::scene::{Preset, Reflectance};

/// 9.15 mm footprints (the roof GSD), slightly sheared, sweeping a 22 x 22 cm area.
fn footprints() -> Vec<[Point2; 4]> {
    let g = 0.00915;
    let mut out = Vec::new();
    for j in 0..24 {
        for i in 0..24 {
            let (x, y) = (-0.11 + g * f64::from(i), -0.11 + g * f64::from(j));
            out.push([
                Point2::new(x, y),
                Point2::new(x + g, y + 0.0003),
                Point2::new(x + g - 0.0003, y + g),
                Point2::new(x - 0.0002, y + g),
            ]);
        }
    }
    out
}

fn supersampled(p: &shaketrack::scene::Pattern, q: &[Point2; 4]) -> f32 {
    // Bilinear map of the unit square onto the quad, 4 x 4 samples.
    let mut sum = 0.0f32;
    for j in 0..4 {
        for i in 0..4 {
            let (u, v) = ((f64::from(i) + 0.5) / 4.0, (f64::from(j) + 0.5) / 4.0);
            let a = q[0].coords * (1.0 - u) + q[1].coords * u;
            let b = q[3].coords * (1.0 - u) + q[2].coords * u;
            let s = Point2::from(a * (1.0 - v) + b * v);
            sum += p
                .reflectance_at(s)
                .unwrap_or(Reflectance::grey(0.35))
                .luminance();
        }
    }
    sum / 16.0
}

fn bench(c: &mut Criterion) {
    let quads = footprints();
    for preset in [Preset::Type1, Preset::Type3, Preset::Type4] {
        let pattern = preset.pattern();
        c.bench_function(&format!("coverage exact {} (576 px)", preset.name()), |b| {
            b.iter(|| {
                let mut s = 0.0f32;
                for q in &quads {
                    let cov = pattern.coverage(black_box(q));
                    s += cov.mean_reflectance(Reflectance::grey(0.35)).luminance();
                }
                s
            })
        });
        c.bench_function(
            &format!("supersample 4x4 {} (576 px)", preset.name()),
            |b| {
                b.iter(|| {
                    let mut s = 0.0f32;
                    for q in &quads {
                        s += supersampled(&pattern, black_box(q));
                    }
                    s
                })
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
