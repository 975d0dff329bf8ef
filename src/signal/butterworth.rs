//! Butterworth filter design as second-order sections and (zero-phase) filtering.
//!
//! The design follows the classical route that SciPy's `butter(N, Wn, btype, fs=fs, output='sos')`
//! takes, so the coefficients agree with it to rounding: the analog prototype poles
//! `-exp(iπ m / 2N)`, `m = -N+1, -N+3, …, N-1`, a frequency transform (low-pass, high-pass or
//! band-pass) at the pre-warped edge frequencies `2 fs tan(π f / fs)`, the bilinear transform, and a
//! grouping of poles and zeros into sections with the pole pair closest to the unit circle in the
//! last section, each pole paired with its nearest remaining zeros ("nearest" pairing). The overall
//! gain sits in the first section's numerator.

use super::SignalError;
use std::f64::consts::PI;

/// A complex number (private: the design needs only a handful of operations).
#[derive(Clone, Copy, Debug, PartialEq)]
struct C {
    re: f64,
    im: f64,
}

impl C {
    fn new(re: f64, im: f64) -> Self {
        C { re, im }
    }
    fn add(self, o: C) -> C {
        C::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: C) -> C {
        C::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: C) -> C {
        C::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn scale(self, s: f64) -> C {
        C::new(self.re * s, self.im * s)
    }
    fn div(self, o: C) -> C {
        let d = o.re * o.re + o.im * o.im;
        C::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    fn sqrt(self) -> C {
        let r = self.abs();
        let re = ((r + self.re) / 2.0).max(0.0).sqrt();
        let im = ((r - self.re) / 2.0).max(0.0).sqrt();
        C::new(re, if self.im < 0.0 { -im } else { im })
    }
}

/// The band of a Butterworth filter, edge frequencies in hertz.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Band {
    /// Passes below the cutoff.
    LowPass(f64),
    /// Passes above the cutoff.
    HighPass(f64),
    /// Passes between the two edges (low, high).
    BandPass(f64, f64),
}

/// A cascade of second-order sections, each `[b0, b1, b2, a0, a1, a2]` with `a0 = 1`
/// (SciPy's `sos` layout).
#[derive(Clone, Debug, PartialEq)]
pub struct Sos {
    /// The sections, applied first to last.
    pub sections: Vec<[f64; 6]>,
}

/// Designs a digital Butterworth filter of `order` (per edge: a band-pass has `2 * order` poles,
/// as in SciPy) for sampling rate `fs_hz`.
pub fn butter(order: usize, band: Band, fs_hz: f64) -> Result<Sos, SignalError> {
    if order == 0 || order > 32 {
        return Err(SignalError::InvalidParameter {
            name: "order",
            reason: format!("must be 1..=32, got {order}"),
        });
    }
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(SignalError::InvalidParameter {
            name: "fs_hz",
            reason: format!("must be positive, got {fs_hz}"),
        });
    }
    let nyq = fs_hz / 2.0;
    let check = |f: f64| {
        if f.is_finite() && f > 0.0 && f < nyq {
            Ok(())
        } else {
            Err(SignalError::InvalidCutoff {
                cutoff_hz: f,
                nyquist_hz: nyq,
            })
        }
    };
    let warp = |f: f64| 2.0 * fs_hz * (PI * f / fs_hz).tan();
    // Analog prototype: unit cutoff, no zeros, gain 1.
    let n = order as i64;
    let proto: Vec<C> = (0..n)
        .map(|i| {
            let m = (-n + 1 + 2 * i) as f64;
            let a = PI * m / (2.0 * n as f64);
            C::new(-a.cos(), -a.sin())
        })
        .collect();
    let (zeros, poles, gain): (Vec<C>, Vec<C>, f64) = match band {
        Band::LowPass(fc) => {
            check(fc)?;
            let wo = warp(fc);
            let p: Vec<C> = proto.iter().map(|p| p.scale(wo)).collect();
            (Vec::new(), p, wo.powi(order as i32))
        }
        Band::HighPass(fc) => {
            check(fc)?;
            let wo = warp(fc);
            let p: Vec<C> = proto.iter().map(|p| C::new(wo, 0.0).div(*p)).collect();
            // k * Re(prod(-z) / prod(-p)) with no prototype zeros.
            let mut prod = C::new(1.0, 0.0);
            for q in &proto {
                prod = prod.mul(q.scale(-1.0));
            }
            let k = C::new(1.0, 0.0).div(prod).re;
            (vec![C::new(0.0, 0.0); order], p, k)
        }
        Band::BandPass(lo, hi) => {
            check(lo)?;
            check(hi)?;
            if lo >= hi {
                return Err(SignalError::InvalidParameter {
                    name: "band",
                    reason: format!("low edge {lo} Hz must be below high edge {hi} Hz"),
                });
            }
            let (w1, w2) = (warp(lo), warp(hi));
            let bw = w2 - w1;
            let wo2 = w1 * w2;
            let plp: Vec<C> = proto.iter().map(|p| p.scale(bw / 2.0)).collect();
            let mut p = Vec::with_capacity(2 * order);
            for q in &plp {
                p.push(q.add(q.mul(*q).sub(C::new(wo2, 0.0)).sqrt()));
            }
            for q in &plp {
                p.push(q.sub(q.mul(*q).sub(C::new(wo2, 0.0)).sqrt()));
            }
            (vec![C::new(0.0, 0.0); order], p, bw.powi(order as i32))
        }
    };
    // Bilinear transform.
    let fs2 = C::new(2.0 * fs_hz, 0.0);
    let mut zd: Vec<C> = zeros.iter().map(|z| fs2.add(*z).div(fs2.sub(*z))).collect();
    let pd: Vec<C> = poles.iter().map(|p| fs2.add(*p).div(fs2.sub(*p))).collect();
    let mut num = C::new(1.0, 0.0);
    for z in &zeros {
        num = num.mul(fs2.sub(*z));
    }
    let mut den = C::new(1.0, 0.0);
    for p in &poles {
        den = den.mul(fs2.sub(*p));
    }
    let kd = gain * num.div(den).re;
    while zd.len() < pd.len() {
        zd.push(C::new(-1.0, 0.0));
    }
    Ok(zpk_to_sos(zd, pd, kd))
}

