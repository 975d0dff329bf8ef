//! Frame sources: where real and simulated footage differ, and the only place.
//!
//! A [`FrameSource`] yields grayscale frames one at a time (memory stays flat in the video's
//! length). Real footage comes from an image folder ([`ImageFolder`]) or a video decoded by
//! `ffmpeg` as a runtime tool ([`Video`]); simulated footage from the renderer's lazy frames.
//! Colour frames are converted to gray with MATLAB's `rgb2gray` weights on the gamma-encoded
//! values, as the article did ([`GrayConversion::Rec601Gamma`]).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use crate::imgproc::{self, FrameView, GrayConversion, ImageF32, ImageLoadError, gray_from_rgb8};

/// Why a frame could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The folder or file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The path.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// A folder without a single image file.
    #[error("{path}: no PNG, JPEG or TIFF frames in this folder")]
    Empty {
        /// The folder.
        path: String,
    },
    /// A frame file that does not decode.
    #[error("frame {frame} ({path}): cannot decode: {message}")]
    Corrupt {
        /// Frame index.
        frame: usize,
        /// The file.
        path: String,
        /// The decoder's message.
        message: String,
    },
    /// A frame whose size differs from the first frame's.
    #[error(
        "frame {frame} ({path}): size {width}x{height} differs from the first frame's {expected_width}x{expected_height}"
    )]
    SizeMismatch {
        /// Frame index.
        frame: usize,
        /// The file.
        path: String,
        /// Its width.
        width: usize,
        /// Its height.
        height: usize,
        /// The first frame's width.
        expected_width: usize,
        /// The first frame's height.
        expected_height: usize,
    },
    /// ffmpeg/ffprobe is not installed.
    #[error(
        "{tool} not found on PATH: install it (Debian/Ubuntu: apt-get install ffmpeg) to read or write video, or use an image folder (--frames DIR)"
    )]
    ToolMissing {
        /// `ffmpeg` or `ffprobe`.
        tool: &'static str,
    },
    /// ffmpeg/ffprobe failed.
    #[error("{path}: {tool} failed: {message}")]
    Tool {
        /// The video.
        path: String,
        /// The tool.
        tool: &'static str,
        /// What it said.
        message: String,
    },
    /// An image file whose name has no frame number.
    #[error(
        "{path}: the file name has no frame number that fits (frames are ordered and timed by the number in their names, e.g. frame_000012.png)"
    )]
    Unnumbered {
        /// The file.
        path: String,
    },
    /// Two image files with the same frame number.
    #[error("frame {frame} is given twice: {first} and {second}")]
    DuplicateFrame {
        /// The frame number.
        frame: usize,
        /// One file.
        first: String,
        /// The other.
        second: String,
    },
    /// Frame numbers missing in an image folder.
    #[error(
        "{path}: {count} frame(s) missing: {missing} (the first gap is between {before} and {after}); the frames are timed by their numbers, so a gap is a dropped or deleted frame: restore it, or allow gaps (`track --allow-gaps`) to analyse the frames there are"
    )]
    FrameGap {
        /// The folder.
        path: String,
        /// Frames missing in all.
        count: usize,
        /// The missing numbers, as ranges (the first few).
        missing: String,
        /// The file before the first gap.
        before: String,
        /// The file after it.
        after: String,
    },
    /// An entry named like a frame that is not a readable file (a broken symbolic link, a
    /// folder).
    #[error("{path}: named like a frame but not a readable image file: {message}")]
    NotAFile {
        /// The entry.
        path: String,
        /// What it is.
        message: String,
    },
    /// A frame range that selects no file of a folder.
    #[error(
        "{path}: the frames asked for start at frame {start}{} but the folder has frames \
         {first}..={last}",
        if *end == usize::MAX { String::new() } else { format!(" and end before frame {end}") }
    )]
    NoneInRange {
        /// The folder.
        path: String,
        /// Range start.
        start: usize,
        /// Range end (exclusive).
        end: usize,
        /// The folder's first frame number.
        first: usize,
        /// Its last.
        last: usize,
    },
    /// The video stream ended in the middle of a frame.
    #[error("{path}: frame {frame} is truncated ({got} of {expected} bytes)")]
    Truncated {
        /// The video.
        path: String,
        /// Frame index.
        frame: usize,
        /// Bytes read.
        got: usize,
        /// Bytes expected.
        expected: usize,
    },
}

