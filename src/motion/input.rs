//! From ground-motion records to the shake-table platen's motion.
//!
//! Processing of each table axis (X = the table's long axis, Y, Z up; DESIGN.md):
//!
//! 1. baseline correction of the record's acceleration (m/s²; [`Baseline`]), a raised-cosine taper of
//!    `taper_s` at both ends;
//! 2. band-limited resampling to the simulation step ([`crate::signal::resample_sinc`], cutoff at
//!    the record's Nyquist frequency or the simulation's, whichever is lower); components of unequal
//!    length are zero-padded to the longest, and `pad_s` seconds of zeros go before and after;
//! 3. the table's displacement: zero-phase Butterworth high-pass (`highpass_hz`, `highpass_order`)
//!    of the acceleration, RK4 integration to velocity, the same high-pass, RK4 to displacement, and
//!    a raised-cosine ramp over each padding interval that brings the displacement to exactly zero
//!    at both ends (the table starts and ends at rest, at its centre);
//! 4. **consistency**: the table's velocity and acceleration are then *defined* as the first and
//!    second derivatives of that displacement, computed spectrally
//!    ([`crate::signal::differentiate_spectral`]), so the acceleration used downstream is exactly the
//!    second derivative of the displacement the renderer sees; the high-pass and ramp change the
//!    record's acceleration only below `highpass_hz` and in the padding;
//! 5. scaling of each axis (displacement, velocity and acceleration together) so its peak
//!    acceleration equals the target peak input acceleration (Table 1's PIA), if one is given;
//! 6. **stroke limit** (`stroke_limit_m`, per axis, optional): a real table cannot play a
//!    displacement beyond its actuators' stroke, and a laboratory fits an input to it by
//!    high-passing the command harder. If the scaled stroke of an axis exceeds its limit, steps
//!    3-5 are repeated for that axis with the high-pass corner raised by factors of 2^(1/8)
//!    (about 9 %) until the stroke fits; the corner used is reported per axis
//!    ([`TableMotion::highpass_hz`]). The PIA is still met exactly; only content below the new
//!    corner is removed. An input that still exceeds the limit at [`MAX_HIGHPASS_HZ`] is an error.
//!
//! [`TableMotion::at`] evaluates the motion at any instant by quintic Hermite interpolation of
//! (displacement, velocity, acceleration) samples: C² in time, exact at the samples, and its
//! acceleration is the analytic second derivative of its displacement.

use super::records::{Component, G};
use crate::signal::{
    self, Band, SignalError, butter, cosine_taper, differentiate_spectral, integrate_rk4,
    samples_in, subtract_initial_mean,
};

/// Errors of the input processing.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// No component was mapped to any axis.
    #[error("no record component is mapped to a table axis")]
    NoComponents,
    /// A target peak was given for an axis without a component.
    #[error("axis {axis} has a target peak but no component")]
    TargetWithoutComponent {
        /// 0 = X, 1 = Y, 2 = Z.
        axis: usize,
    },
    /// An option is out of range.
    #[error("invalid option {name}: {reason}")]
    InvalidOption {
        /// The option.
        name: &'static str,
        /// Why.
        reason: String,
    },
    /// An axis exceeds its stroke limit even high-passed at [`MAX_HIGHPASS_HZ`].
    #[error(
        "axis {axis}: the input asks a stroke of {stroke_m:.3} m even high-passed at {corner_hz:.2} Hz, \
         beyond the table's limit of {limit_m:.3} m (lower the peak acceleration or raise the limit)"
    )]
    StrokeUnreachable {
        /// 0 = X, 1 = Y, 2 = Z.
        axis: usize,
        /// The limit, m.
        limit_m: f64,
        /// The stroke at the highest corner tried, m.
        stroke_m: f64,
        /// That corner, Hz.
        corner_hz: f64,
    },
    /// A component is all zeros after processing and cannot be scaled.
    #[error("axis {axis}: the processed acceleration is zero and cannot be scaled to a peak")]
    ZeroComponent {
        /// 0 = X, 1 = Y, 2 = Z.
        axis: usize,
    },
    /// A signal-processing step failed.
    #[error(transparent)]
    Signal(#[from] SignalError),
}

