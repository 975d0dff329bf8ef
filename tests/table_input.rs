//! Shake-table input: analytic double integral, scaling, consistency of displacement, velocity and
//! acceleration, and the peak strokes of the real records scaled to MID 15's PIA (the committed
//! copies always; Ferndale 2022, which may not be copied, with `SHAKETRACK_SHARED` set).

#[path = "data_support/mod.rs"]
mod data;

use shaketrack::motion::input::{InputOptions, TableMotion, quintic_hermite, table_motion};
use shaketrack::motion::records::{Component, G, read_components, read_record};
use std::f64::consts::PI;
use std::path::PathBuf;

use data::committed_record;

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
                (fd_vel - b.vel[k]).abs() <= 5e-4 * pv,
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

/// Peak strokes of the committed records scaled to MID 15's PIA (0.59 / 0.63 / 1.16 g).
#[test]
fn peak_strokes_of_records_scaled_to_mid15() {
    let r = committed_record;
    peak_strokes_at_mid15(vec![
        (
            "05 Kobe Nishi-Akashi (X=000, Y=090)",
            vec![
                r("05_kobe1995_nishi-akashi/RSN1111_KOBE_NIS000.csv"),
                r("05_kobe1995_nishi-akashi/RSN1111_KOBE_NIS090.csv"),
            ],
            [0, 1, 9],
        ),
        (
            "07 El Centro #9 (X=180, Y=270, Z=UP)",
            vec![
                r("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"),
                r("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC270-hor2.AT2"),
                r("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC-UP.AT2"),
            ],
            [0, 1, 2],
        ),
        (
            "08 Corralitos (X=000, Y=090, Z=UP)",
            vec![
                r("08_lomaprieta1989_corralitos/RSN753_LOMAP_CLS000-hor1.AT2"),
                r("08_lomaprieta1989_corralitos/RSN753_LOMAP_CLS090-hor2.AT2"),
                r("08_lomaprieta1989_corralitos/RSN753_LOMAP_CLS-UP.AT2"),
            ],
            [0, 1, 2],
        ),
        (
            "09 Saticoy (X=032, Y=122)",
            vec![
                r("09_northridge1994_saticoy/RSN1048_NORTHR_STC_032.csv"),
                r("09_northridge1994_saticoy/RSN1048_NORTHR_STC_122.csv"),
            ],
            [0, 1, 9],
        ),
    ]);
}

/// The same for Ferndale 2022 at CESMD 89486 (the record of MID 12 and 15), from the shared folder.
#[test]
fn peak_strokes_of_the_shared_ferndale_record_scaled_to_mid15() {
    let Some(shared) =
        data::shared("record 02 Ferndale 2022 Fortuna, marked \"no\" in shared/ground_motions")
    else {
        return;
    };
    peak_strokes_at_mid15(vec![(
        "02 Ferndale 2022 89486 (X=90, Y=180, Z=Up)",
        vec![
            shared
                .join("ground_motions/records/02_ferndale2022_fortuna_89486/ce89486SampleInput.v2"),
        ],
        [1, 0, 2],
    )]);
}

/// Each record (label, its files, the component index per axis X, Y, Z; 9: none) scaled to MID
/// 15's PIA: the peak acceleration met exactly, the table at rest at both ends, the record's shape
/// kept.
fn peak_strokes_at_mid15(sets: Vec<(&str, Vec<PathBuf>, [usize; 3])>) {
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

/// A long-period pulse (0.15 Hz, large stroke) under a 3 Hz one that sets the peak acceleration.
fn two_band_component(dt: f64, n: usize) -> Component {
    let pulse = |t: f64, f: f64, amp: f64, tc: f64, sigma: f64| {
        let w = 2.0 * PI * f;
        let u = (t - tc) / sigma;
        let g = (-u * u).exp();
        let g1 = -2.0 * u / sigma * g;
        let g2 = (4.0 * u * u - 2.0) / (sigma * sigma) * g;
        let (s, c) = (w * t).sin_cos();
        amp * (g2 * s + 2.0 * g1 * w * c - g * w * w * s)
    };
    let acc = (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            pulse(t, 0.15, 0.4, 30.0, 8.0) + pulse(t, 3.0, 0.01, 30.0, 3.0)
        })
        .collect();
    Component {
        name: "two bands".into(),
        dt_s: dt,
        acc_m_s2: acc,
        header_peak_m_s2: None,
        header_peak_resolution_m_s2: None,
        data_line: 1,
    }
}

