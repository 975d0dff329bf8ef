//! The sensor: relative irradiance to electrons, shot and read noise, gain, optional RGGB Bayer
//! mosaic with bilinear demosaic, the sRGB transfer and 8-bit quantisation.
//!
//! Every random number is keyed by (seed, "sensor-noise", frame, row, column, channel), so a
//! pixel's value does not depend on which tile, thread or order computed it.

use std::sync::OnceLock;

use super::options::Sensor;
use super::scene::{fast_cos, fast_sin};
use crate::random;

/// The sRGB transfer (IEC 61966-2-1) of a linear value in [0, 1].
#[inline]
pub fn srgb_encode(v: f64) -> f64 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The inverse sRGB transfer.
#[inline]
pub fn srgb_decode(s: f64) -> f64 {
    if s <= 0.040_45 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// The linear value at which `floor(255 · sRGB(v) + ½)` steps from `k - 1` to `k`, k = 1..=255;
/// entry 0 is -inf and entry 256 NaN (so that one step from any `k` stays in bounds and no
/// value, +inf included, steps past 255).
fn srgb_thresholds() -> &'static [f32; 257] {
    static T: OnceLock<[f32; 257]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0.0f32; 257];
        t[0] = f32::NEG_INFINITY;
        t[256] = f32::NAN;
        for (k, v) in t.iter_mut().enumerate().take(256).skip(1) {
            *v = srgb_decode((k as f64 - 0.5) / 255.0) as f32;
        }
        t
    })
}

/// Cells of the quantiser's lookup table over [0, 1] (finer than the narrowest threshold gap,
/// 1 / (255 · 12.92), so a cell holds at most one threshold).
const QCELLS: usize = 4096;

/// For cell `i` of [0, 1]: the largest `k` with `threshold[k] <= i / QCELLS`.
fn srgb_cell_table() -> &'static [u8; QCELLS + 1] {
    static T: OnceLock<[u8; QCELLS + 1]> = OnceLock::new();
    T.get_or_init(|| {
        let t = srgb_thresholds();
        let mut c = [0u8; QCELLS + 1];
        let mut k = 0usize;
        for (i, v) in c.iter_mut().enumerate() {
            let x = i as f32 / QCELLS as f32;
            while k < 255 && t[k + 1] <= x {
                k += 1;
            }
            *v = k as u8;
        }
        c
    })
}

/// The 8-bit quantiser of [`quantize`] with its tables fetched once (for loops over pixels).
#[derive(Debug, Clone, Copy)]
pub struct Quantizer {
    srgb: bool,
    thresholds: &'static [f32; 257],
    cells: &'static [u8; QCELLS + 1],
}

impl Quantizer {
    /// The sRGB (`srgb`) or linear quantiser.
    pub fn new(srgb: bool) -> Quantizer {
        Quantizer {
            srgb,
            thresholds: srgb_thresholds(),
            cells: srgb_cell_table(),
        }
    }