/// A sequence of grayscale frames, read one at a time.
pub trait FrameSource {
    /// What a frame is: a decoded gray image for real footage, a lazily rendered frame for the
    /// simulator. The trackers read it only through [`FrameView`] windows.
    type Frame: FrameView + Sync;
    /// Frame width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// Number of frames, when known in advance.
    fn len_hint(&self) -> Option<usize>;
    /// The next frame (its index in the video and the frame), or `None` at the end.
    fn next_frame(&mut self) -> Result<Option<(usize, Self::Frame)>, SourceError>;
    /// True when frame indices may skip numbers (an image folder with gaps, opened with
    /// [`ImageFolder::open_with`]`(.., true)`): the frames there are are analysed, each at the
    /// time of its own index.
    fn gaps_allowed(&self) -> bool {
        false
    }
}

fn is_image(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("png" | "jpg" | "jpeg" | "tif" | "tiff")
    )
}

/// Decodes one image file to gray in `[0, 1]` (8- or 16-bit, gray or colour) with the article's
/// conversion ([`GrayConversion::Rec601Gamma`]); a failure names the frame and the file.
pub fn load_gray(path: &Path, frame: usize) -> Result<ImageF32, SourceError> {
    imgproc::load_gray(path, GrayConversion::Rec601Gamma).map_err(|e| SourceError::Corrupt {
        frame,
        path: path.display().to_string(),
        message: match e {
            ImageLoadError::Decode { error: source, .. } => source.to_string(),
        },
    })
}

/// The frame number in a file name: the last run of ASCII digits of its stem (`frame_000012`,
/// `DJI_0012`, `12`), `None` without one or when it does not fit.
fn frame_number(path: &Path) -> Option<usize> {
    let stem = path.file_stem()?.to_str()?;
    let end = stem.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = stem[..end]
        .rfind(|c: char| !c.is_ascii_digit())
        .map_or(0, |i| i + 1);
    stem[start..end].parse().ok()
}

/// Frames from a folder of PNG/JPEG/TIFF files. Each file's frame number is the number in its
/// name ([`frame_number`]: natural order, `frame_2` before `frame_10`), and it is the frame's
/// index, which times it. Two files with one number, a name without a number and an entry named
/// like a frame that is not a readable file (a broken symbolic link) are errors naming them; a
/// gap in the numbering is an error unless allowed ([`ImageFolder::open_with`]).
pub struct ImageFolder {
    /// The selected frames: number and file, in order.
    files: Vec<(usize, PathBuf)>,
    next: usize,
    size: (usize, usize),
    allow_gaps: bool,
    gaps: Vec<std::ops::Range<usize>>,
}

impl ImageFolder {
    /// Lists the folder's image files; `range` selects frame numbers `start..end`. A gap in the
    /// numbering is an error.
    pub fn open(
        dir: &Path,
        range: Option<std::ops::Range<usize>>,
    ) -> Result<ImageFolder, SourceError> {
        ImageFolder::open_with(dir, range, false)
    }

