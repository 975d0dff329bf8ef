//! Shake-table input: analytic double integral, scaling, consistency of displacement, velocity and
//! acceleration, and the peak strokes of the shared records scaled to MID 15's PIA.

use shaketrack::motion::input::{InputOptions, TableMotion, quintic_hermite, table_motion};
use shaketrack::motion::records::{Component, G, read_components, read_record};
use std::f64::consts::PI;
use std::path::Path;

const SHARED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/ground_motions");

/// Gabor displacement d = A g sin(ωt), g = exp(−((t − tc)/σ)²), and its exact second derivative.
fn gabor(t: f64, f: f64) -> (f64, f64) {
    let (amp, tc, sigma, w) = (0.05, 10.0, 2.0, 2.0 * PI * f);
    let u = (t - tc) / sigma;
    let g = (-u * u).exp();
    let g1 = -2.0 * u / sigma * g;
    let g2 = (4.0 * u * u - 2.0) / (sigma * sigma) * g;
    let (s, c) = (w * t).sin_cos();
    (
        amp * g * s,
        amp * (g2 * s + 2.0 * g1 * w * c - g * w * w * s),
    )
}

fn gabor_component(f: f64, dt: f64, n: usize) -> (Component, Vec<f64>) {
    let (d, a): (Vec<f64>, Vec<f64>) = (0..n).map(|i| gabor(i as f64 * dt, f)).unzip();
    (
        Component {
            name: "test".into(),
            dt_s: dt,
            acc_m_s2: a,
            header_peak_m_s2: None,
            header_peak_resolution_m_s2: None,
            data_line: 1,
        },
        d,
    )
}

#[test]
fn quintic_hermite_is_exact_for_quintics() {
    let p = |t: f64| 1.0 - 2.0 * t + 0.5 * t * t + 3.0 * t.powi(3) - t.powi(4) + 0.7 * t.powi(5);
    let v = |t: f64| -2.0 + t + 9.0 * t * t - 4.0 * t.powi(3) + 3.5 * t.powi(4);
    let a = |t: f64| 1.0 + 18.0 * t - 12.0 * t * t + 14.0 * t.powi(3);
    let (t0, h) = (0.3, 0.25);
    for s in [0.0, 0.1, 0.5, 0.77, 1.0] {
        let t = t0 + s * h;
        let (x, xd, xdd) = quintic_hermite(
            [p(t0), p(t0 + h)],
            [v(t0), v(t0 + h)],
            [a(t0), a(t0 + h)],
            h,
            s,
        );
        assert!(
            (x - p(t)).abs() < 1e-13 && (xd - v(t)).abs() < 1e-12 && (xdd - a(t)).abs() < 1e-11
        );
    }
}

#[test]
fn table_displacement_matches_the_analytic_double_integral() {
    let dt = 0.01;
    let (c, d_true) = gabor_component(1.5, dt, 2001);
    let opt = InputOptions::default();
    let m = table_motion([Some(&c), None, None], &opt).unwrap();
    // The table starts and ends exactly at rest.
    assert_eq!(m.disp[0][0], 0.0);
    assert_eq!(*m.disp[0].last().unwrap(), 0.0);
    assert!(m.vel[0][0].abs() < 1e-6 && m.vel[0].last().unwrap().abs() < 1e-6);
    let peak = d_true.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    let mut worst: f64 = 0.0;
    for (i, d) in d_true.iter().enumerate() {
        let st = m.at(m.record_start_s + i as f64 * dt);
        worst = worst.max((st.disp[0] - d).abs());
    }
    assert!(worst < 0.01 * peak, "worst {worst:e} of peak {peak}");
    assert!((m.peak_stroke_m[0] - peak).abs() < 0.01 * peak);
    // Unmapped axes stay still.
    assert!(m.disp[1].iter().chain(&m.acc[2]).all(|v| *v == 0.0));
}

fn check_consistency(m: &TableMotion) {
    // Acceleration is the second derivative of displacement: compare with a central difference of
    // the interpolated displacement at off-sample instants, relative to the peak acceleration.
    for k in 0..3 {
        let pa = m.peak_acc_m_s2[k].max(1e-12);
        let pv = m.vel[k].iter().fold(0.0_f64, |a, b| a.max(b.abs()));
        let h = m.dt_s;
        let mut worst: f64 = 0.0;
        let mut t = m.record_start_s + 0.37 * h;
        while t < m.duration_s() - m.record_start_s {
            let (a, b, c) = (m.at(t - h), m.at(t), m.at(t + h));
            let fd_acc = (a.disp[k] - 2.0 * b.disp[k] + c.disp[k]) / (h * h);
            let fd_vel = (c.disp[k] - a.disp[k]) / (2.0 * h);
            worst = worst.max((fd_acc - b.acc[k]).abs() / pa);
            assert!(
                (fd_vel - b.vel[k]).abs() < 5e-4 * pv,
                "axis {k} t {t}: {fd_vel} vs {}",
                b.vel[k]
            );
            t += 0.0371;
        }
        assert!(worst < 5e-3, "axis {k}: |d'' − a| / peak a = {worst:e}");
    }
}

#[test]
fn scaling_to_the_target_pia_and_consistency() {
    let (cx, _) = gabor_component(1.5, 0.01, 2001);
    let (cy, _) = gabor_component(2.5, 0.01, 1500);
    let (cz, _) = gabor_component(4.0, 0.005, 3000);
    let opt = InputOptions {
        target_peak_g: [Some(0.59), Some(0.63), Some(1.16)],
        ..Default::default()
    };
    let m = table_motion([Some(&cx), Some(&cy), Some(&cz)], &opt).unwrap();
    for (k, t) in [0.59, 0.63, 1.16].iter().enumerate() {
        assert!((m.peak_acc_m_s2[k] - t * G).abs() < 1e-9, "{k}");
        assert_eq!(m.acc[k].len(), m.len());
    }
    check_consistency(&m);
}

