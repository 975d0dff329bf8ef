//! Every switch and parameter of the renderer, with defaults for the article's setup: a DJI
//! Zenmuse P1 (35 mm lens, 3840 x 2160 video at 59.94 fps) on a hovering Matrice 300, daylight.
//!
//! The article gives the camera, frame rate, resolution and range (about 55 m above the platen);
//! it does not give shutter speed, readout time, optics or noise. Those defaults are stated
//! assumptions for a full-frame sensor recording 4K video in daylight, marked *assumed*.

use serde::{Deserialize, Serialize};

/// Lens vignetting: relative illumination as a function of the off-axis position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Vignetting {
    /// No fall-off.
    None,
    /// Natural vignetting `cos⁴ θ` of the off-axis angle θ of the pixel's ray.
    CosFourth,
    /// `1 + a1 r² + a2 r⁴` with `r` the distance from the principal point divided by the
    /// half-diagonal of the image (a residual after in-camera correction).
    Polynomial {
        /// Coefficient of r².
        a1: f64,
        /// Coefficient of r⁴.
        a2: f64,
    },
}

/// The optics' point-spread function: a Gaussian of `sqrt(defocus² + diffraction²)` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Psf {
    /// Apply the PSF at all.
    pub enabled: bool,
    /// Aperture f-number (diffraction: Airy core fitted by a Gaussian of σ = 0.42 λ N).
    pub f_number: f64,
    /// Wavelength for the diffraction term, metres.
    pub wavelength_m: f64,
    /// Pixel pitch of the recorded frame, metres (35.9 mm / 3840 for the P1 4K video).
    pub pixel_pitch_m: f64,
    /// Residual defocus, lens aberrations and the camera's down-scaling to 4K, as a Gaussian σ
    /// in pixels (*assumed*).
    pub defocus_sigma_px: f64,
    /// Sub-pixel grid on which the PSF is applied before pixel integration (1, 2, 3...): the
    /// footprint is split into `s x s` exact sub-footprints, blurred, then summed, so the PSF
    /// acts before sampling (this removes the phase-dependent centroid bias of a box filter).
    pub supersampling: u32,
}

impl Default for Psf {
    fn default() -> Psf {
        Psf {
            enabled: true,
            f_number: 5.6,
            wavelength_m: 550e-9,
            pixel_pitch_m: 35.9e-3 / 3840.0,
            defocus_sigma_px: 0.5,
            supersampling: 3,
        }
    }
}

impl Psf {
    /// The combined Gaussian σ in pixels (0 when disabled).
    pub fn sigma_px(&self) -> f64 {
        if !self.enabled {
            return 0.0;
        }
        let diff = 0.42 * self.wavelength_m * self.f_number / self.pixel_pitch_m;
        (self.defocus_sigma_px * self.defocus_sigma_px + diff * diff).sqrt()
    }
}

/// Frame compression applied inside the lazy frames (aligned to the frame grid, per block).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Compression {
    /// None: the sensor's 8-bit output as it is.
    None,
    /// Baseline JPEG's pixel path (YCbCr, optional 4:2:0, 8 x 8 DCT, quality-scaled standard
    /// tables, dequantise, IDCT, round), standing in for the intra-frame loss of the camera's
    /// H.264 encoder. Real H.264 is applied when writing a video (`write_mp4`).
    Jpeg {
        /// IJG quality 1-100.
        quality: u8,
        /// Subsample chroma 2 x 2 (4:2:0, as H.264 in the P1's video).
        chroma_420: bool,
    },
}

/// The sensor: irradiance to electrons, noise, gain, mosaic, quantisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensor {
    /// Electrons at the saturation of a recorded (4K) pixel (*assumed*: 4.4 µm native pixels,
    /// about 4.5 of them per 4K pixel).
    pub full_well_e: f64,
    /// Linear scene value (albedo x relative irradiance x vignetting) that fills the well at the
    /// chosen exposure: 1.0 puts a sun-lit albedo-1 surface at saturation.
    pub exposure_scale: f64,
    /// Photon shot noise on/off.
    pub shot_noise: bool,
    /// Above this mean count shot noise uses its Gaussian approximation, below it Poisson.
    pub poisson_below_e: f64,
    /// Read noise on/off.
    pub read_noise: bool,
    /// Read noise standard deviation, electrons (*assumed*).
    pub read_noise_e: f64,
    /// Digital gain applied to the normalised signal before clipping.
    pub gain: f64,
    /// Sample one colour per pixel through an RGGB Bayer mosaic and demosaic bilinearly.
    pub bayer: bool,
    /// Encode with the sRGB transfer (IEC 61966-2-1) before 8-bit quantisation; off: linear.
    pub srgb: bool,
}