    /// As [`ImageFolder::open`]; with `allow_gaps`, numbers missing in the selected frames are
    /// accepted ([`ImageFolder::gaps`] lists them, for a warning) and each frame keeps its own
    /// number, hence its time.
    pub fn open_with(
        dir: &Path,
        range: Option<std::ops::Range<usize>>,
        allow_gaps: bool,
    ) -> Result<ImageFolder, SourceError> {
        let io = |source| SourceError::Io {
            path: dir.display().to_string(),
            error: source,
        };
        let mut files: Vec<(usize, PathBuf)> = Vec::new();
        for e in std::fs::read_dir(dir).map_err(io)? {
            let p = e.map_err(io)?.path();
            if !is_image(&p) {
                continue;
            }
            match std::fs::metadata(&p) {
                Ok(m) if m.is_file() => {}
                Ok(_) => {
                    return Err(SourceError::NotAFile {
                        path: p.display().to_string(),
                        message: "not a file".into(),
                    });
                }
                Err(e) => {
                    let link = std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_symlink());
                    return Err(SourceError::NotAFile {
                        path: p.display().to_string(),
                        message: if link {
                            format!("a symbolic link to nothing readable ({e})")
                        } else {
                            e.to_string()
                        },
                    });
                }
            }
            let k = frame_number(&p).ok_or_else(|| SourceError::Unnumbered {
                path: p.display().to_string(),
            })?;
            files.push((k, p));
        }
        files.sort();
        if files.is_empty() {
            return Err(SourceError::Empty {
                path: dir.display().to_string(),
            });
        }
        if let Some(w) = files.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(SourceError::DuplicateFrame {
                frame: w[0].0,
                first: w[0].1.display().to_string(),
                second: w[1].1.display().to_string(),
            });
        }
        let (first, last) = (files[0].0, files[files.len() - 1].0);
        let range = range.unwrap_or(0..usize::MAX);
        files.retain(|(k, _)| range.contains(k));
        if files.is_empty() {
            return Err(SourceError::NoneInRange {
                path: dir.display().to_string(),
                start: range.start,
                end: range.end,
                first,
                last,
            });
        }
        let gaps: Vec<std::ops::Range<usize>> = files
            .windows(2)
            .filter(|w| w[1].0 > w[0].0 + 1)
            .map(|w| w[0].0 + 1..w[1].0)
            .collect();
        if !allow_gaps && let Some(g) = gaps.first() {
            let at = files
                .iter()
                .position(|(k, _)| *k == g.end)
                .expect("a gap ends at a file");
            return Err(SourceError::FrameGap {
                path: dir.display().to_string(),
                count: gaps.iter().map(|g| g.len()).sum(),
                missing: gaps_text(&gaps),
                before: files[at - 1].1.display().to_string(),
                after: files[at].1.display().to_string(),
            });
        }
        let (k0, p0) = &files[0];
        let (w, h) = image::image_dimensions(p0).map_err(|e| SourceError::Corrupt {
            frame: *k0,
            path: p0.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(ImageFolder {
            files,
            next: 0,
            size: (w as usize, h as usize),
            allow_gaps,
            gaps,
        })
    }

    /// The frame numbers missing between the selected frames (empty unless opened with gaps
    /// allowed).
    pub fn gaps(&self) -> &[std::ops::Range<usize>] {
        &self.gaps
    }
}

/// `3-4, 9, 12-20` (the first ten ranges, then how many more).
pub fn gaps_text(gaps: &[std::ops::Range<usize>]) -> String {
    let mut parts: Vec<String> = gaps
        .iter()
        .take(10)
        .map(|g| {
            if g.len() == 1 {
                g.start.to_string()
            } else {
                format!("{}-{}", g.start, g.end - 1)
            }
        })
        .collect();
    if gaps.len() > 10 {
        parts.push(format!("and {} more gaps", gaps.len() - 10));
    }
    parts.join(", ")
}

impl FrameSource for ImageFolder {
    type Frame = ImageF32;
    fn size(&self) -> (usize, usize) {
        self.size
    }

    fn len_hint(&self) -> Option<usize> {
        Some(self.files.len() - self.next)
    }

    fn next_frame(&mut self) -> Result<Option<(usize, ImageF32)>, SourceError> {
        let Some((k, path)) = self.files.get(self.next) else {
            return Ok(None);
        };
        let k = *k;
        self.next += 1;
        let img = load_gray(path, k)?;
        if (img.width(), img.height()) != self.size {
            return Err(SourceError::SizeMismatch {
                frame: k,
                path: path.display().to_string(),
                width: img.width(),
                height: img.height(),
                expected_width: self.size.0,
                expected_height: self.size.1,
            });
        }
        Ok(Some((k, img)))
    }

    fn gaps_allowed(&self) -> bool {
        self.allow_gaps
    }
}

fn tool(name: &'static str) -> Result<(), SourceError> {
    match Command::new(name)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
    {
        Ok(_) => Ok(()),
        Err(_) => Err(SourceError::ToolMissing { tool: name }),
    }
}

/// Frames of a video file, decoded by an `ffmpeg` child process to raw RGB and converted to gray.
pub struct Video {
    path: String,
    child: Child,
    size: (usize, usize),
    frames: Option<usize>,
    next: usize,
    end: usize,
    buf: Vec<u8>,
    /// Frame rate read from the container, frames per second.
    pub frame_rate: f64,
}

