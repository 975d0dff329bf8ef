//! Import of an Agisoft Metashape camera calibration (the XML that *Tools → Camera Calibration →
//! Export* writes), converted to the project's OpenCV camera model.
//!
//! Metashape's frame-camera model (Metashape Pro manual, Appendix C), on `x = X/Z`, `y = Y/Z`,
//! `r² = x² + y²`:
//!
//! ```text
//! x' = x (1 + K1 r² + K2 r⁴ + K3 r⁶ + K4 r⁸) + P1 (r² + 2x²) + 2 P2 x y
//! y' = y (1 + K1 r² + K2 r⁴ + K3 r⁶ + K4 r⁸) + P2 (r² + 2y²) + 2 P1 x y
//! u  = w/2 + cx + x' (f + B1) + y' B2
//! v  = h/2 + cy + y' f
//! ```
//!
//! with `(u, v)` measured from the top-left *corner* of the image. The conversion to OpenCV is
//! therefore: `fx = f + B1`, `fy = f`, `skew = B2`, `cx = w/2 + cx_ms − 0.5`,
//! `cy = h/2 + cy_ms − 0.5` (OpenCV puts (0, 0) at the centre of the top-left pixel),
//! `k1..k3` unchanged, and the tangential terms swap: OpenCV `p1 = P2`, `p2 = P1`.
//! OpenCV has no r⁸ term: when `K4 ≠ 0` the radial polynomial is refitted with `k1, k2, k3` by
//! least squares over the image field, and the import fails if the refit misses Metashape's
//! model by more than [`MAX_REFIT_ERROR_PX`] anywhere in the image.

use std::path::Path;

use nalgebra::{DMatrix, DVector};

use crate::geometry::{Camera, Distortion, Point2};

/// The largest image-space error the r⁸ refit may leave, pixels.
pub const MAX_REFIT_ERROR_PX: f64 = 0.01;

/// Why a Metashape calibration could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum MetashapeError {
    /// The file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("{path}:{line}: not a well-formed XML document: {message}")]
    Xml {
        /// The file.
        path: String,
        /// Line of the error.
        line: u32,
        /// The parser's message.
        message: String,
    },
    /// A required element is missing.
    #[error("{path}: no <{element}> in the <calibration> element")]
    Missing {
        /// The file.
        path: String,
        /// The element.
        element: &'static str,
    },
    /// An element's text is not a number.
    #[error("{path}:{line}: <{element}> is not a number: {text:?}")]
    NotANumber {
        /// The file.
        path: String,
        /// Line of the element.
        line: u32,
        /// The element.
        element: String,
        /// Its text.
        text: String,
    },
    /// A number outside its physical range.
    #[error("{path}:{line}: <{element}> {message}")]
    OutOfRange {
        /// The file.
        path: String,
        /// Line of the element.
        line: u32,
        /// The element.
        element: String,
        /// The value and the allowed range, in words.
        message: String,
    },
    /// A camera type other than a frame (pinhole) camera.
    #[error("{path}: calibration type {kind:?} is not supported (only \"frame\")")]
    UnsupportedType {
        /// The file.
        path: String,
        /// The type found.
        kind: String,
    },
    /// Higher-order terms OpenCV's model cannot hold.
    #[error(
        "{path}: the r⁸ term K4 = {k4} cannot be represented in OpenCV's model within {MAX_REFIT_ERROR_PX} px (refit error {error_px:.4} px)"
    )]
    NotRepresentable {
        /// The file.
        path: String,
        /// Metashape's K4.
        k4: f64,
        /// Largest image-space error of the best refit, pixels.
        error_px: f64,
    },
}

/// Metashape's calibration parameters as written in its XML (pixels; distortion unitless).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MetashapeCalibration {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length, pixels.
    pub f: f64,
    /// Principal point offset from the image centre, pixels.
    pub cx: f64,
    /// Principal point offset from the image centre, pixels.
    pub cy: f64,
    /// Affinity.
    pub b1: f64,
    /// Non-orthogonality (skew).
    pub b2: f64,
    /// Radial coefficients K1-K4.
    pub k: [f64; 4],
    /// Tangential coefficients P1, P2 in Metashape's meaning.
    pub p: [f64; 2],
}

