//! The article's §5.1.1 ground-truth pipeline: accelerometer record to displacement.

use super::{
    Band, SignalError, Sos, butter, cosine_taper, integrate_rk4, samples_in, subtract_initial_mean,
    zero_pad,
};

/// Whether the band-pass runs forward only or forward and backward.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FilterPhase {
    /// Forward-backward ([`Sos::filtfilt`]): no phase shift, magnitude `|H|²` (so the band edges
    /// are at −6 dB). The default: the article compares displacements sample by sample, and a
    /// causal band-pass would delay the low-frequency displacement content.
    #[default]
    ZeroPhase,
    /// Forward only ([`Sos::filter`]): magnitude `|H|`, frequency-dependent delay.
    Causal,
}

/// Options of [`acceleration_to_displacement`]; defaults are the article's §5.1.1 values.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundTruthOptions {
    /// Samples averaged for the pre-event baseline (article: 100).
    pub baseline_samples: usize,
    /// Raised-cosine taper at both ends, seconds (article: 1).
    pub taper_s: f64,
    /// Zeros added at both ends, seconds (article: 20).
    pub pad_s: f64,
    /// Butterworth order per edge (article: 4).
    pub order: usize,
    /// Band-pass low edge, Hz (article: 0.1).
    pub low_hz: f64,
    /// Band-pass high edge, Hz (article: 50). Must be below the Nyquist frequency.
    pub high_hz: f64,
    /// Zero-phase or causal filtering (the article does not say; default zero-phase).
    pub phase: FilterPhase,
}

impl Default for GroundTruthOptions {
    fn default() -> Self {
        GroundTruthOptions {
            baseline_samples: 100,
            taper_s: 1.0,
            pad_s: 20.0,
            order: 4,
            low_hz: 0.1,
            high_hz: 50.0,
            phase: FilterPhase::ZeroPhase,
        }
    }
}

fn apply(sos: &Sos, x: &[f64], phase: FilterPhase) -> Result<Vec<f64>, SignalError> {
    match phase {
        FilterPhase::ZeroPhase => sos.filtfilt(x),
        FilterPhase::Causal => Ok(sos.filter(x)),
    }
}

/// Displacement (same units × s²) from an acceleration series sampled at `dt_s`, following §5.1.1:
///
/// 1. subtract the mean of the first `baseline_samples`; taper `taper_s` at both ends; pad `pad_s`
///    of zeros at both ends; band-pass; integrate by RK4 ([`integrate_rk4`]) to velocity;
/// 2. on the padded velocity: baseline correction (first `baseline_samples` of the padded series),
///    band-pass, RK4 to displacement;
/// 3. baseline correction, band-pass, and truncation of the padding.
///
/// The taper and padding are applied once (the article repeats "baseline correction, filtering and
/// integration"); the padded length is kept through all stages so the filters never see an edge
/// inside the record. The output has the input's length and time base.
pub fn acceleration_to_displacement(
    acc: &[f64],
    dt_s: f64,
    options: &GroundTruthOptions,
) -> Result<Vec<f64>, SignalError> {
    let fs = 1.0 / dt_s;
    let sos = butter(
        options.order,
        Band::BandPass(options.low_hz, options.high_hz),
        fs,
    )?;
    let n = acc.len();
    let nb = options.baseline_samples;
    let mut a = acc.to_vec();
    subtract_initial_mean(&mut a, nb);
    cosine_taper(&mut a, samples_in(options.taper_s, dt_s));
    let pad = samples_in(options.pad_s, dt_s);
    let a = zero_pad(&a, pad, pad);
    let a = apply(&sos, &a, options.phase)?;
    let mut v = integrate_rk4(&a, dt_s, 0.0)?;
    subtract_initial_mean(&mut v, nb);
    let v = apply(&sos, &v, options.phase)?;
    let mut d = integrate_rk4(&v, dt_s, 0.0)?;
    subtract_initial_mean(&mut d, nb);
    let d = apply(&sos, &d, options.phase)?;
    Ok(d[pad..pad + n].to_vec())
}