impl Video {
    /// Opens a video; `range` selects frames `start..end`.
    pub fn open(path: &Path, range: Option<std::ops::Range<usize>>) -> Result<Video, SourceError> {
        tool("ffprobe")?;
        tool("ffmpeg")?;
        let name = path.display().to_string();
        if !path.is_file() {
            return Err(SourceError::Io {
                path: name,
                error: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            });
        }
        let out = Command::new("ffprobe")
            .args([
                "-v",
                "error",
                "-select_streams",
                "v:0",
                "-count_packets",
                "-show_entries",
                "stream=width,height,r_frame_rate,nb_read_packets",
                "-of",
                "csv=p=0",
            ])
            .arg(path)
            .output()
            .map_err(|e| SourceError::Io {
                path: name.clone(),
                error: e,
            })?;
        let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
        let fields: Vec<&str> = text.split(',').collect();
        if !out.status.success() || fields.len() < 3 {
            return Err(SourceError::Tool {
                path: name,
                tool: "ffprobe",
                message: String::from_utf8_lossy(&out.stderr).trim().to_string(),
            });
        }
        let parse = |s: &str| s.trim().parse::<usize>().ok();
        let (Some(w), Some(h)) = (parse(fields[0]), parse(fields[1])) else {
            return Err(SourceError::Tool {
                path: name,
                tool: "ffprobe",
                message: format!("unexpected stream description {text:?}"),
            });
        };
        let frame_rate = match fields[2].split_once('/') {
            Some((a, b)) => a.parse::<f64>().unwrap_or(0.0) / b.parse::<f64>().unwrap_or(1.0),
            None => fields[2].parse().unwrap_or(0.0),
        };
        let frames = fields.get(3).and_then(|s| parse(s));
        let range = range.unwrap_or(0..usize::MAX);
        let child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| SourceError::Io {
                path: name.clone(),
                error: e,
            })?;
        let mut v = Video {
            path: name,
            child,
            size: (w, h),
            frames,
            next: 0,
            end: range.end.min(frames.unwrap_or(usize::MAX)),
            buf: vec![0; w * h * 3],
            frame_rate,
        };
        // Skip to the first requested frame.
        while v.next < range.start {
            if !v.read_raw()? {
                break;
            }
        }
        Ok(v)
    }

    fn read_raw(&mut self) -> Result<bool, SourceError> {
        let stdout = self.child.stdout.as_mut().expect("piped");
        let mut got = 0;
        while got < self.buf.len() {
            let n = stdout
                .read(&mut self.buf[got..])
                .map_err(|e| SourceError::Io {
                    path: self.path.clone(),
                    error: e,
                })?;
            if n == 0 {
                break;
            }
            got += n;
        }
        if got == 0 {
            let status = self.child.wait().ok();
            if let Some(s) = status
                && !s.success()
            {
                let mut msg = String::new();
                if let Some(mut e) = self.child.stderr.take() {
                    let _ = e.read_to_string(&mut msg);
                }
                return Err(SourceError::Tool {
                    path: self.path.clone(),
                    tool: "ffmpeg",
                    message: msg.trim().to_string(),
                });
            }
            return Ok(false);
        }
        if got < self.buf.len() {
            return Err(SourceError::Truncated {
                path: self.path.clone(),
                frame: self.next,
                got,
                expected: self.buf.len(),
            });
        }
        self.next += 1;
        Ok(true)
    }
}

impl FrameSource for Video {
    type Frame = ImageF32;
    fn size(&self) -> (usize, usize) {
        self.size
    }

    fn len_hint(&self) -> Option<usize> {
        self.frames
            .map(|n| n.min(self.end).saturating_sub(self.next))
    }

    fn next_frame(&mut self) -> Result<Option<(usize, ImageF32)>, SourceError> {
        if self.next >= self.end {
            return Ok(None);
        }
        let k = self.next;
        if !self.read_raw()? {
            return Ok(None);
        }
        let img = gray_from_rgb8(
            self.size.0,
            self.size.1,
            &self.buf,
            GrayConversion::Rec601Gamma,
        )
        .expect("buffer holds one frame");
        Ok(Some((k, img)))
    }
}