/// Baseline correction applied to a record's acceleration before anything else.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Baseline {
    /// None: the record is used as it is.
    None,
    /// Subtract the mean of the first `n` samples (pre-event), as the article's §5.1.1.
    InitialMean(usize),
    /// Subtract the least-squares straight line over the whole record.
    #[default]
    Linear,
}

/// Options of [`table_motion`].
#[derive(Clone, Debug, PartialEq)]
pub struct InputOptions {
    /// Simulation step, s (default 1/1024 s: four samples per 256 Hz accelerometer sample).
    pub dt_s: f64,
    /// Baseline correction of the record (default linear detrend).
    pub baseline: Baseline,
    /// Raised-cosine taper at both ends of the record, s (default 1).
    pub taper_s: f64,
    /// Zeros before and after the record, s, in which the table settles (default 10).
    pub pad_s: f64,
    /// High-pass corner that returns the table to rest, Hz (default 0.1, the article's band edge).
    pub highpass_hz: f64,
    /// High-pass Butterworth order (default 4; applied forward and backward).
    pub highpass_order: usize,
    /// Target peak input acceleration per axis X, Y, Z in g (Table 1's PIA); `None` keeps the
    /// record's amplitude.
    pub target_peak_g: [Option<f64>; 3],
    /// The table's stroke per axis X, Y, Z, m (`None`: unlimited). An axis whose scaled
    /// displacement would exceed it is high-passed harder until it fits (module docs, step 6).
    pub stroke_limit_m: [Option<f64>; 3],
}

/// The highest high-pass corner the stroke limit may raise an axis to, Hz. Above it the input
/// would lose the band the building responds in (its first modes are near 1-2 Hz), so an input
/// that still does not fit is refused rather than distorted.
pub const MAX_HIGHPASS_HZ: f64 = 1.0;

/// The factor by which the stroke limit raises the high-pass corner per step (2^(1/8)).
const HIGHPASS_STEP: f64 = 1.090_507_732_665_257_7;

impl Default for InputOptions {
    fn default() -> Self {
        InputOptions {
            dt_s: 1.0 / 1024.0,
            baseline: Baseline::Linear,
            taper_s: 1.0,
            pad_s: 10.0,
            highpass_hz: 0.1,
            highpass_order: 4,
            target_peak_g: [None; 3],
            stroke_limit_m: [None; 3],
        }
    }
}

/// The platen's motion on a uniform time base; time 0 is the first sample, the record starts at
/// `record_start_s`. Axis index 0 = X, 1 = Y, 2 = Z. Axes without a component are all zero.
#[derive(Clone, Debug, PartialEq)]
pub struct TableMotion {
    /// Sampling interval, s.
    pub dt_s: f64,
    /// Time of the record's first sample (the leading padding), s.
    pub record_start_s: f64,
    /// Acceleration per axis, m/s² (the second derivative of `disp`).
    pub acc: [Vec<f64>; 3],
    /// Velocity per axis, m/s (the first derivative of `disp`).
    pub vel: [Vec<f64>; 3],
    /// Displacement per axis, m (zero at both ends).
    pub disp: [Vec<f64>; 3],
    /// Peak absolute displacement (stroke) per axis, m. The real LHPOST6 allows ±0.89 m horizontally.
    pub peak_stroke_m: [f64; 3],
    /// Peak absolute acceleration per axis, m/s² (the PIA when a target was given).
    pub peak_acc_m_s2: [f64; 3],
    /// Factor applied to each axis's record acceleration (1 without a target).
    pub scale: [f64; 3],
    /// The high-pass corner each axis was processed with, Hz: `InputOptions::highpass_hz`, or
    /// higher where the stroke limit raised it (0 for an axis without a component).
    pub highpass_hz: [f64; 3],
}

/// Displacement, velocity and acceleration of the platen at one instant, per axis X, Y, Z.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TableState {
    /// Displacement, m.
    pub disp: [f64; 3],
    /// Velocity, m/s.
    pub vel: [f64; 3],
    /// Acceleration, m/s².
    pub acc: [f64; 3],
}

