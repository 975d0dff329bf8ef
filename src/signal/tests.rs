//! Tests of the signal module: SciPy references (computed once, hard-coded) and analytic checks.

use super::*;
use std::f64::consts::PI;

// References from SciPy 1.17.1 (NumPy 2.4.6), computed once with:
//   from scipy.signal import butter
//   butter(4, [0.1, 50], 'bandpass', fs=256.0, output='sos')
//   butter(4, 10, 'lowpass', fs=256.0, output='sos')
//   butter(3, 5, 'lowpass', fs=100.0, output='sos')
//   butter(2, 0.5, 'highpass', fs=100.0, output='sos')
const SCIPY_BP_4_01_50_256: [[f64; 6]; 4] = [
    [
        0.04294461864018259,
        0.08588923728036518,
        0.04294461864018259,
        1.0,
        -0.3634148567015596,
        0.07034893631896609,
    ],
    [1.0, 2.0, 1.0, 1.0, -0.4963871540354584, 0.47147541831605366],
    [1.0, -2.0, 1.0, 1.0, -1.995457991428025, 0.9954640376241478],
    [1.0, -2.0, 1.0, 1.0, -1.9981218756360064, 0.9981279000354282],
];
const SCIPY_LP_4_10_256: [[f64; 6]; 2] = [
    [
        0.00016776830356445748,
        0.00033553660712891495,
        0.00016776830356445748,
        1.0,
        -1.5843913426694938,
        0.6333405108873716,
    ],
    [1.0, 2.0, 1.0, 1.0, -1.7750137586439378, 0.829852133937329],
];
const SCIPY_LP_3_5_100: [[f64; 6]; 2] = [
    [
        0.00289819463372143,
        0.00579638926744286,
        0.00289819463372143,
        1.0,
        -0.726542528005361,
        0.0,
    ],
    [1.0, 1.0, 0.0, 1.0, -1.647552215703991, 0.7323389172728038],
];
const SCIPY_HP_2_05_100: [[f64; 6]; 1] = [[
    0.9780304792065599,
    -1.9560609584131199,
    0.9780304792065599,
    1.0,
    -1.9555782403150352,
    0.9565436765112031,
]];

fn assert_sos(got: &Sos, want: &[[f64; 6]]) {
    assert_eq!(got.sections.len(), want.len());
    let mut worst: f64 = 0.0;
    for (g, w) in got.sections.iter().zip(want) {
        for (a, b) in g.iter().zip(w) {
            worst = worst.max((a - b).abs() / (1.0 + b.abs()));
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "section {g:?} vs SciPy {w:?}"
            );
        }
    }
    eprintln!("largest |coefficient - SciPy| / (1 + |SciPy|): {worst:e}");
}

#[test]
fn butter_matches_scipy_coefficients() {
    assert_sos(
        &butter(4, Band::BandPass(0.1, 50.0), 256.0).unwrap(),
        &SCIPY_BP_4_01_50_256,
    );
    assert_sos(
        &butter(4, Band::LowPass(10.0), 256.0).unwrap(),
        &SCIPY_LP_4_10_256,
    );
    assert_sos(
        &butter(3, Band::LowPass(5.0), 100.0).unwrap(),
        &SCIPY_LP_3_5_100,
    );
    assert_sos(
        &butter(2, Band::HighPass(0.5), 100.0).unwrap(),
        &SCIPY_HP_2_05_100,
    );
}

/// x_i = sin(0.05 i) + 0.3 cos(0.7 i) + 0.01 i, i = 0..200.
fn scipy_test_signal() -> Vec<f64> {
    (0..200)
        .map(|i| {
            let t = i as f64;
            (0.05 * t).sin() + 0.3 * (0.7 * t).cos() + 0.01 * t
        })
        .collect()
}