impl Default for Sensor {
    fn default() -> Sensor {
        Sensor {
            full_well_e: 20000.0,
            exposure_scale: 1.0,
            shot_noise: true,
            poisson_below_e: 64.0,
            read_noise: true,
            read_noise_e: 3.0,
            gain: 1.0,
            bayer: false,
            srgb: true,
        }
    }
}

/// Every effect switch and parameter of the renderer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderOptions {
    /// Scene seed of every random number (noise, textures are seeded in the scene).
    pub seed: u64,
    /// Video frame rate, Hz (59.94 in the article).
    pub frame_rate_hz: f64,
    /// Time of the start of frame 0's exposure, seconds.
    pub start_time_s: f64,
    /// Side of the lazily rendered tiles, pixels (a multiple of 16 so JPEG blocks never straddle
    /// tiles).
    pub tile_size: u32,
    /// Exposure time, seconds (*assumed* 1/500 s: a daylight video shutter).
    pub exposure_time_s: f64,
    /// Average the scene over the exposure (motion blur).
    pub motion_blur: bool,
    /// Most instants averaged in one exposure.
    pub time_samples: u32,
    /// Use fewer instants when the image moves less than this per instant during the frame's
    /// exposure (decided per frame from the target and corner motion, never per tile), pixels.
    pub time_sample_step_px: f64,
    /// Rolling shutter: row r starts its exposure `r · readout / H` after row 0.
    pub rolling_shutter: bool,
    /// Readout time of the whole frame, seconds (*assumed* 15 ms for a full-frame 4K readout).
    pub readout_time_s: f64,
    /// Sub-pixel samples per side for pixels that straddle a surface silhouette (each sample's
    /// footprint is still integrated exactly on its surface).
    pub silhouette_subsamples: u32,
    /// Draw the procedural background textures (off: each surface at its mean albedo).
    pub background_texture: bool,
    /// Lens vignetting (*assumed*: a 12 % residual fall-off in the corners after in-camera
    /// correction).
    pub vignetting: Vignetting,
    /// The optics' PSF.
    pub psf: Psf,
    /// The sensor.
    pub sensor: Sensor,
    /// Per-frame compression inside the lazy frames.
    pub compression: Compression,
}

impl Default for RenderOptions {
    fn default() -> RenderOptions {
        RenderOptions {
            seed: 0,
            frame_rate_hz: 59.94,
            start_time_s: 0.0,
            tile_size: 16,
            exposure_time_s: 1.0 / 500.0,
            motion_blur: true,
            time_samples: 4,
            time_sample_step_px: 0.02,
            rolling_shutter: true,
            readout_time_s: 0.015,
            silhouette_subsamples: 4,
            background_texture: true,
            vignetting: Vignetting::Polynomial { a1: -0.12, a2: 0.0 },
            psf: Psf::default(),
            sensor: Sensor::default(),
            compression: Compression::Jpeg {
                quality: 95,
                chroma_420: true,
            },
        }
    }
}

impl RenderOptions {
    /// The ideal camera for cross-checks: a box-filtered pinhole image of the scene at one
    /// instant, sRGB 8-bit, with every other effect off (no blur, PSF, vignetting, noise, mosaic,
    /// compression, rolling shutter, texture).
    pub fn ideal() -> RenderOptions {
        RenderOptions {
            motion_blur: false,
            rolling_shutter: false,
            background_texture: false,
            vignetting: Vignetting::None,
            psf: Psf {
                enabled: false,
                supersampling: 1,
                ..Psf::default()
            },
            sensor: Sensor {
                shot_noise: false,
                read_noise: false,
                ..Sensor::default()
            },
            compression: Compression::None,
            ..RenderOptions::default()
        }
    }

    /// The exposure start of row `row` in frame `frame`, seconds.
    pub fn row_start_time(&self, frame: u64, row: f64, height: u32) -> f64 {
        let mut t = self.start_time_s + frame as f64 / self.frame_rate_hz;
        if self.rolling_shutter {
            t += row * self.readout_time_s / f64::from(height);
        }
        t
    }
}