/// Peak strokes of the shared records scaled to MID 15's PIA (0.59 / 0.63 / 1.16 g).
#[test]
fn peak_strokes_of_records_scaled_to_mid15() {
    let r = Path::new(SHARED).join("records");
    let sets: Vec<(&str, Vec<std::path::PathBuf>, [usize; 3])> = vec![
        (
            "02 Ferndale 2022 89486 (X=90, Y=180, Z=Up)",
            vec![r.join("02_ferndale2022_fortuna_89486/ce89486SampleInput.v2")],
            [1, 0, 2],
        ),
        (
            "05 Kobe Nishi-Akashi (X=000, Y=090)",
            vec![
                r.join("05_kobe1995_nishi-akashi/RSN1111_KOBE_NIS000.csv"),
                r.join("05_kobe1995_nishi-akashi/RSN1111_KOBE_NIS090.csv"),
            ],
            [0, 1, 9],
        ),
        (
            "07 El Centro #9 (X=180, Y=270, Z=UP)",
            vec![
                r.join("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"),
                r.join("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC270-hor2.AT2"),
                r.join("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC-UP.AT2"),
            ],
            [0, 1, 2],
        ),
        (
            "08 Corralitos (X=000, Y=090, Z=UP)",
            vec![
                r.join("08_lomaprieta1989_corralitos/RSN753_LOMAP_CLS000-hor1.AT2"),
                r.join("08_lomaprieta1989_corralitos/RSN753_LOMAP_CLS090-hor2.AT2"),
                r.join("08_lomaprieta1989_corralitos/RSN753_LOMAP_CLS-UP.AT2"),
            ],
            [0, 1, 2],
        ),
        (
            "09 Saticoy (X=032, Y=122)",
            vec![
                r.join("09_northridge1994_saticoy/RSN1048_NORTHR_STC_032.csv"),
                r.join("09_northridge1994_saticoy/RSN1048_NORTHR_STC_122.csv"),
            ],
            [0, 1, 9],
        ),
    ];
    for (label, files, map) in sets {
        let rec = if files.len() == 1 {
            read_record(&files[0]).unwrap()
        } else {
            read_components(&files).unwrap()
        };
        let comps: [Option<&Component>; 3] = std::array::from_fn(|k| rec.components.get(map[k]));
        let target = [Some(0.59), Some(0.63), comps[2].map(|_| 1.16)];
        let opt = InputOptions {
            target_peak_g: target,
            dt_s: 1.0 / 512.0,
            ..Default::default()
        };
        let m = table_motion(comps, &opt).unwrap();
        eprintln!(
            "{label:46} stroke X {:.3} m, Y {:.3} m, Z {:.3} m; peak vel X {:.2} Y {:.2} m/s; scale X {:.3} Y {:.3} Z {:.3}",
            m.peak_stroke_m[0],
            m.peak_stroke_m[1],
            m.peak_stroke_m[2],
            m.vel[0].iter().fold(0.0_f64, |a, b| a.max(b.abs())),
            m.vel[1].iter().fold(0.0_f64, |a, b| a.max(b.abs())),
            m.scale[0],
            m.scale[1],
            m.scale[2],
        );
        for (k, tk) in target.iter().enumerate() {
            if let Some(t) = tk {
                assert!((m.peak_acc_m_s2[k] - t * G).abs() < 1e-9);
            }
            assert!(
                m.peak_stroke_m[k].is_finite()
                    && m.disp[k][0] == 0.0
                    && *m.disp[k].last().unwrap() == 0.0
            );
        }
        // The processed acceleration keeps the record's shape: correlation with the scaled record
        // (resampled at the record's own samples) above 0.99 on each mapped axis.
        for (k, ck) in comps.iter().enumerate() {
            let Some(c) = ck else { continue };
            let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
            for (i, a) in c.acc_m_s2.iter().enumerate() {
                let b = m.at(m.record_start_s + i as f64 * c.dt_s).acc[k];
                sxy += a * b;
                sxx += a * a;
                syy += b * b;
            }
            let r = sxy / (sxx * syy).sqrt();
            assert!(r > 0.99, "{label} axis {k}: correlation {r}");
        }
    }
}

/// The synthetic M 6.7 motion scaled to MID 15's PIA, as the default scenes use it.
#[test]
fn synthetic_motion_scaled_to_mid15() {
    use shaketrack::motion::synthetic::{StochasticOptions, simulate};
    let s = simulate(&StochasticOptions::default());
    let c = &s.components;
    let opt = InputOptions {
        target_peak_g: [Some(0.59), Some(0.63), Some(1.16)],
        dt_s: 1.0 / 512.0,
        ..Default::default()
    };
    let m = table_motion([Some(&c[0]), Some(&c[1]), Some(&c[2])], &opt).unwrap();
    eprintln!(
        "synthetic seed 0 at MID 15 PIA: stroke X {:.3} Y {:.3} Z {:.3} m",
        m.peak_stroke_m[0], m.peak_stroke_m[1], m.peak_stroke_m[2]
    );
    assert!(
        m.peak_stroke_m[0] < 0.89 && m.peak_stroke_m[1] < 0.89,
        "beyond the LHPOST6 stroke"
    );
    check_consistency(&m);
}