#[test]
fn sosfilt_and_sosfiltfilt_match_scipy() {
    // SciPy 1.17.1: sos2 = butter(3, 5, 'lowpass', fs=100.0, output='sos');
    // sos = butter(4, [0.1, 50], 'bandpass', fs=256.0, output='sos');
    // y1 = sosfilt(sos2, x); y2 = sosfiltfilt(sos2, x); y3 = sosfiltfilt(sos, x)
    // rows: (index, y1, y2, y3)
    let want: [(usize, f64, f64, f64); 6] = [
        (
            0,
            0.000869458390116429,
            0.293444011668882,
            0.11107600902738168,
        ),
        (
            1,
            0.005511381527563545,
            0.2876896856465411,
            0.0644063247831283,
        ),
        (
            17,
            0.5973425503382723,
            0.9242073442097807,
            0.9079835360788455,
        ),
        (
            99,
            -0.09157365273271685,
            0.020066626101574003,
            -0.241698359554269,
        ),
        (150, 2.23934536249767, 2.4375249954392655, 1.605370968675446),
        (
            199,
            1.6977421257028764,
            1.6131798950689138,
            0.6599201298114883,
        ),
    ];
    let x = scipy_test_signal();
    let lp = butter(3, Band::LowPass(5.0), 100.0).unwrap();
    let bp = butter(4, Band::BandPass(0.1, 50.0), 256.0).unwrap();
    let y1 = lp.filter(&x);
    let y2 = lp.filtfilt(&x).unwrap();
    let y3 = bp.filtfilt(&x).unwrap();
    let mut worst: f64 = 0.0;
    for (i, a, b, c) in want {
        worst = worst
            .max((y1[i] - a).abs())
            .max((y2[i] - b).abs())
            .max((y3[i] - c).abs());
    }
    eprintln!("largest |output - SciPy|: {worst:e}");
    // The band-pass's poles sit within 2e-3 of the unit circle: allow for rounding amplification.
    assert!(worst < 1e-9, "worst difference to SciPy {worst:e}");
}

#[test]
fn gains_at_cutoff_dc_and_nyquist() {
    let fs = 256.0;
    let lp = butter(4, Band::LowPass(10.0), fs).unwrap();
    assert!((lp.gain(10.0, fs) - 0.5_f64.sqrt()).abs() < 1e-12);
    assert!((lp.gain(0.0, fs) - 1.0).abs() < 1e-12);
    assert!(lp.gain(fs / 2.0, fs) < 1e-12);
    let hp = butter(5, Band::HighPass(0.5), fs).unwrap();
    assert!((hp.gain(0.5, fs) - 0.5_f64.sqrt()).abs() < 1e-12);
    assert!(hp.gain(0.0, fs) < 1e-12);
    assert!((hp.gain(fs / 2.0, fs) - 1.0).abs() < 1e-12);
    let bp = butter(4, Band::BandPass(0.1, 50.0), fs).unwrap();
    for f in [0.1, 50.0] {
        assert!(
            (bp.gain(f, fs) - 0.5_f64.sqrt()).abs() < 1e-9,
            "{f}: {}",
            bp.gain(f, fs)
        );
    }
    // Pass-band centre (geometric mean of the pre-warped edges maps back near sqrt(0.1*50)).
    assert!((bp.gain(2.236, fs) - 1.0).abs() < 1e-4);
    assert!(bp.gain(0.0, fs) < 1e-12 && bp.gain(fs / 2.0, fs) < 1e-12);
}

#[test]
fn design_rejects_bad_parameters() {
    assert!(matches!(
        butter(4, Band::LowPass(130.0), 256.0),
        Err(SignalError::InvalidCutoff { .. })
    ));
    assert!(butter(0, Band::LowPass(10.0), 256.0).is_err());
    assert!(butter(2, Band::BandPass(5.0, 1.0), 256.0).is_err());
    let lp = butter(4, Band::LowPass(10.0), 256.0).unwrap();
    assert!(matches!(
        lp.filtfilt(&[1.0; 10]),
        Err(SignalError::TooShort { .. })
    ));
}

#[test]
fn filtfilt_is_zero_phase_and_squares_gain() {
    let fs = 256.0;
    let lp = butter(4, Band::LowPass(10.0), fs).unwrap();
    let f0 = 10.0;
    let n = 4096;
    let x: Vec<f64> = (0..n)
        .map(|i| (2.0 * PI * f0 * i as f64 / fs).sin())
        .collect();
    let y = lp.filtfilt(&x).unwrap();
    // In the middle the output is x * |H|^2 = x / 2 at the cutoff, in phase.
    for i in 1500..2500 {
        assert!((y[i] - 0.5 * x[i]).abs() < 1e-6, "{i}");
    }
}

#[test]
fn rk4_of_cos_has_fourth_order_error() {
    // ∫0^t cos(2πf s) ds = sin(2πf t) / (2πf) over 2 s.
    let f = 1.5;
    let w = 2.0 * PI * f;
    let err = |n: usize| {
        let dt = 2.0 / n as f64;
        let a: Vec<f64> = (0..=n).map(|i| (w * i as f64 * dt).cos()).collect();
        let y = integrate_rk4(&a, dt, 0.0).unwrap();
        y.iter()
            .enumerate()
            .map(|(i, v)| (v - (w * i as f64 * dt).sin() / w).abs())
            .fold(0.0, f64::max)
    };
    let (e1, e2, e3) = (err(128), err(256), err(512));
    // Observed order log2(e(h) / e(h/2)): 4 for a 4th-order scheme (2 for trapezoid, 3 for cubic).
    let (p1, p2) = ((e1 / e2).log2(), (e2 / e3).log2());
    assert!(
        (3.7..4.4).contains(&p1) && (3.7..4.4).contains(&p2),
        "orders {p1} {p2} errors {e1:e} {e2:e} {e3:e}"
    );
    // Simpson + cubic midpoints integrates cubics exactly.
    let dt = 0.1;
    let f: Vec<f64> = (0..20).map(|i| (i as f64 * dt).powi(3)).collect();
    let y = integrate_rk4(&f, dt, 1.0).unwrap();
    for (i, v) in y.iter().enumerate() {
        assert!((v - 1.0 - (i as f64 * dt).powi(4) / 4.0).abs() < 1e-12);
    }
}