impl MetashapeCalibration {
    /// Metashape's own projection of a point in the camera frame to Metashape image coordinates
    /// (origin at the image's top-left corner), straight from Appendix C.
    pub fn project_metashape(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k[0] + r2 * (self.k[1] + r2 * (self.k[2] + r2 * self.k[3])));
        let xd = x * radial + self.p[0] * (r2 + 2.0 * x * x) + 2.0 * self.p[1] * x * y;
        let yd = y * radial + self.p[1] * (r2 + 2.0 * y * y) + 2.0 * self.p[0] * x * y;
        (
            f64::from(self.width) * 0.5 + self.cx + xd * (self.f + self.b1) + yd * self.b2,
            f64::from(self.height) * 0.5 + self.cy + yd * self.f,
        )
    }

    /// The equivalent OpenCV camera (see the module documentation for the conversion).
    pub fn to_camera(&self, path: &str) -> Result<Camera, MetashapeError> {
        let mut d = Distortion {
            k1: self.k[0],
            k2: self.k[1],
            k3: self.k[2],
            p1: self.p[1],
            p2: self.p[0],
            ..Distortion::NONE
        };
        let camera = |d: Distortion| Camera {
            fx: self.f + self.b1,
            fy: self.f,
            cx: f64::from(self.width) * 0.5 + self.cx - 0.5,
            cy: f64::from(self.height) * 0.5 + self.cy - 0.5,
            skew: self.b2,
            width: self.width,
            height: self.height,
            distortion: d,
        };
        if self.k[3] != 0.0 {
            // Refit 1 + k1 r² + k2 r⁴ + k3 r⁶ to 1 + K1 r² + K2 r⁴ + K3 r⁶ + K4 r⁸ over the
            // image's radius range (radial factor minus one, divided by r², is linear in k).
            let half_diag = (f64::from(self.width).powi(2) + f64::from(self.height).powi(2)).sqrt()
                * 0.5
                / self.f;
            let n = 400;
            let mut a = DMatrix::zeros(n, 3);
            let mut b = DVector::zeros(n);
            for i in 0..n {
                let r = half_diag * (i as f64 + 0.5) / n as f64;
                let r2 = r * r;
                // Weight by r so the image-space (not normalised) error is fitted.
                let w = r;
                a[(i, 0)] = w * r2;
                a[(i, 1)] = w * r2 * r2;
                a[(i, 2)] = w * r2 * r2 * r2;
                b[i] =
                    w * (r2 * (self.k[0] + r2 * (self.k[1] + r2 * (self.k[2] + r2 * self.k[3]))));
            }
            // A non-finite entry (an extreme focal length or coefficient) would keep the SVD
            // iterating for ever.
            let finite = a.iter().chain(b.iter()).all(|v| v.is_finite());
            let solved = if finite {
                a.svd(true, true).solve(&b, 1e-15).ok()
            } else {
                None
            };
            let Some(sol) = solved else {
                return Err(MetashapeError::NotRepresentable {
                    path: path.to_string(),
                    k4: self.k[3],
                    error_px: f64::INFINITY,
                });
            };
            d.k1 = sol[0];
            d.k2 = sol[1];
            d.k3 = sol[2];
            let cam = camera(d);
            let error_px = self.max_error_px(&cam);
            if error_px > MAX_REFIT_ERROR_PX {
                return Err(MetashapeError::NotRepresentable {
                    path: path.to_string(),
                    k4: self.k[3],
                    error_px,
                });
            }
            return Ok(cam);
        }
        Ok(camera(d))
    }

    /// The largest difference over the image between Metashape's projection and `camera`'s,
    /// pixels (both in OpenCV pixel coordinates).
    pub fn max_error_px(&self, camera: &Camera) -> f64 {
        let mut worst: f64 = 0.0;
        let steps = 32;
        for i in 0..=steps {
            for j in 0..=steps {
                let px = Point2::new(
                    f64::from(self.width - 1) * i as f64 / steps as f64,
                    f64::from(self.height - 1) * j as f64 / steps as f64,
                );
                // The ideal ray through this pixel according to the converted camera …
                let Ok(n) = camera.distortion.undistort(camera.pixel_to_normalized(px)) else {
                    return f64::INFINITY;
                };
                // … projected by Metashape's own model.
                let (u, v) = self.project_metashape(n.x, n.y);
                worst = worst.max(((u - 0.5 - px.x).powi(2) + (v - 0.5 - px.y).powi(2)).sqrt());
            }
        }
        worst
    }
}

/// Reads a Metashape calibration XML file and converts it to an OpenCV camera.
pub fn read_metashape_calibration(path: &Path) -> Result<Camera, MetashapeError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| MetashapeError::Io {
        path: name.clone(),
        error: source,
    })?;
    parse_metashape_calibration(&text, &name)?.to_camera(&name)
}