/// Groups real zeros and (conjugate-paired) poles into sections: the pole closest to the unit circle
/// goes last, and each pole takes its nearest remaining zeros.
fn zpk_to_sos(mut z: Vec<C>, mut p: Vec<C>, k: f64) -> Sos {
    if p.len() % 2 == 1 {
        p.push(C::new(0.0, 0.0));
        z.push(C::new(0.0, 0.0));
    }
    let n_sections = p.len() / 2;
    let mut sections = vec![[0.0; 6]; n_sections];
    let is_real = |c: &C| c.im.abs() <= 1e-12 * c.abs().max(1.0);
    // Keep only one of each conjugate pair of poles (the one with positive imaginary part).
    let mut preal: Vec<f64> = p.iter().filter(|c| is_real(c)).map(|c| c.re).collect();
    let mut pcplx: Vec<C> = p
        .iter()
        .filter(|c| !is_real(c) && c.im > 0.0)
        .copied()
        .collect();
    let mut zr: Vec<f64> = z.iter().map(|c| c.re).collect();
    for si in (0..n_sections).rev() {
        // Pole closest to the unit circle among the remaining ones.
        let best_c = pcplx
            .iter()
            .enumerate()
            .map(|(i, c)| (i, (1.0 - c.abs()).abs()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let best_r = preal
            .iter()
            .enumerate()
            .map(|(i, r)| (i, (1.0 - r.abs()).abs()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let take_complex = match (best_c, best_r) {
            (Some(c), Some(r)) => c.1 <= r.1,
            (Some(_), None) => true,
            _ => false,
        };
        let (a1, a2, anchor) = if take_complex {
            let (i, _) = best_c.expect("checked");
            let c = pcplx.remove(i);
            (-2.0 * c.re, c.re * c.re + c.im * c.im, c)
        } else {
            let (i, _) = best_r.expect("pole count is even");
            let r1 = preal.remove(i);
            // Second real pole: the next closest to the unit circle (SciPy pairs real poles so).
            let j = preal
                .iter()
                .enumerate()
                .map(|(j, r)| (j, (1.0 - r.abs()).abs()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|x| x.0);
            let r2 = j.map(|j| preal.remove(j)).unwrap_or(0.0);
            (-(r1 + r2), r1 * r2, C::new(r1, 0.0))
        };
        // Two zeros nearest to the anchor pole.
        let mut pick = || -> f64 {
            if zr.is_empty() {
                return 0.0;
            }
            let j = zr
                .iter()
                .enumerate()
                .map(|(j, zz)| (j, C::new(*zz, 0.0).sub(anchor).abs()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|x| x.0)
                .expect("non-empty");
            zr.remove(j)
        };
        let z1 = pick();
        let z2 = pick();
        sections[si] = [1.0, -(z1 + z2), z1 * z2, 1.0, a1, a2];
    }
    for v in &mut sections[0][..3] {
        *v *= k;
    }
    Sos { sections }
}

impl Sos {
    /// The complex frequency response `H(e^{iω})` at `f_hz` for sampling rate `fs_hz`, as
    /// `(re, im)`.
    pub fn response(&self, f_hz: f64, fs_hz: f64) -> (f64, f64) {
        let w = 2.0 * PI * f_hz / fs_hz;
        let e1 = C::new(w.cos(), -w.sin());
        let e2 = e1.mul(e1);
        let mut h = C::new(1.0, 0.0);
        for s in &self.sections {
            let num = C::new(s[0], 0.0).add(e1.scale(s[1])).add(e2.scale(s[2]));
            let den = C::new(s[3], 0.0).add(e1.scale(s[4])).add(e2.scale(s[5]));
            h = h.mul(num.div(den));
        }
        (h.re, h.im)
    }

    /// `|H|` at `f_hz` for sampling rate `fs_hz`.
    pub fn gain(&self, f_hz: f64, fs_hz: f64) -> f64 {
        let (re, im) = self.response(f_hz, fs_hz);
        re.hypot(im)
    }

    /// Steady-state initial conditions for a unit step (SciPy's `sosfilt_zi`): one `[z0, z1]` per
    /// section; multiply by the first input sample.
    pub fn zi(&self) -> Vec<[f64; 2]> {
        let mut scale = 1.0;
        let mut out = Vec::with_capacity(self.sections.len());
        for s in &self.sections {
            let (b0, b1, b2, a1, a2) = (s[0], s[1], s[2], s[4], s[5]);
            let h = (b0 + b1 + b2) / (1.0 + a1 + a2);
            out.push([scale * (b1 + b2 - (a1 + a2) * h), scale * (b2 - a2 * h)]);
            scale *= h;
        }
        out
    }

    /// Causal filtering (direct form II transposed per section, SciPy's `sosfilt`), starting from
    /// rest or from the given state, which is updated.
    pub fn filter_with_state(&self, x: &[f64], state: &mut [[f64; 2]]) -> Vec<f64> {
        assert_eq!(state.len(), self.sections.len(), "one state per section");
        let mut y = x.to_vec();
        for (s, z) in self.sections.iter().zip(state.iter_mut()) {
            let (b0, b1, b2, a1, a2) = (
                s[0] / s[3],
                s[1] / s[3],
                s[2] / s[3],
                s[4] / s[3],
                s[5] / s[3],
            );
            let (mut z0, mut z1) = (z[0], z[1]);
            for v in y.iter_mut() {
                let xi = *v;
                let yi = b0 * xi + z0;
                z0 = b1 * xi - a1 * yi + z1;
                z1 = b2 * xi - a2 * yi;
                *v = yi;
            }
            *z = [z0, z1];
        }
        y
    }

    /// Causal filtering from rest (SciPy's `sosfilt(sos, x)`).
    pub fn filter(&self, x: &[f64]) -> Vec<f64> {
        let mut state = vec![[0.0; 2]; self.sections.len()];
        self.filter_with_state(x, &mut state)
    }

    /// The default pad length of SciPy's `sosfiltfilt`:
    /// `3 * (2 * n_sections + 1 - min(#(b2 == 0), #(a2 == 0)))`.
    pub fn default_padlen(&self) -> usize {
        let nb = self.sections.iter().filter(|s| s[2] == 0.0).count();
        let na = self.sections.iter().filter(|s| s[5] == 0.0).count();
        3 * (2 * self.sections.len() + 1 - nb.min(na))
    }

    /// Zero-phase forward-backward filtering, as SciPy's `sosfiltfilt(sos, x)` with its defaults:
    /// odd extension of [`Sos::default_padlen`] samples at both ends and `sosfilt_zi` initial
    /// conditions scaled by the first sample of each pass. The magnitude response is `|H|²`.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>, SignalError> {
        let padlen = self.default_padlen();
        if x.len() <= padlen {
            return Err(SignalError::TooShort {
                len: x.len(),
                required: padlen + 1,
            });
        }
        let n = x.len();
        let mut ext = Vec::with_capacity(n + 2 * padlen);
        for i in (1..=padlen).rev() {
            ext.push(2.0 * x[0] - x[i]);
        }
        ext.extend_from_slice(x);
        for i in 1..=padlen {
            ext.push(2.0 * x[n - 1] - x[n - 1 - i]);
        }
        let zi = self.zi();
        let mut st: Vec<[f64; 2]> = zi.iter().map(|z| [z[0] * ext[0], z[1] * ext[0]]).collect();
        let mut y = self.filter_with_state(&ext, &mut st);
        y.reverse();
        let mut st: Vec<[f64; 2]> = zi.iter().map(|z| [z[0] * y[0], z[1] * y[0]]).collect();
        let mut y = self.filter_with_state(&y, &mut st);
        y.reverse();
        Ok(y[padlen..padlen + n].to_vec())
    }
}