impl Drop for Video {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Frames drawn by the simulator's renderer, lazily: a frame costs only the tiles the trackers
/// read. It is the only place where the analysis meets the simulator, and it hands over nothing
/// but pixels.
pub struct Rendered {
    renderer: std::sync::Arc<crate::render::Renderer>,
    next: usize,
    end: usize,
}

impl Rendered {
    /// Frames `range` of the video `renderer` draws.
    pub fn new(
        renderer: std::sync::Arc<crate::render::Renderer>,
        range: std::ops::Range<usize>,
    ) -> Rendered {
        Rendered {
            renderer,
            next: range.start,
            end: range.end,
        }
    }
}

impl FrameSource for Rendered {
    type Frame = crate::render::Frame;
    fn size(&self) -> (usize, usize) {
        let c = &self.renderer.scene().camera;
        (c.width as usize, c.height as usize)
    }

    fn len_hint(&self) -> Option<usize> {
        Some(self.end.saturating_sub(self.next))
    }

    fn next_frame(&mut self) -> Result<Option<(usize, crate::render::Frame)>, SourceError> {
        if self.next >= self.end {
            return Ok(None);
        }
        let k = self.next;
        self.next += 1;
        Ok(Some((
            k,
            crate::render::Frame::new(self.renderer.clone(), k as u64),
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_png(path: &Path, w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) {
        let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(f(x, y)));
        img.save(path).unwrap();
    }

    #[test]
    fn image_folder_reads_in_order_and_names_bad_frames() {
        let dir = tempfile::tempdir().unwrap();
        for k in 0..3u8 {
            write_png(&dir.path().join(format!("f{k:03}.png")), 8, 6, |x, _| {
                [k * 10 + x as u8, 0, 0]
            });
        }
        std::fs::write(dir.path().join("notes.txt"), "ignored").unwrap();
        let mut src = ImageFolder::open(dir.path(), None).unwrap();
        assert_eq!(src.size(), (8, 6));
        assert_eq!(src.len_hint(), Some(3));
        for k in 0..3 {
            let (i, img) = src.next_frame().unwrap().unwrap();
            assert_eq!(i, k);
            let expected = 0.2989 * f32::from(k as u8 * 10 + 2) / 255.0;
            assert!((img.get(2, 0) - expected).abs() < 1e-6);
        }
        assert!(src.next_frame().unwrap().is_none());

        // A range, a corrupt frame and a frame of another size are errors naming the frame.
        let mut src = ImageFolder::open(dir.path(), Some(1..2)).unwrap();
        assert_eq!(src.next_frame().unwrap().unwrap().0, 1);
        assert!(src.next_frame().unwrap().is_none());
        std::fs::write(dir.path().join("f001.png"), b"not a png").unwrap();
        write_png(&dir.path().join("f002.png"), 4, 4, |_, _| [0, 0, 0]);
        let mut src = ImageFolder::open(dir.path(), None).unwrap();
        src.next_frame().unwrap();
        let e = src.next_frame().unwrap_err().to_string();
        assert!(e.starts_with("frame 1 (") && e.contains("f001.png"), "{e}");
        let e = src.next_frame().unwrap_err().to_string();
        assert!(e.contains("frame 2") && e.contains("4x4"), "{e}");
        let empty = tempfile::tempdir().unwrap();
        assert!(matches!(
            ImageFolder::open(empty.path(), None),
            Err(SourceError::Empty { .. })
        ));
    }

    #[test]
    fn frames_are_numbered_by_their_names_and_gaps_duplicates_and_broken_links_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let png = |name: &str, v: u8| {
            write_png(&dir.path().join(name), 4, 4, |_, _| [v, v, v]);
        };
        // Natural order: frame_2 before frame_10; the index is the number.
        for k in [0u8, 1, 2, 10, 3, 4, 5, 6, 7, 8, 9] {
            png(&format!("frame_{k}.png"), k * 20);
        }
        let mut src = ImageFolder::open(dir.path(), None).unwrap();
        let mut seen = Vec::new();
        while let Some((k, img)) = src.next_frame().unwrap() {
            assert!((img.get(0, 0) - f32::from(k as u8 * 20) / 255.0).abs() < 1e-3);
            seen.push(k);
        }
        assert_eq!(seen, (0..=10).collect::<Vec<_>>());
        let mut src = ImageFolder::open(dir.path(), Some(9..11)).unwrap();
        assert_eq!(src.next_frame().unwrap().unwrap().0, 9);

        // A gap: refused, naming the files around it; allowed, each frame keeps its number.
        std::fs::remove_file(dir.path().join("frame_4.png")).unwrap();
        std::fs::remove_file(dir.path().join("frame_5.png")).unwrap();
        let e = ImageFolder::open(dir.path(), None)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("2 frame(s) missing: 4-5")
                && e.contains("frame_3.png")
                && e.contains("frame_6.png"),
            "{e}"
        );
        assert!(
            ImageFolder::open(dir.path(), Some(6..11)).is_ok(),
            "no gap in the range"
        );
        let mut src = ImageFolder::open_with(dir.path(), None, true).unwrap();
        assert_eq!(src.gaps().len(), 1);
        assert_eq!(src.gaps()[0], 4..6);
        assert!(src.gaps_allowed());
        let ks: Vec<usize> =
            std::iter::from_fn(|| src.next_frame().unwrap().map(|f| f.0)).collect();
        assert_eq!(ks, [0, 1, 2, 3, 6, 7, 8, 9, 10]);

        // The same number twice.
        png("frame_03.jpg", 0);
        let e = ImageFolder::open_with(dir.path(), None, true)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("frame 3 is given twice") && e.contains("frame_03.jpg"),
            "{e}"
        );
        std::fs::remove_file(dir.path().join("frame_03.jpg")).unwrap();
        png("cover.png", 0);
        let e = ImageFolder::open(dir.path(), Some(6..11))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("cover.png") && e.contains("no frame number"),
            "{e}"
        );
        std::fs::remove_file(dir.path().join("cover.png")).unwrap();