#[test]
fn a_stroke_limit_high_passes_the_axis_until_it_fits() {
    // Fine enough for check_consistency's central differences of the 3 Hz content.
    let dt = 1.0 / 512.0;
    let c = two_band_component(dt, 60 * 512 + 1);
    let base = InputOptions {
        dt_s: dt,
        target_peak_g: [None, None, Some(0.5)],
        ..Default::default()
    };
    let free = table_motion([None, None, Some(&c)], &base).unwrap();
    assert_eq!(free.highpass_hz[2], base.highpass_hz);
    // The 3 Hz pulse scaled to 0.5 g strokes about 0.5 g / (2π 3 Hz)² ≈ 14 mm; the long pulse
    // adds far more.
    let hf_stroke = 0.5 * G / (2.0 * PI * 3.0_f64).powi(2);
    assert!(
        free.peak_stroke_m[2] > 5.0 * hf_stroke,
        "{}",
        free.peak_stroke_m[2]
    );
    let limit = 3.0 * hf_stroke;
    let limited = table_motion(
        [None, None, Some(&c)],
        &InputOptions {
            stroke_limit_m: [None, None, Some(limit)],
            ..base.clone()
        },
    )
    .unwrap();
    let corner = limited.highpass_hz[2];
    assert!(corner > base.highpass_hz && corner < 1.0, "corner {corner}");
    assert!(limited.peak_stroke_m[2] <= limit);
    // The peak acceleration is still met exactly and the motion stays consistent.
    assert!((limited.peak_acc_m_s2[2] - 0.5 * G).abs() < 1e-9);
    check_consistency(&limited);
    // The same as processing at that corner without a limit, and the next lower corner of the
    // 2^(1/8) ladder would not have fitted.
    let at = |hz: f64| {
        table_motion(
            [None, None, Some(&c)],
            &InputOptions {
                highpass_hz: hz,
                ..base.clone()
            },
        )
        .unwrap()
    };
    assert_eq!(at(corner).disp[2], limited.disp[2]);
    assert!(at(corner / 2f64.powf(0.125)).peak_stroke_m[2] > limit);
    // A limit the input already fits changes nothing.
    let loose = table_motion(
        [None, None, Some(&c)],
        &InputOptions {
            stroke_limit_m: [Some(1e-6), Some(1e-6), Some(10.0)],
            ..base.clone()
        },
    )
    .unwrap();
    assert_eq!(loose.disp, free.disp);
}

#[test]
fn an_unreachable_or_invalid_stroke_limit_is_an_error() {
    let dt = 1.0 / 128.0;
    let c = two_band_component(dt, 60 * 128 + 1);
    let opt = |limit: f64| InputOptions {
        dt_s: dt,
        target_peak_g: [None, None, Some(0.5)],
        stroke_limit_m: [None, None, Some(limit)],
        ..Default::default()
    };
    // The 3 Hz pulse alone strokes ~14 mm: 1 mm cannot be reached by high-passing below 1 Hz.
    let err = table_motion([None, None, Some(&c)], &opt(1e-3)).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("axis 2") && msg.contains("0.001 m") && msg.contains("Hz"),
        "{msg}"
    );
    for bad in [0.0, -1.0, f64::NAN] {
        let msg = table_motion([None, None, Some(&c)], &opt(bad))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("stroke_limit_m"), "{msg}");
    }
}
