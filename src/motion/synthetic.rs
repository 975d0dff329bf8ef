//! Synthetic ground motion by the stochastic point-source method of Boore (2003), "Simulation of
//! ground motion using the stochastic method", Pure Appl. Geophys. 160, 635-676.
//!
//! The target Fourier amplitude spectrum of acceleration (cm/s, converted to m/s) is
//!
//! `A(f) = C M0 (2πf)² / (1 + (f/fc)²) · G(R) · exp(−π f R / (Q(f) β)) · Amp(f) · exp(−π κ0 f)`
//!
//! with `C = Rθφ V F / (4π ρ β³ R0) · 1e−20` (M0 in dyne-cm, ρ in g/cm³, β in km/s, R0 = 1 km),
//! `M0 = 10^(1.5 (M + 10.7))`, the Brune corner `fc = 4.906e6 β (Δσ / M0)^(1/3)`, geometric spreading
//! `1/R` to 40 km and `R^−0.5` beyond, `Q = 180 f^0.45`, the generic-rock amplification of Boore and
//! Joyner (1997) (log-log interpolation of their table) and `κ0 = 0.04 s`.
//!
//! A time series: Gaussian white noise (from [`crate::random`], keyed by the seed and component)
//! over the window duration `tη = 2 Td`, `Td = 1/fc + 0.05 R`, multiplied by the Saragoni-Hart window
//! `w(t) = a (t/tη)^b exp(−c t/tη)`, `b = −ε ln η / (1 + ε (ln ε − 1))`, `c = b/ε`, `a = (e/ε)^b`
//! (ε = 0.2, η = 0.05), zero-padded, Fourier transformed, normalised to unit mean-square amplitude,
//! multiplied by `A(f)` and transformed back.
//!
//! Components: two horizontals with independent noise and the horizontal spectrum; a vertical with
//! independent noise and the horizontal spectrum times a constant V/H ratio (default 2/3, the
//! classical engineering rule; the real ratio rises above 1 at high frequency near the source, which
//! this generator does not model).

use super::records::Component;
use crate::random;
use rustfft::{FftPlanner, num_complex::Complex};
use std::f64::consts::PI;

/// Boore and Joyner (1997) generic-rock amplification (V̄s30 = 620 m/s): (frequency Hz, factor).
pub const GENERIC_ROCK_AMPLIFICATION: [(f64, f64); 12] = [
    (0.01, 1.00),
    (0.09, 1.10),
    (0.16, 1.18),
    (0.51, 1.42),
    (0.84, 1.58),
    (1.25, 1.74),
    (2.26, 2.06),
    (3.17, 2.25),
    (6.05, 2.58),
    (16.6, 3.13),
    (61.2, 4.00),
    (100.0, 4.40),
];

/// Parameters of the stochastic simulation; defaults are the western-US values of the ground-motion
/// README for an M 6.7 event at 12.8 km.
#[derive(Clone, Debug, PartialEq)]
pub struct StochasticOptions {
    /// Moment magnitude.
    pub magnitude: f64,
    /// Hypocentral distance, km.
    pub distance_km: f64,
    /// Brune stress parameter Δσ, bar (README: 50-100; default 100, see the test of the median PGA).
    pub stress_drop_bar: f64,
    /// Shear-wave velocity at the source, km/s (3.5).
    pub beta_km_s: f64,
    /// Density at the source, g/cm³ (2.8).
    pub rho_g_cm3: f64,
    /// Average radiation pattern Rθφ (0.55).
    pub radiation: f64,
    /// Partition onto a horizontal component V (1/√2).
    pub partition: f64,
    /// Free-surface factor F (2).
    pub free_surface: f64,
    /// Q0 of `Q = Q0 f^η` (180).
    pub q0: f64,
    /// Exponent η of Q (0.45).
    pub q_exponent: f64,
    /// Distance where spreading changes from 1/R to R^−0.5, km (40).
    pub spreading_crossover_km: f64,
    /// Site diminution κ0, s (0.04).
    pub kappa0_s: f64,
    /// Apply the Boore-Joyner (1997) generic-rock amplification (true).
    pub generic_rock: bool,
    /// Saragoni-Hart ε (0.2).
    pub window_epsilon: f64,
    /// Saragoni-Hart η (0.05).
    pub window_eta: f64,
    /// Window length tη as a multiple of the ground-motion duration Td (2, as Boore 2003).
    pub window_duration_factor: f64,
    /// Sampling interval, s (0.005).
    pub dt_s: f64,
    /// Vertical-to-horizontal Fourier amplitude ratio (2/3).
    pub vertical_to_horizontal: f64,
    /// Seed; each component draws from stream `"ground-motion/stochastic"` with its index.
    pub seed: u64,
}