/// Parses the `<calibration>` element of a Metashape XML document (either a calibration export
/// or a project/camera export holding one). `path` names the source in errors.
pub fn parse_metashape_calibration(
    text: &str,
    path: &str,
) -> Result<MetashapeCalibration, MetashapeError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| MetashapeError::Xml {
        path: path.to_string(),
        line: e.pos().row,
        message: e.to_string(),
    })?;
    let calib = doc
        .descendants()
        .find(|n| n.has_tag_name("calibration"))
        .ok_or(MetashapeError::Missing {
            path: path.to_string(),
            element: "calibration",
        })?;
    if let Some(kind) = calib.attribute("type")
        && kind != "frame"
    {
        return Err(MetashapeError::UnsupportedType {
            path: path.to_string(),
            kind: kind.to_string(),
        });
    }
    let number = |tag: &'static str, required: bool| -> Result<f64, MetashapeError> {
        let range = match tag {
            "f" => crate::limits::FOCAL_PX,
            "cx" | "cy" | "b1" | "b2" => crate::limits::PIXEL_PX,
            _ => crate::limits::DISTORTION,
        };
        match calib.children().find(|n| n.has_tag_name(tag)) {
            None if required => Err(MetashapeError::Missing {
                path: path.to_string(),
                element: tag,
            }),
            None => Ok(0.0),
            Some(node) => {
                let t = node.text().unwrap_or("").trim();
                let line = doc.text_pos_at(node.range().start).row;
                let v = t
                    .parse::<f64>()
                    .ok()
                    .ok_or_else(|| MetashapeError::NotANumber {
                        path: path.to_string(),
                        line,
                        element: tag.to_string(),
                        text: t.to_string(),
                    })?;
                range.check(v).map_err(|e| MetashapeError::OutOfRange {
                    path: path.to_string(),
                    line,
                    element: tag.to_string(),
                    message: e.to_string(),
                })
            }
        }
    };
    let res = calib
        .children()
        .find(|n| n.has_tag_name("resolution"))
        .ok_or(MetashapeError::Missing {
            path: path.to_string(),
            element: "resolution",
        })?;
    let dim = |attr: &'static str| -> Result<u32, MetashapeError> {
        let t = res.attribute(attr).unwrap_or("");
        let line = doc.text_pos_at(res.range().start).row;
        let v = t
            .parse::<u64>()
            .ok()
            .ok_or_else(|| MetashapeError::NotANumber {
                path: path.to_string(),
                line,
                element: format!("resolution {attr}"),
                text: t.to_string(),
            })?;
        crate::limits::check_count(v, 1, crate::limits::MAX_IMAGE_SIDE.into())
            .map(|v| v as u32)
            .map_err(|message| MetashapeError::OutOfRange {
                path: path.to_string(),
                line,
                element: format!("resolution {attr}"),
                message,
            })
    };
    Ok(MetashapeCalibration {
        width: dim("width")?,
        height: dim("height")?,
        f: number("f", true)?,
        cx: number("cx", false)?,
        cy: number("cy", false)?,
        b1: number("b1", false)?,
        b2: number("b2", false)?,
        k: [
            number("k1", false)?,
            number("k2", false)?,
            number("k3", false)?,
            number("k4", false)?,
        ],
        p: [number("p1", false)?, number("p2", false)?],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const P1_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<calibration>
  <projection>frame</projection>
  <width>3840</width>
  <height>2160</height>
  <resolution width="3840" height="2160"/>
  <f>3752.18</f>
  <cx>-11.37</cx>
  <cy>7.92</cy>
  <b1>0.84</b1>
  <b2>-0.21</b2>
  <k1>-0.0213</k1>
  <k2>0.0581</k2>
  <k3>-0.041</k3>
  <p1>0.00012</p1>
  <p2>-0.00009</p2>
  <date>2023-06-01T00:00:00Z</date>
</calibration>"#;

    #[test]
    fn converted_camera_projects_like_metashape() {
        let ms = parse_metashape_calibration(P1_XML, "p1.xml").unwrap();
        assert_eq!((ms.width, ms.height), (3840, 2160));
        assert_eq!(ms.p, [0.00012, -0.00009]);
        let cam = ms.to_camera("p1.xml").unwrap();
        // OpenCV's p1 is Metashape's P2 and vice versa.
        assert_eq!(cam.distortion.p1, -0.00009);
        assert_eq!(cam.distortion.p2, 0.00012);
        assert!((cam.cx - (1920.0 - 11.37 - 0.5)).abs() < 1e-12);
        // Independent check: Metashape's equations (written out above from the manual) and the
        // converted camera put every ray on the same pixel.
        let err = ms.max_error_px(&cam);
        assert!(err < 1e-9, "conversion error {err:e} px");
    }

    #[test]
    fn r8_term_is_refitted_or_refused() {
        let mut ms = parse_metashape_calibration(P1_XML, "p1.xml").unwrap();
        ms.k[3] = 0.004;
        let cam = ms.to_camera("p1.xml").unwrap();
        assert!(ms.max_error_px(&cam) <= MAX_REFIT_ERROR_PX);
        ms.k[3] = 40.0;
        match ms.to_camera("p1.xml") {
            Err(MetashapeError::NotRepresentable { error_px, .. }) => assert!(error_px > 0.01),
            other => panic!("expected NotRepresentable, got {other:?}"),
        }
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let bad = P1_XML.replace("<k2>0.0581</k2>", "<k2>0.05x81</k2>");
        let e = parse_metashape_calibration(&bad, "cal.xml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("cal.xml:13:"), "{msg}");
        let e = parse_metashape_calibration("<calibration><f>1</f>", "cut.xml").unwrap_err();
        assert!(e.to_string().starts_with("cut.xml:"), "{e}");
        let e = parse_metashape_calibration(
            "<calibration><resolution width=\"10\" height=\"10\"/></calibration>",
            "nof.xml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("no <f>"), "{e}");
        let fisheye = P1_XML.replace("<calibration>", "<calibration type=\"fisheye\">");
        assert!(matches!(
            parse_metashape_calibration(&fisheye, "f.xml"),
            Err(MetashapeError::UnsupportedType { .. })
        ));
    }
}