        // A broken symbolic link is an error naming it, not a frame skipped.
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(
                dir.path().join("gone.png"),
                dir.path().join("frame_11.png"),
            )
            .unwrap();
            let e = ImageFolder::open_with(dir.path(), None, true)
                .err()
                .unwrap()
                .to_string();
            assert!(
                e.contains("frame_11.png") && e.contains("symbolic link"),
                "{e}"
            );
            std::fs::remove_file(dir.path().join("frame_11.png")).unwrap();
        }
        let e = ImageFolder::open(dir.path(), Some(50..60))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("start at frame 50 and end before frame 60") && e.contains("0..=10"),
            "{e}"
        );
    }

    #[test]
    fn video_round_trip_through_ffmpeg() {
        if tool("ffmpeg").is_err() || tool("ffprobe").is_err() {
            eprintln!("ffmpeg not installed: skipping the video round trip");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        for k in 0..5u32 {
            write_png(&dir.path().join(format!("f{k:03}.png")), 32, 16, |x, y| {
                [(x * 7 + k * 20) as u8, (y * 9) as u8, 100]
            });
        }
        let mp4 = dir.path().join("v.mp4");
        let status = Command::new("ffmpeg")
            .args(["-v", "error", "-y", "-framerate", "60000/1001", "-i"])
            .arg(dir.path().join("f%03d.png"))
            .args(["-c:v", "libx264rgb", "-qp", "0", "-pix_fmt", "rgb24"])
            .arg(&mp4)
            .status()
            .unwrap();
        assert!(status.success());
        let mut v = Video::open(&mp4, None).unwrap();
        assert_eq!(v.size(), (32, 16));
        assert!((v.frame_rate - 59.94).abs() < 0.01, "{}", v.frame_rate);
        let mut folder = ImageFolder::open(dir.path(), None).unwrap();
        let mut n = 0;
        while let Some((k, img)) = v.next_frame().unwrap() {
            let (_, reference) = folder.next_frame().unwrap().unwrap();
            assert_eq!(img, reference, "lossless frame {k}");
            n += 1;
        }
        assert_eq!(n, 5);
        let mut v = Video::open(&mp4, Some(3..10)).unwrap();
        assert_eq!(v.next_frame().unwrap().unwrap().0, 3);
        match Video::open(&dir.path().join("missing.mp4"), None) {
            Err(e) => assert!(e.to_string().contains("missing.mp4"), "{e}"),
            Ok(_) => panic!("a missing video must be an error"),
        }
    }
}