impl Default for StochasticOptions {
    fn default() -> Self {
        StochasticOptions {
            magnitude: 6.7,
            distance_km: 12.8,
            stress_drop_bar: 100.0,
            beta_km_s: 3.5,
            rho_g_cm3: 2.8,
            radiation: 0.55,
            partition: std::f64::consts::FRAC_1_SQRT_2,
            free_surface: 2.0,
            q0: 180.0,
            q_exponent: 0.45,
            spreading_crossover_km: 40.0,
            kappa0_s: 0.04,
            generic_rock: true,
            window_epsilon: 0.2,
            window_eta: 0.05,
            window_duration_factor: 2.0,
            dt_s: 0.005,
            vertical_to_horizontal: 2.0 / 3.0,
            seed: 0,
        }
    }
}

/// A simulated three-component motion.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticMotion {
    /// Components `H1`, `H2`, `V`, m/s², all of the same length and step.
    pub components: Vec<Component>,
    /// Seismic moment, dyne-cm.
    pub moment_dyne_cm: f64,
    /// Brune corner frequency, Hz.
    pub corner_frequency_hz: f64,
    /// Ground-motion duration Td = 1/fc + 0.05 R, s.
    pub duration_s: f64,
    /// Window length tη, s.
    pub window_s: f64,
}

impl StochasticOptions {
    /// Seismic moment M0, dyne-cm.
    pub fn moment_dyne_cm(&self) -> f64 {
        10f64.powf(1.5 * (self.magnitude + 10.7))
    }

    /// Brune corner frequency fc, Hz.
    pub fn corner_frequency_hz(&self) -> f64 {
        4.906e6 * self.beta_km_s * (self.stress_drop_bar / self.moment_dyne_cm()).cbrt()
    }

    /// Ground-motion duration Td, s.
    pub fn duration_s(&self) -> f64 {
        1.0 / self.corner_frequency_hz() + 0.05 * self.distance_km
    }

    /// Geometric spreading G(R).
    pub fn spreading(&self) -> f64 {
        let (r, rx) = (self.distance_km, self.spreading_crossover_km);
        if r <= rx {
            1.0 / r
        } else {
            (1.0 / rx) * (rx / r).sqrt()
        }
    }

    /// Target horizontal Fourier amplitude of acceleration at `f_hz`, m/s (m/s² per Hz).
    pub fn fourier_amplitude(&self, f_hz: f64) -> f64 {
        if f_hz <= 0.0 {
            return 0.0;
        }
        let c = self.radiation * self.partition * self.free_surface
            / (4.0 * PI * self.rho_g_cm3 * self.beta_km_s.powi(3))
            * 1e-20;
        let w = 2.0 * PI * f_hz;
        let source =
            c * self.moment_dyne_cm() * w * w / (1.0 + (f_hz / self.corner_frequency_hz()).powi(2));
        let q = self.q0 * f_hz.powf(self.q_exponent);
        let path = self.spreading() * (-PI * f_hz * self.distance_km / (q * self.beta_km_s)).exp();
        let amp = if self.generic_rock {
            generic_rock_amplification(f_hz)
        } else {
            1.0
        };
        let site = amp * (-PI * self.kappa0_s * f_hz).exp();
        source * path * site * 0.01 // cm/s -> m/s
    }