    /// `floor(255 · sRGB(clip(v, 0, 1)) + ½)` from the exact thresholds, or linear
    /// `floor(255 v + ½)` when the quantiser is linear: a table lookup, then one branch-free
    /// step (a cell holds at most one threshold); the same answer as a binary search over them.
    #[inline]
    pub fn quantize(&self, v: f32) -> u8 {
        if !self.srgb {
            return (v.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u8;
        }
        // `v · QCELLS` is exact (a power of two), so the cell's start is <= v; NaN and negative
        // values go to cell 0, values from 1 up to the last cell (k = 255; entry 256 is NaN).
        let cell = ((v * QCELLS as f32) as usize).min(QCELLS);
        let k = self.cells[cell] as usize;
        (k + usize::from(self.thresholds[k + 1] <= v)) as u8
    }
}

/// `floor(255 · sRGB(clip(v, 0, 1)) + ½)` from the exact thresholds (see [`Quantizer`]), or
/// linear `floor(255 v + ½)` when `srgb` is false.
#[inline]
pub fn quantize(v: f32, srgb: bool) -> u8 {
    Quantizer::new(srgb).quantize(v)
}

/// The binary search over the exact thresholds that [`quantize`] shortcuts (for tests).
pub fn quantize_search(v: f32) -> u8 {
    let t = srgb_thresholds();
    let mut lo = 0usize;
    let mut hi = 256usize;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if t[mid] <= v {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo as u8
}

/// The Bayer RGGB channel of absolute pixel `(x, y)`: 0 = R, 1 = G, 2 = B.
#[inline]
pub fn bayer_channel(x: i64, y: i64) -> usize {
    match (y.rem_euclid(2), x.rem_euclid(2)) {
        (0, 0) => 0,
        (1, 1) => 2,
        _ => 1,
    }
}

/// A Poisson draw of mean `mean` from one uniform (inversion; for small means).
fn poisson_inverse(mean: f64, u: f64) -> f64 {
    let mut p = (-mean).exp();
    let mut cdf = p;
    let mut k = 0.0;
    while u > cdf && k < 10_000.0 {
        k += 1.0;
        p *= mean / k;
        cdf += p;
    }
    k
}

/// The standard normal of channel `c` (0, 1, 2) of a pixel's noise key: channels 0 and 1 share
/// one Box-Muller pair (cosine and sine), channel 2 takes the cosine of a second pair.
#[inline]
fn pixel_normal(k: u64, c: usize) -> f64 {
    let pair = (c / 2) as u64;
    let u1 = random::uniform(k, 2 * pair);
    let u2 = random::uniform(k, 2 * pair + 1);
    let r = (-2.0 * (1.0 - u1).ln()).sqrt();
    let a = std::f64::consts::TAU * u2;
    if c == 1 {
        r * fast_sin(a)
    } else {
        r * fast_cos(a)
    }
}

/// The noise key of absolute pixel `(x, y)`.
#[inline]
fn pixel_key(frame_key: u64, x: i64, y: i64) -> u64 {
    random::subkey(random::subkey(frame_key, y as u64), x as u64)
}

/// Electrons of one channel given its mean count and standard normal `z`.
#[inline]
fn electrons(sensor: &Sensor, k: u64, c: usize, mean: f64, z: f64) -> f64 {
    let read2 = if sensor.read_noise {
        sensor.read_noise_e * sensor.read_noise_e
    } else {
        0.0
    };
    if sensor.shot_noise && mean < sensor.poisson_below_e {
        let mut e = poisson_inverse(mean, random::uniform(k, 16 + c as u64));
        if sensor.read_noise {
            e += sensor.read_noise_e * z;
        }
        e
    } else if sensor.shot_noise {
        // Shot (Gaussian approximation) plus read noise: one normal of the summed variance.
        mean + (mean + read2).sqrt() * z
    } else if sensor.read_noise {
        mean + sensor.read_noise_e * z
    } else {
        mean
    }
}

#[inline]
fn normalise(sensor: &Sensor, e: f64) -> f32 {
    let e = e.min(sensor.full_well_e);
    (sensor.gain * e / sensor.full_well_e).clamp(0.0, 1.0) as f32
}

/// The sensor's normalised output (before clipping to [0, 1] it is gain x electrons / full well)
/// for one channel value `v` (relative irradiance) at absolute pixel `(x, y)`. Shot and read
/// noise above `poisson_below_e` are one Gaussian of variance `mean + read²`; below it a Poisson
/// draw plus read noise.
#[inline]
pub fn expose(sensor: &Sensor, frame_key: u64, x: i64, y: i64, channel: usize, v: f32) -> f32 {
    let mean = f64::from(v.max(0.0)) * sensor.exposure_scale * sensor.full_well_e;
    if !(sensor.shot_noise || sensor.read_noise) {
        return normalise(sensor, mean);
    }
    let k = pixel_key(frame_key, x, y);
    let z = pixel_normal(k, channel);
    normalise(sensor, electrons(sensor, k, channel, mean, z))
}

/// [`expose`] of the three channels of one pixel at once (the same values, one key and three
/// normals from two Box-Muller pairs).
#[inline]
pub fn expose_rgb(sensor: &Sensor, frame_key: u64, x: i64, y: i64, v: [f32; 3]) -> [f32; 3] {
    let scale = sensor.exposure_scale * sensor.full_well_e;
    let mean = v.map(|c| f64::from(c.max(0.0)) * scale);
    if !(sensor.shot_noise || sensor.read_noise) {
        return mean.map(|m| normalise(sensor, m));
    }
    let k = pixel_key(frame_key, x, y);
    let u1 = random::uniform(k, 0);
    let u2 = random::uniform(k, 1);
    let r = (-2.0 * (1.0 - u1).ln()).sqrt();
    let a = std::f64::consts::TAU * u2;
    let z = [r * fast_cos(a), r * fast_sin(a), pixel_normal(k, 2)];
    std::array::from_fn(|c| normalise(sensor, electrons(sensor, k, c, mean[c], z[c])))
}

/// The key of frame `frame`'s sensor noise.
pub fn frame_noise_key(seed: u64, frame: u64) -> u64 {
    random::key(seed, "sensor-noise", &[frame])
}

/// Applies the sensor to a region of relative irradiance `irr` (`w x h`, top-left absolute pixel
/// `(x0, y0)`), returning normalised linear RGB. With a Bayer mosaic the region must carry a
/// one-pixel margin: the output is then `(w - 2) x (h - 2)` for pixels `(x0 + 1, y0 + 1)...`.
pub fn apply_sensor(
    sensor: &Sensor,
    frame_key: u64,
    irr: &[[f32; 3]],
    x0: i64,
    y0: i64,
    w: usize,
    h: usize,
) -> Vec<[f32; 3]> {
    if !sensor.bayer {
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let (ax, ay) = (x0 + x as i64, y0 + y as i64);
                out.push(expose_rgb(sensor, frame_key, ax, ay, irr[y * w + x]));
            }
        }
        return out;
    }
    let mut raw = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let (ax, ay) = (x0 + x as i64, y0 + y as i64);
            let c = bayer_channel(ax, ay);
            raw[y * w + x] = expose(sensor, frame_key, ax, ay, c, irr[y * w + x][c]);
        }
    }
    demosaic_bilinear(&raw, x0, y0, w, h)
}

