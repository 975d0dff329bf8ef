//! The stochastic ground-motion generator: median PGA for M 6.7 at 12.8 km, spectral shape,
//! closed-form parameters, determinism.

use rustfft::{FftPlanner, num_complex::Complex};
use shaketrack::motion::records::G;
use shaketrack::motion::synthetic::{StochasticOptions, generic_rock_amplification, simulate};

#[test]
fn median_pga_m67_at_12_8_km() {
    let mut pgas: Vec<f64> = (0..30)
        .map(|seed| {
            let s = simulate(&StochasticOptions {
                seed,
                ..Default::default()
            });
            s.components[0].peak_m_s2() / G
        })
        .collect();
    pgas.sort_by(f64::total_cmp);
    let median = 0.5 * (pgas[14] + pgas[15]);
    eprintln!(
        "median PGA over 30 seeds: {median:.4} g (min {:.3}, max {:.3})",
        pgas[0], pgas[29]
    );
    // The README's figure is "about 0.36 g": within 15 %.
    assert!((median / 0.36 - 1.0).abs() < 0.15, "median {median}");
    // Independent random-vibration estimate (NumPy 2.4.6, /tmp/rvt.py in the report): the same
    // spectrum with a_rms = sqrt(2∫A²df / Td) and the Cartwright-Longuet-Higgins peak factor
    // sqrt(2 ln Nz) + 0.5772 / sqrt(2 ln Nz) gives 0.3284 g at 100 bar: agree within 10 %.
    assert!(
        (median / 0.3284 - 1.0).abs() < 0.10,
        "median {median} vs RVT 0.3284"
    );
}

#[test]
fn closed_form_parameters() {
    let o = StochasticOptions::default();
    // M0 = 10^(1.5 (6.7 + 10.7)) = 10^26.1 dyne-cm; fc = 4.906e6 * 3.5 * (100 / M0)^(1/3).
    assert!((o.moment_dyne_cm() / 10f64.powf(26.1) - 1.0).abs() < 1e-12);
    assert!((o.corner_frequency_hz() - 0.159_023_846_806_995_55).abs() < 1e-9);
    assert!((o.duration_s() - (1.0 / 0.159_023_846_806_995_55 + 0.64)).abs() < 1e-6);
    // Saragoni-Hart: peak 1 at ε tη, η at tη.
    let te = 10.0;
    assert!((o.window(0.2 * te, te) - 1.0).abs() < 1e-12);
    assert!((o.window(te, te) - 0.05).abs() < 1e-12);
    assert!(o.window(0.19 * te, te) < 1.0 && o.window(0.21 * te, te) < 1.0);
    // Generic rock amplification at the table's points and between them (log-log).
    assert!((generic_rock_amplification(2.26) - 2.06).abs() < 1e-12);
    let mid = (0.84f64 * 1.25).sqrt();
    assert!((generic_rock_amplification(mid) - (1.58f64 * 1.74).sqrt()).abs() < 1e-12);
    // Spreading: 1/R to 40 km, then R^-0.5.
    let far = StochasticOptions {
        distance_km: 160.0,
        ..Default::default()
    };
    assert!((far.spreading() - 1.0 / 80.0).abs() < 1e-15);
    // Low-frequency level: A(f) ~ C M0 (2πf)² G(R) for f << fc (amplification 1.0 at 0.01 Hz).
    let f = 0.01;
    let c = 0.55 * std::f64::consts::FRAC_1_SQRT_2 * 2.0
        / (4.0 * std::f64::consts::PI * 2.8 * 3.5f64.powi(3))
        * 1e-20;
    let lf = c * o.moment_dyne_cm() * (2.0 * std::f64::consts::PI * f).powi(2) / 12.8 * 0.01;
    // The corner, Q and κ0 factors at 0.01 Hz together lower it by about 1 %.
    assert!((o.fourier_amplitude(f) / lf - 1.0).abs() < 0.02);
}

#[test]
fn fourier_spectrum_follows_the_target() {
    let o = StochasticOptions::default();
    let n_seeds = 30;
    let sims: Vec<_> = (0..n_seeds)
        .map(|seed| simulate(&StochasticOptions { seed, ..o.clone() }))
        .collect();
    let n = sims[0].components[0].acc_m_s2.len();
    let dt = o.dt_s;
    let mut planner = FftPlanner::new();
    let fft = planner.plan_fft_forward(n);
    // Mean |X(f)|² per 0.75-octave band over the seeds, for H1, H2 and V, from 0.2 Hz (below the
    // corner, 0.16 Hz, the window's spectral leakage from higher frequencies lifts the ω² slope).
    let bands: Vec<(f64, f64)> = (0..10)
        .map(|i| {
            let lo = 0.2 * 2f64.powf(i as f64 * 0.75);
            (lo, lo * 2f64.powf(0.75))
        })
        .collect();
    for comp in 0..3 {
        let mut power = vec![0.0; bands.len()];
        let mut target = vec![0.0; bands.len()];
        let mut count = vec![0usize; bands.len()];
        for s in &sims {
            let mut buf: Vec<Complex<f64>> = s.components[comp]
                .acc_m_s2
                .iter()
                .map(|&a| Complex::new(a * dt, 0.0))
                .collect();
            fft.process(&mut buf);
            for (k, c) in buf.iter().enumerate().take(n / 2).skip(1) {
                let f = k as f64 / (n as f64 * dt);
                if let Some(b) = bands.iter().position(|(lo, hi)| f >= *lo && f < *hi) {
                    power[b] += c.norm_sqr();
                    let ratio = if comp == 2 {
                        o.vertical_to_horizontal
                    } else {
                        1.0
                    };
                    target[b] += (ratio * o.fourier_amplitude(f)).powi(2);
                    count[b] += 1;
                }
            }
        }
        for b in 0..bands.len() {
            let r = (power[b] / target[b]).sqrt();
            eprintln!(
                "comp {comp} band {:.2}-{:.2} Hz: simulated/target FAS {r:.3} ({} bins)",
                bands[b].0, bands[b].1, count[b]
            );
            // Neighbouring bins are correlated by the window (few independent values in the low
            // bands): 20 % below 1000 bins, 5 % above.
            let tol = if count[b] >= 1000 { 0.05 } else { 0.2 };
            assert!(
                count[b] > 20 && (r - 1.0).abs() < tol,
                "comp {comp} band {:?}: FAS ratio {r}",
                bands[b]
            );
        }
    }
}

#[test]
fn deterministic_from_the_seed() {
    let a = simulate(&StochasticOptions {
        seed: 7,
        ..Default::default()
    });
    let b = simulate(&StochasticOptions {
        seed: 7,
        ..Default::default()
    });
    let c = simulate(&StochasticOptions {
        seed: 8,
        ..Default::default()
    });
    assert_eq!(a, b);
    assert_ne!(a.components[0].acc_m_s2, c.components[0].acc_m_s2);
    assert_ne!(a.components[0].acc_m_s2, a.components[1].acc_m_s2);
}