    /// The Saragoni-Hart window at `t_s` for window length `t_eta_s` (peak 1 at ε tη, η at tη).
    pub fn window(&self, t_s: f64, t_eta_s: f64) -> f64 {
        if t_s <= 0.0 {
            return 0.0;
        }
        let (e, n) = (self.window_epsilon, self.window_eta);
        let b = -e * n.ln() / (1.0 + e * (e.ln() - 1.0));
        let c = b / e;
        let a = (std::f64::consts::E / e).powf(b);
        let x = t_s / t_eta_s;
        a * x.powf(b) * (-c * x).exp()
    }
}

/// Boore-Joyner (1997) generic-rock amplification at `f_hz` (log-log interpolation, constant
/// beyond the table).
pub fn generic_rock_amplification(f_hz: f64) -> f64 {
    let t = &GENERIC_ROCK_AMPLIFICATION;
    if f_hz <= t[0].0 {
        return t[0].1;
    }
    for w in t.windows(2) {
        let ((f0, a0), (f1, a1)) = (w[0], w[1]);
        if f_hz <= f1 {
            let s = (f_hz.ln() - f0.ln()) / (f1.ln() - f0.ln());
            return (a0.ln() + s * (a1.ln() - a0.ln())).exp();
        }
    }
    t[t.len() - 1].1
}

/// Simulates three components (H1, H2, V); same options, same bytes.
pub fn simulate(options: &StochasticOptions) -> SyntheticMotion {
    let dt = options.dt_s;
    let td = options.duration_s();
    let t_eta = options.window_duration_factor * td;
    let fc = options.corner_frequency_hz();
    // Zero padding on both sides absorbs the acausal spread of the zero-phase spectral shaping.
    let pad = (10.0_f64.max(2.0 / fc) / dt).round() as usize;
    let n_win = (t_eta / dt).round() as usize + 1;
    let n_total = pad + n_win + pad;
    let m = n_total.next_power_of_two();
    let mut planner = FftPlanner::new();
    let fwd = planner.plan_fft_forward(m);
    let inv = planner.plan_fft_inverse(m);
    let names = ["H1", "H2", "V"];
    let mut components = Vec::with_capacity(3);
    for (k, name) in names.iter().enumerate() {
        let key = random::key(options.seed, "ground-motion/stochastic", &[k as u64]);
        let mut buf = vec![Complex::new(0.0, 0.0); m];
        for i in 0..n_win {
            let t = i as f64 * dt;
            buf[pad + i] = Complex::new(
                random::normal(key, i as u64) * options.window(t, t_eta),
                0.0,
            );
        }
        fwd.process(&mut buf);
        let ms = buf.iter().map(|c| c.norm_sqr()).sum::<f64>() / m as f64;
        let norm = 1.0 / ms.sqrt();
        let ratio = if k == 2 {
            options.vertical_to_horizontal
        } else {
            1.0
        };
        let df = 1.0 / (m as f64 * dt);
        for (j, c) in buf.iter_mut().enumerate() {
            let f = if j <= m / 2 { j as f64 } else { (m - j) as f64 } * df;
            *c *= norm * ratio * options.fourier_amplitude(f);
        }
        inv.process(&mut buf);
        // Continuous Fourier convention: x(t_n) = (1/(m dt)) Σ_k X(f_k) e^{2πi k n / m}.
        let acc: Vec<f64> = buf[..n_total]
            .iter()
            .map(|c| c.re / (m as f64 * dt))
            .collect();
        components.push(Component {
            name: (*name).to_string(),
            dt_s: dt,
            acc_m_s2: acc,
            header_peak_m_s2: None,
            header_peak_resolution_m_s2: None,
            data_line: 0,
        });
    }
    SyntheticMotion {
        components,
        moment_dyne_cm: options.moment_dyne_cm(),
        corner_frequency_hz: fc,
        duration_s: td,
        window_s: t_eta,
    }
}