#[test]
fn taper_pad_baseline_detrend() {
    let mut x = vec![1.0; 11];
    cosine_taper(&mut x, 4);
    assert_eq!(x[0], 0.0);
    assert!((x[2] - 0.5).abs() < 1e-15 && (x[8] - 0.5).abs() < 1e-15);
    assert_eq!(x[5], 1.0);
    assert_eq!(zero_pad(&[1.0, 2.0], 2, 1), vec![0.0, 0.0, 1.0, 2.0, 0.0]);
    let mut y = vec![2.0, 4.0, 9.0, 9.0];
    assert_eq!(subtract_initial_mean(&mut y, 2), 3.0);
    assert_eq!(y, vec![-1.0, 1.0, 6.0, 6.0]);
    let mut q: Vec<f64> = (0..50)
        .map(|i| 3.0 - 0.2 * i as f64 + 0.01 * (i * i) as f64)
        .collect();
    detrend_polynomial(&mut q, 2).unwrap();
    assert!(peak_abs(&q) < 1e-12);
    let mut l: Vec<f64> = (0..50)
        .map(|i| 1.0 + 0.5 * i as f64 + (i as f64).sin())
        .collect();
    detrend_polynomial(&mut l, 1).unwrap();
    // The residual is the sine less its own linear fit: small mean and slope.
    assert!(l.iter().sum::<f64>().abs() < 1e-9);
}

#[test]
fn resampling_256hz_to_video_rate() {
    let fs_in = 256.0;
    let fs_out = 59.94;
    let f = 1.3;
    let x: Vec<f64> = (0..2560)
        .map(|i| (2.0 * PI * f * i as f64 / fs_in).sin())
        .collect();
    let n_out = 500;
    let c = resample_cubic(&x, 1.0 / fs_in, 0.0, 1.0 / fs_out, 0.5, n_out);
    let s = resample_sinc(
        &x,
        1.0 / fs_in,
        0.0,
        1.0 / fs_out,
        0.5,
        n_out,
        0.45 * fs_out,
        16,
    );
    for k in 0..n_out {
        let t = 0.5 + k as f64 / fs_out;
        let want = (2.0 * PI * f * t).sin();
        assert!((c[k] - want).abs() < 2e-5, "cubic {k}");
        assert!((s[k] - want).abs() < 2e-4, "sinc {k}");
    }
    // A 40 Hz tone cannot pass to 59.94 fps: the band-limited resampler removes it, the cubic aliases it.
    let hf: Vec<f64> = (0..2560)
        .map(|i| (2.0 * PI * 40.0 * i as f64 / fs_in).sin())
        .collect();
    let s = resample_sinc(
        &hf,
        1.0 / fs_in,
        0.0,
        1.0 / fs_out,
        1.0,
        400,
        0.45 * fs_out,
        16,
    );
    let c = resample_cubic(&hf, 1.0 / fs_in, 0.0, 1.0 / fs_out, 1.0, 400);
    assert!(peak_abs(&s) < 3e-3, "sinc leak {}", peak_abs(&s));
    assert!(peak_abs(&c) > 0.5);
}

#[test]
fn cross_correlation_recovers_a_fractional_offset() {
    let dt = 1.0 / 59.94;
    let lag = 0.0734; // 4.4 samples
    let sig = |t: f64| (-(t - 5.0).powi(2) / 2.0).exp() * (2.0 * PI * 0.8 * t).sin();
    let x: Vec<f64> = (0..600).map(|i| sig(i as f64 * dt)).collect();
    let y: Vec<f64> = (0..600).map(|i| sig(i as f64 * dt - lag)).collect();
    let est = estimate_offset(&x, &y, dt, 30).unwrap();
    assert_eq!(est.lag_samples, 4);
    assert!((est.lag_s - lag).abs() < 0.05 * dt, "{est:?}");
    let back = estimate_offset(&y, &x, dt, 30).unwrap();
    assert!((back.lag_s + lag).abs() < 0.05 * dt);
    assert!(estimate_offset(&[1.0; 50], &x, dt, 10).is_err());
}

