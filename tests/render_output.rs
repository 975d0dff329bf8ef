//! Writing frames: PNG round trip, and H.264 through ffmpeg (skipped, with a message, when ffmpeg
//! is not installed: it is a runtime tool, not a build dependency).

use std::process::Command;

use shaketrack::render::output::{VideoCodec, write_mp4, write_png};

fn frames() -> Vec<image::RgbImage> {
    (0..3u32)
        .map(|k| {
            image::RgbImage::from_fn(64, 48, |x, y| {
                image::Rgb([
                    ((x * 4 + k * 20) % 256) as u8,
                    ((y * 5) % 256) as u8,
                    ((x ^ y) * 3 % 256) as u8,
                ])
            })
        })
        .collect()
}

#[test]
fn png_round_trip_is_exact_and_atomic() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.png");
    let f = &frames()[1];
    write_png(&p, f).unwrap();
    let back = image::open(&p).unwrap().to_rgb8();
    assert_eq!(&back, f);
    // No partial file is left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1);
}

fn decode(path: &std::path::Path) -> Vec<u8> {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-i"])
        .arg(path)
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

#[test]
fn mp4_through_ffmpeg() {
    if Command::new("ffmpeg").arg("-version").output().is_err() {
        eprintln!("ffmpeg not installed: skipping the MP4 test");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let fr = frames();
    let raw: Vec<u8> = fr.iter().flat_map(|f| f.as_raw().clone()).collect();
    let p = dir.path().join("rgb.mp4");
    write_mp4(&p, 59.94, VideoCodec::LosslessRgb, &fr).unwrap();
    assert_eq!(decode(&p), raw, "libx264rgb -qp 0 must be bit-exact");
    let p = dir.path().join("yuv.mp4");
    write_mp4(&p, 59.94, VideoCodec::LosslessYuv444, &fr).unwrap();
    let d = decode(&p);
    assert_eq!(d.len(), raw.len());
    let worst = d
        .iter()
        .zip(&raw)
        .map(|(a, b)| (i16::from(*a) - i16::from(*b)).abs())
        .max()
        .unwrap();
    assert!(worst <= 3, "yuv444p -qp 0 differs by {worst} DN");
    let p = dir.path().join("crf.mp4");
    write_mp4(&p, 59.94, VideoCodec::Crf(18), &fr).unwrap();
    assert_eq!(decode(&p).len(), raw.len());
}
