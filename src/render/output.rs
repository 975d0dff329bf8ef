//! Writing frames: 8-bit sRGB PNG (atomic), 16-bit PNG for fixtures, and H.264 MP4 through an
//! `ffmpeg` child process (a runtime tool; a clear error when it is missing).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use super::RenderError;

fn io_err(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// A sibling temporary path for an atomic write.
fn temp_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.partial"))
}

/// Writes an 8-bit sRGB frame as PNG, atomically (a temporary file renamed into place).
pub fn write_png(path: &Path, img: &image::RgbImage) -> Result<(), RenderError> {
    let tmp = temp_beside(path);
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| io_err(path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, e))
}

/// Writes linear RGB values in [0, 1] as a 16-bit PNG (`round(65535 v)`), atomically: the
/// fixtures' format, read back with [`read_png16`].
pub fn write_png16(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[[f32; 3]],
) -> Result<(), RenderError> {
    let data: Vec<u16> = rgb
        .iter()
        .flat_map(|p| p.map(|v| (f64::from(v).clamp(0.0, 1.0) * 65535.0).round() as u16))
        .collect();
    let img = image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_raw(width, height, data)
        .ok_or_else(|| io_err(path, "pixel count does not match the size"))?;
    let tmp = temp_beside(path);
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| io_err(path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, e))
}

/// Reads a PNG as RGB values in [0, 1] (8- or 16-bit), with its size.
pub fn read_png16(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>), RenderError> {
    let img = image::open(path).map_err(|e| io_err(path, e))?.to_rgb16();
    let (w, h) = img.dimensions();
    let v = img
        .pixels()
        .map(|p| p.0.map(|c| f32::from(c) / 65535.0))
        .collect();
    Ok((w, h, v))
}

/// How the MP4 is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoCodec {
    /// H.264 (libx264) at a constant rate factor, 4:2:0 (the P1 records 4:2:0 H.264).
    Crf(u8),
    /// H.264 `-qp 0` 4:4:4: lossless in YCbCr (the RGB to YCbCr conversion rounds, within 1-2
    /// DN per channel).
    LosslessYuv444,
    /// libx264rgb `-qp 0`: bit-exact RGB.
    LosslessRgb,
}

/// Streams RGB8 frames into an MP4 through `ffmpeg`; the file appears atomically on `finish`.
#[derive(Debug)]
pub struct Mp4Writer {
    child: Child,
    stdin: Option<ChildStdin>,
    tmp: PathBuf,
    path: PathBuf,
    width: u32,
    height: u32,
}

impl Mp4Writer {
    /// Starts `ffmpeg` for `width x height` frames at `fps`.
    pub fn create(
        path: &Path,
        width: u32,
        height: u32,
        fps: f64,
        codec: VideoCodec,
    ) -> Result<Mp4Writer, RenderError> {
        let tmp = path.with_file_name(format!(
            ".{}.partial.mp4",
            path.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        ));
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-hide_banner", "-loglevel", "error", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
            .args(["-s", &format!("{width}x{height}")])
            .args(["-r", &format!("{fps}")])
            .args(["-i", "-"]);
        match codec {
            VideoCodec::Crf(crf) => {
                cmd.args([
                    "-c:v",
                    "libx264",
                    "-crf",
                    &crf.to_string(),
                    "-pix_fmt",
                    "yuv420p",
                ]);
            }
            VideoCodec::LosslessYuv444 => {
                cmd.args(["-c:v", "libx264", "-qp", "0", "-pix_fmt", "yuv444p"]);
            }
            VideoCodec::LosslessRgb => {
                cmd.args(["-c:v", "libx264rgb", "-qp", "0", "-pix_fmt", "rgb24"]);
            }
        }
        cmd.arg(&tmp)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                RenderError::FfmpegMissing
            } else {
                io_err(path, e)
            }
        })?;
        let stdin = child.stdin.take();
        Ok(Mp4Writer {
            child,
            stdin,
            tmp,
            path: path.to_path_buf(),
            width,
            height,
        })
    }

    /// Appends one frame.
    pub fn push(&mut self, img: &image::RgbImage) -> Result<(), RenderError> {
        if img.dimensions() != (self.width, self.height) {
            return Err(io_err(
                &self.path,
                format!(
                    "frame is {:?}, video is {}x{}",
                    img.dimensions(),
                    self.width,
                    self.height
                ),
            ));
        }
        let stdin = self
            .stdin
            .as_mut()
            .ok_or_else(|| io_err(&self.path, "writer already finished"))?;
        stdin
            .write_all(img.as_raw())
            .map_err(|e| io_err(&self.path, format!("ffmpeg stopped reading: {e}")))
    }

    /// Closes the stream, waits for `ffmpeg` and moves the file into place.
    pub fn finish(self) -> Result<(), RenderError> {
        let Mp4Writer {
            child,
            stdin,
            tmp,
            path,
            ..
        } = self;
        drop(stdin);
        let out = child.wait_with_output().map_err(|e| io_err(&path, e))?;
        if !out.status.success() {
            let _ = std::fs::remove_file(&tmp);
            return Err(io_err(
                &path,
                format!(
                    "ffmpeg failed ({}): {}",
                    out.status,
                    String::from_utf8_lossy(&out.stderr).trim()
                ),
            ));
        }
        std::fs::rename(&tmp, &path).map_err(|e| io_err(&path, e))
    }
}

/// Writes frames to an MP4 in one call.
pub fn write_mp4<'a>(
    path: &Path,
    fps: f64,
    codec: VideoCodec,
    frames: impl IntoIterator<Item = &'a image::RgbImage>,
) -> Result<(), RenderError> {
    let mut it = frames.into_iter().peekable();
    let first = it
        .peek()
        .ok_or_else(|| io_err(path, "no frames to write"))?;
    let (w, h) = first.dimensions();
    let mut wr = Mp4Writer::create(path, w, h, fps, codec)?;
    for f in it {
        wr.push(f)?;
    }
    wr.finish()
}