/// Quintic Hermite polynomial through (p, v, a) at both ends of a step of length `h`: returns its
/// value, first and second time derivatives at fraction `s` ∈ [0, 1].
pub fn quintic_hermite(p: [f64; 2], v: [f64; 2], a: [f64; 2], h: f64, s: f64) -> (f64, f64, f64) {
    let dp = p[1] - p[0];
    let (hv0, hv1, ha0, ha1) = (h * v[0], h * v[1], h * h * a[0], h * h * a[1]);
    let c = [
        p[0],
        hv0,
        0.5 * ha0,
        10.0 * dp - 6.0 * hv0 - 4.0 * hv1 - 1.5 * ha0 + 0.5 * ha1,
        -15.0 * dp + 8.0 * hv0 + 7.0 * hv1 + 1.5 * ha0 - ha1,
        6.0 * dp - 3.0 * hv0 - 3.0 * hv1 - 0.5 * ha0 + 0.5 * ha1,
    ];
    let val = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
    let d1 = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
    let d2 = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
    (val, d1 / h, d2 / (h * h))
}

impl TableMotion {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.disp[0].len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Duration `(len − 1) dt`, s.
    pub fn duration_s(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.dt_s
    }

    /// The platen's state at time `t_s` (quintic Hermite between samples; at rest outside).
    pub fn at(&self, t_s: f64) -> TableState {
        let n = self.len();
        let mut st = TableState::default();
        if n < 2 {
            return st;
        }
        let u = t_s / self.dt_s;
        if !(0.0..=(n - 1) as f64).contains(&u) {
            return st;
        }
        let i = (u.floor() as usize).min(n - 2);
        let s = u - i as f64;
        for k in 0..3 {
            let (p, v, a) = quintic_hermite(
                [self.disp[k][i], self.disp[k][i + 1]],
                [self.vel[k][i], self.vel[k][i + 1]],
                [self.acc[k][i], self.acc[k][i + 1]],
                self.dt_s,
                s,
            );
            st.disp[k] = p;
            st.vel[k] = v;
            st.acc[k] = a;
        }
        st
    }
}

fn baseline(x: &mut [f64], b: Baseline) -> Result<(), SignalError> {
    match b {
        Baseline::None => {}
        Baseline::InitialMean(n) => {
            subtract_initial_mean(x, n);
        }
        Baseline::Linear => {
            signal::detrend_polynomial(x, 1)?;
        }
    }
    Ok(())
}