/// Gabor displacement d(t) = A g(t) sin(ω t), g = exp(−u²), u = (t − tc)/σ, and its exact second
/// derivative a = A (g'' sin + 2 g' ω cos − g ω² sin), g' = −2u/σ g, g'' = (4u² − 2)/σ² g.
fn gabor(t: f64) -> (f64, f64) {
    let (amp, tc, sigma, w) = (0.1, 20.0, 3.0, 2.0 * PI * 1.2);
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

#[test]
fn ground_truth_pipeline_recovers_an_analytic_double_integral() {
    let dt = 1.0 / 256.0;
    let n = 40 * 256;
    let (d, a): (Vec<f64>, Vec<f64>) = (0..n).map(|i| gabor(i as f64 * dt)).unzip();
    let peak = peak_abs(&d);
    let zero = acceleration_to_displacement(&a, dt, &GroundTruthOptions::default()).unwrap();
    let rms =
        |y: &[f64]| (y.iter().zip(&d).map(|(p, q)| (p - q).powi(2)).sum::<f64>() / n as f64).sqrt();
    let e_zero = rms(&zero);
    assert!(
        e_zero < 0.005 * peak,
        "zero-phase RMS error {e_zero:e} of peak {peak}"
    );
    assert!((peak_abs(&zero) - peak).abs() < 0.01 * peak);
    let causal = acceleration_to_displacement(
        &a,
        dt,
        &GroundTruthOptions {
            phase: FilterPhase::Causal,
            ..Default::default()
        },
    )
    .unwrap();
    // Three causal band-passes shift the 1.2 Hz content: a visibly larger error.
    let e_causal = rms(&causal);
    eprintln!(
        "§5.1.1 on a Gabor burst: RMS error zero-phase {e_zero:e} m, causal {e_causal:e} m, peak {peak} m"
    );
    assert!(
        e_causal > 3.0 * e_zero,
        "causal {e_causal:e} vs zero-phase {e_zero:e}"
    );
    // The causal 0.1 Hz high-pass edges advance the 1.2 Hz carrier (phase lead): a measurable shift.
    let est = estimate_offset(&d, &causal, dt, 256).unwrap();
    assert!(est.lag_s.abs() > 0.02, "causal output shifted: {est:?}");
    eprintln!("causal offset by cross-correlation: {:.4} s", est.lag_s);
}

#[test]
fn cubic_resampling_is_exact_for_quadratics_and_holds_ends() {
    let dt = 0.1;
    let q = |t: f64| 0.3 - 1.2 * t + 0.7 * t * t;
    let x: Vec<f64> = (0..30).map(|i| q(i as f64 * dt)).collect();
    // Interior intervals (central-difference tangents are exact for quadratics).
    for k in 0..200 {
        let t = 0.1 + k as f64 * 0.0131;
        if t > 2.7 {
            break;
        }
        assert!((sample_cubic(&x, dt, 0.0, t) - q(t)).abs() < 1e-12, "{t}");
    }
    assert_eq!(sample_cubic(&x, dt, 0.0, -1.0), x[0]);
    assert_eq!(sample_cubic(&x, dt, 0.0, 99.0), x[29]);
    // The band-limited kernel passes constants exactly.
    assert!((sample_sinc(&[2.5; 64], dt, 0.0, 3.21, 2.0, 16) - 2.5).abs() < 1e-12);
}

#[test]
fn ground_truth_pipeline_removes_a_sensor_offset() {
    // A constant accelerometer bias of 0.05 m/s² (about 5 mg) would integrate to 40 m over 40 s;
    // the pre-event baseline (the burst is negligible in the first 100 samples) removes it.
    let dt = 1.0 / 256.0;
    let n = 40 * 256;
    let (d, a): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|i| {
            let (d, a) = gabor(i as f64 * dt);
            (d, a + 0.05)
        })
        .unzip();
    let y = acceleration_to_displacement(&a, dt, &GroundTruthOptions::default()).unwrap();
    let worst = y
        .iter()
        .zip(&d)
        .fold(0.0_f64, |m, (p, q)| m.max((p - q).abs()));
    assert!(worst < 1e-6 * peak_abs(&d), "worst {worst:e}");
    // A bias that steps mid-record is beyond a pre-event baseline: the band-pass only partly
    // removes it, and the error shows (the check above can fail).
    let mut stepped = a.clone();
    for v in stepped.iter_mut().skip(n / 2) {
        *v += 0.02;
    }
    let y = acceleration_to_displacement(&stepped, dt, &GroundTruthOptions::default()).unwrap();
    let worst = y
        .iter()
        .zip(&d)
        .fold(0.0_f64, |m, (p, q)| m.max((p - q).abs()));
    assert!(
        worst > 0.01 * peak_abs(&d),
        "a bias step must show: {worst:e}"
    );
}