/// Bilinear demosaic of an RGGB mosaic (`w x h`, top-left absolute `(x0, y0)`), interior only:
/// returns the `(w - 2) x (h - 2)` pixels inside the one-pixel border.
pub fn demosaic_bilinear(raw: &[f32], x0: i64, y0: i64, w: usize, h: usize) -> Vec<[f32; 3]> {
    let mut out = Vec::with_capacity((w - 2) * (h - 2));
    let at = |x: usize, y: usize| raw[y * w + x];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = bayer_channel(x0 + x as i64, y0 + y as i64);
            let cross = 0.25 * (at(x - 1, y) + at(x + 1, y) + at(x, y - 1) + at(x, y + 1));
            let diag =
                0.25 * (at(x - 1, y - 1) + at(x + 1, y - 1) + at(x - 1, y + 1) + at(x + 1, y + 1));
            let horiz = 0.5 * (at(x - 1, y) + at(x + 1, y));
            let vert = 0.5 * (at(x, y - 1) + at(x, y + 1));
            let v = at(x, y);
            let px = match c {
                0 => [v, cross, diag],
                2 => [diag, cross, v],
                _ => {
                    // Green: on a red row the horizontal neighbours are red.
                    if (y0 + y as i64).rem_euclid(2) == 0 {
                        [horiz, v, vert]
                    } else {
                        [vert, v, horiz]
                    }
                }
            };
            out.push(px);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantize_matches_the_formula() {
        for i in 0..=20000 {
            let v = i as f32 / 20000.0 * 1.02 - 0.01;
            let direct = (255.0 * srgb_encode(f64::from(v).clamp(0.0, 1.0)) + 0.5).floor() as u8;
            let q = quantize(v, true);
            // Equal except within float rounding of a threshold.
            if q != direct {
                let t = srgb_decode((f64::from(q.max(direct)) - 0.5) / 255.0);
                assert!((f64::from(v) - t).abs() < 1e-6, "v {v}: {q} vs {direct}");
            }
        }
        for i in 0..=200_000 {
            let v = i as f32 / 200_000.0 * 1.1 - 0.05;
            assert_eq!(quantize(v, true), quantize_search(v), "{v}");
        }
        for k in 1..256 {
            let t = srgb_thresholds()[k];
            for v in [
                t,
                f32::from_bits(t.to_bits() - 1),
                f32::from_bits(t.to_bits() + 1),
            ] {
                assert_eq!(quantize(v, true), quantize_search(v), "{v}");
            }
        }
        assert_eq!(quantize(f32::NAN, true), quantize_search(f32::NAN));
        // Either side of every cell boundary of the lookup table, and the infinities.
        let q = Quantizer::new(true);
        for i in 0..=QCELLS {
            let x = i as f32 / QCELLS as f32;
            for v in [x, f32::from_bits(x.to_bits() + 1), x.next_down()] {
                assert_eq!(q.quantize(v), quantize_search(v), "{v}");
            }
        }
        assert_eq!(q.quantize(f32::INFINITY), 255);
        assert_eq!(q.quantize(f32::NEG_INFINITY), 0);
        assert_eq!(q.quantize(f32::MAX), 255);
        // The three-channel path gives the single-channel values.
        let s = Sensor::default();
        let key = frame_noise_key(1, 2);
        for (x, y) in [(0i64, 0i64), (17, -3), (3839, 2159)] {
            let v = [0.3f32, 0.0004, 0.9];
            let rgb = expose_rgb(&s, key, x, y, v);
            for c in 0..3 {
                assert_eq!(rgb[c], expose(&s, key, x, y, c, v[c]));
            }
        }
        assert_eq!(quantize(0.8, true), 231);
        assert_eq!(quantize(2.0, true), 255);
        assert_eq!(quantize(-1.0, true), 0);
    }

    #[test]
    fn noise_statistics() {
        let s = Sensor {
            read_noise_e: 5.0,
            ..Sensor::default()
        };
        let key = frame_noise_key(3, 7);
        let v = 0.25f32;
        let mean_e = 0.25 * s.full_well_e;
        let n = 40_000;
        let (mut m, mut m2) = (0.0, 0.0);
        for i in 0..n {
            let o = f64::from(expose(&s, key, i, 11, 1, v)) * s.full_well_e;
            m += o;
            m2 += o * o;
        }
        let mean = m / n as f64;
        let var = m2 / n as f64 - mean * mean;
        let expect_var = mean_e + 25.0;
        assert!((mean - mean_e).abs() < 3.0, "mean {mean}");
        assert!(
            (var / expect_var - 1.0).abs() < 0.05,
            "var {var} vs {expect_var}"
        );
        // Poisson regime: mean 3 electrons, variance 3.
        let s2 = Sensor {
            read_noise: false,
            full_well_e: 1000.0,
            ..Sensor::default()
        };
        let (mut m, mut m2) = (0.0, 0.0);
        for i in 0..n {
            let o = f64::from(expose(&s2, key, i, 12, 0, 0.003)) * 1000.0;
            m += o;
            m2 += o * o;
        }
        let mean = m / n as f64;
        let var = m2 / n as f64 - mean * mean;
        assert!(
            (mean - 3.0).abs() < 0.05 && (var - 3.0).abs() < 0.15,
            "{mean} {var}"
        );
    }

    #[test]
    fn demosaic_reproduces_linear_ramps() {
        // A mosaic of smooth per-channel ramps is reconstructed exactly by bilinear demosaic.
        let (w, h) = (10usize, 8usize);
        let f = |x: i64, y: i64, c: usize| 0.1 + 0.01 * x as f32 + 0.02 * y as f32 + 0.1 * c as f32;
        let (x0, y0) = (5i64, -3i64);
        let raw: Vec<f32> = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| {
                    let (ax, ay) = (x0 + x as i64, y0 + y as i64);
                    f(ax, ay, bayer_channel(ax, ay))
                })
            })
            .collect();
        let out = demosaic_bilinear(&raw, x0, y0, w, h);
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let (ax, ay) = (x0 + x as i64, y0 + y as i64);
                let p = out[(y - 1) * (w - 2) + (x - 1)];
                for (c, v) in p.iter().enumerate() {
                    assert!((v - f(ax, ay, c)).abs() < 1e-5);
                }
            }
        }
    }
}
