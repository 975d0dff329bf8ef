//! The ranges numbers read from files and the command line must lie in, and the bounds on what
//! input may make the tool allocate.
//!
//! Every number a parser reads (scene and survey TOML, Metashape XML, records, the CSVs the tool
//! reads back, command-line options) is checked where it is parsed against an [`Interval`]: finite,
//! and within a range that is physical for what it measures. The ranges are wide (they refuse what
//! cannot be right, not what is unusual) and stated in words in the error, e.g.
//! `render.gain: is NaN (not a number); must be positive, finite and at most 1000`.
//!
//! Sizes derived from input (frame counts, record lengths, image sizes, frame numbers in CSVs) are
//! bounded by the constants below, so no input file can make the tool allocate without bound.

use std::fmt;

/// Most frames a scene may simulate, or a `track` output, truth or frame range may span
/// (1 000 000: 4.6 hours at 59.94 fps). Larger values in a file are refused before anything is
/// allocated from them.
pub const MAX_FRAMES: usize = 1_000_000;

/// Most samples one record channel, synthetic motion or accelerometer channel may have
/// (20 000 000: over 21 hours at 256 Hz).
pub const MAX_SAMPLES: usize = 20_000_000;

/// Largest image side, pixels, of a camera or a decoded frame (16384: four times 4K's width).
pub const MAX_IMAGE_SIDE: u32 = 16_384;

/// Most pixels of a decoded frame (2^28 = 268 million: a 16384 x 16384 frame).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;

/// Most bytes a frame decoder may allocate (4 GiB: a 16-bit RGBA frame of `MAX_IMAGE_PIXELS`
/// pixels is 2 GiB).
pub const MAX_DECODE_BYTES: u64 = 4 << 30;

/// Any world coordinate or length, metres: within 10 km of the origin.
pub const WORLD_M: Interval = Interval::closed(-1.0e4, 1.0e4, "m");

/// An angle in a file, degrees.
pub const ANGLE_DEG: Interval = Interval::closed(-360.0, 360.0, "degrees");

/// A camera's focal length in pixels (scene intrinsics, survey, Metashape).
pub const FOCAL_PX: Interval = Interval::closed(1.0, 1.0e6, "px");

/// A principal point coordinate or a skew, pixels.
pub const PIXEL_PX: Interval = Interval::closed(-1.0e6, 1.0e6, "px");

/// A lens distortion coefficient (OpenCV's or Metashape's).
pub const DISTORTION: Interval = Interval::closed(-1.0e3, 1.0e3, "");

/// A video frame rate.
pub const FRAME_RATE_HZ: Interval = Interval::above(0.0, 1000.0, "Hz");

/// An allowed interval of a real number; the ends may be open or closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Whether `min` itself is allowed.
    pub min_closed: bool,
    /// Whether `max` itself is allowed.
    pub max_closed: bool,
    /// The unit, in words (`"m"`, `"s"`, `"Hz"`; empty for a ratio).
    pub unit: &'static str,
}

/// A number outside its [`Interval`]: the value and the interval, for a message in words.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutOfRange {
    /// The value read.
    pub value: f64,
    /// Where it must lie.
    pub interval: Interval,
}

impl Interval {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Interval {
        Interval {
            min,
            max,
            min_closed: true,
            max_closed: true,
            unit,
        }
    }

    /// `(min, max]`: e.g. a positive quantity with an upper bound.
    pub const fn above(min: f64, max: f64, unit: &'static str) -> Interval {
        Interval {
            min,
            max,
            min_closed: false,
            max_closed: true,
            unit,
        }
    }

    /// `[min, max)`.
    pub const fn below(min: f64, max: f64, unit: &'static str) -> Interval {
        Interval {
            min,
            max,
            min_closed: true,
            max_closed: false,
            unit,
        }
    }

    /// Whether `v` is finite and inside.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && (if self.min_closed {
                v >= self.min
            } else {
                v > self.min
            })
            && (if self.max_closed {
                v <= self.max
            } else {
                v < self.max
            })
    }

    /// `Ok(v)` when inside, else the value and the interval.
    pub fn check(&self, v: f64) -> Result<f64, OutOfRange> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(OutOfRange {
                value: v,
                interval: *self,
            })
        }
    }

    /// Every value of `values` inside (the first outside is the error).
    pub fn check_all(&self, values: &[f64]) -> Result<(), OutOfRange> {
        values.iter().try_for_each(|&v| self.check(v).map(|_| ()))
    }

    /// The same interval in another unit's words (for derived keys).
    pub const fn with_unit(self, unit: &'static str) -> Interval {
        Interval { unit, ..self }
    }
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.min_closed { '[' } else { '(' },
            self.min,
            self.max,
            if self.max_closed { ']' } else { ')' }
        )?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

impl Interval {
    /// The interval in words: `positive, finite and at most 3600 s`, `finite, at least 3 and at
    /// most 9.5`.
    pub fn describe(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let upper = if self.max_closed {
            format!("at most {}{unit}", self.max)
        } else {
            format!("below {}{unit}", self.max)
        };
        match (self.min_closed, self.min == 0.0) {
            (false, true) => format!("positive, finite and {upper}"),
            (false, false) => format!("finite, above {} and {upper}", self.min),
            (true, _) => format!("finite, at least {} and {upper}", self.min),
        }
    }
}

impl fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.value;
        if v.is_nan() {
            write!(f, "is NaN (not a number)")?;
        } else if v.is_infinite() {
            write!(f, "is infinite")?;
        } else {
            write!(f, "is {v}")?;
        }
        write!(f, "; must be {}", self.interval.describe())
    }
}

impl std::error::Error for OutOfRange {}

/// An integer count outside `[min, max]`, in words: `"is 0; must be an integer of at least 4
/// and at most 16"`.
pub fn check_count(value: u64, min: u64, max: u64) -> Result<u64, String> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(format!(
            "is {value}; must be an integer of at least {min} and at most {max}"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_non_finite_values() {
        let i = Interval::above(0.0, 10.0, "s");
        assert!(!i.contains(0.0) && i.contains(10.0) && i.contains(1e-300));
        assert!(!i.contains(f64::NAN) && !i.contains(f64::INFINITY));
        let b = Interval::below(0.0, 1.0, "");
        assert!(b.contains(0.0) && !b.contains(1.0));
        assert_eq!(
            i.check(f64::NAN).unwrap_err().to_string(),
            "is NaN (not a number); must be positive, finite and at most 10 s"
        );
        assert_eq!(
            b.check(-1.0).unwrap_err().to_string(),
            "is -1; must be finite, at least 0 and below 1"
        );
        assert_eq!(
            WORLD_M.check(f64::NEG_INFINITY).unwrap_err().to_string(),
            "is infinite; must be finite, at least -10000 and at most 10000 m"
        );
        assert_eq!(
            check_count(0, 4, 16).unwrap_err(),
            "is 0; must be an integer of at least 4 and at most 16"
        );
    }
}