/// Builds the platen's motion from record components mapped to table axes X, Y, Z (`None`: no
/// motion on that axis). See the module documentation for the processing.
pub fn table_motion(
    components: [Option<&Component>; 3],
    options: &InputOptions,
) -> Result<TableMotion, InputError> {
    let dt = options.dt_s;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(InputError::InvalidOption {
            name: "dt_s",
            reason: format!("{dt}"),
        });
    }
    if components.iter().all(|c| c.is_none()) {
        return Err(InputError::NoComponents);
    }
    for (axis, (c, t)) in components.iter().zip(options.target_peak_g).enumerate() {
        if c.is_none() && t.is_some() {
            return Err(InputError::TargetWithoutComponent { axis });
        }
    }
    // Resample each component to the simulation step.
    let mut resampled: [Vec<f64>; 3] = Default::default();
    for (k, c) in components.iter().enumerate() {
        let Some(c) = c else { continue };
        let mut a = c.acc_m_s2.clone();
        baseline(&mut a, options.baseline)?;
        cosine_taper(&mut a, samples_in(options.taper_s, c.dt_s));
        let n_out = (c.duration_s() / dt).floor() as usize + 1;
        let cutoff = 0.5 / c.dt_s.max(dt);
        resampled[k] = signal::resample_sinc(&a, c.dt_s, 0.0, dt, 0.0, n_out, cutoff, 16);
    }
    let longest = resampled.iter().map(Vec::len).max().unwrap_or(0);
    let pad = samples_in(options.pad_s, dt);
    let n = longest + 2 * pad;
    for (k, limit) in options.stroke_limit_m.iter().enumerate() {
        if let Some(l) = limit
            && !(l.is_finite() && *l > 0.0)
        {
            return Err(InputError::InvalidOption {
                name: "stroke_limit_m",
                reason: format!("axis {k}: {l} (must be positive)"),
            });
        }
    }
    let mut out = TableMotion {
        dt_s: dt,
        record_start_s: pad as f64 * dt,
        acc: Default::default(),
        vel: Default::default(),
        disp: Default::default(),
        peak_stroke_m: [0.0; 3],
        peak_acc_m_s2: [0.0; 3],
        scale: [0.0; 3],
        highpass_hz: [0.0; 3],
    };
    for k in 0..3 {
        if components[k].is_none() {
            out.acc[k] = vec![0.0; n];
            out.vel[k] = vec![0.0; n];
            out.disp[k] = vec![0.0; n];
            continue;
        }
        let a = signal::zero_pad(&resampled[k], pad, n - pad - resampled[k].len());
        let mut corner = options.highpass_hz;
        let axis = loop {
            let axis = process_axis(&a, dt, pad, corner, options, k)?;
            match options.stroke_limit_m[k] {
                Some(limit) if axis.stroke > limit => {
                    let next = corner * HIGHPASS_STEP;
                    if next > MAX_HIGHPASS_HZ {
                        return Err(InputError::StrokeUnreachable {
                            axis: k,
                            limit_m: limit,
                            stroke_m: axis.stroke,
                            corner_hz: corner,
                        });
                    }
                    corner = next;
                }
                _ => break axis,
            }
        };
        out.scale[k] = axis.scale;
        out.peak_stroke_m[k] = axis.stroke;
        out.peak_acc_m_s2[k] = signal::peak_abs(&axis.acc);
        out.disp[k] = axis.disp;
        out.vel[k] = axis.vel;
        out.acc[k] = axis.acc;
        out.highpass_hz[k] = corner;
    }
    Ok(out)
}

/// One axis after steps 3-5 of the module docs at one high-pass corner.
struct Axis {
    disp: Vec<f64>,
    vel: Vec<f64>,
    acc: Vec<f64>,
    scale: f64,
    stroke: f64,
}

/// Steps 3-5 for axis `k`: `a` is its resampled acceleration with `pad` zeros at both ends.
fn process_axis(
    a: &[f64],
    dt: f64,
    pad: usize,
    corner_hz: f64,
    options: &InputOptions,
    k: usize,
) -> Result<Axis, InputError> {
    let n = a.len();
    let hp = butter(options.highpass_order, Band::HighPass(corner_hz), 1.0 / dt)?;
    let a = hp.filtfilt(a)?;
    let v = integrate_rk4(&a, dt, 0.0)?;
    let v = hp.filtfilt(&v)?;
    let mut d = integrate_rk4(&v, dt, 0.0)?;
    // Ramp to rest over each padding interval.
    for i in 0..pad {
        let w = 0.5 * (1.0 - (std::f64::consts::PI * i as f64 / pad as f64).cos());
        d[i] *= w;
        d[n - 1 - i] *= w;
    }
    if pad == 0 {
        d[0] = 0.0;
        d[n - 1] = 0.0;
    }
    let vel = differentiate_spectral(&d, dt, 1);
    let acc = differentiate_spectral(&d, dt, 2);
    let peak = signal::peak_abs(&acc);
    let scale = match options.target_peak_g[k] {
        Some(t) => {
            if peak == 0.0 {
                return Err(InputError::ZeroComponent { axis: k });
            }
            t * G / peak
        }
        None => 1.0,
    };
    let disp: Vec<f64> = d.iter().map(|x| x * scale).collect();
    let stroke = signal::peak_abs(&disp);
    Ok(Axis {
        disp,
        vel: vel.iter().map(|x| x * scale).collect(),
        acc: acc.iter().map(|x| x * scale).collect(),
        scale,
        stroke,
    })
}
