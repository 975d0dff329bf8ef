//! The renderer's exactness and determinism: a sub-pixel shift of a target moves its rendered
//! intensity centroid by the same amount; tiles are identical however they are rendered.

#[path = "render_support/mod.rs"]
mod common;

use std::sync::Arc;

use common::{BLACK, Checker, Rings, WHITE, signed_centroid};
use shaketrack::geometry::{Camera, Pose, Vector3};
use shaketrack::imgproc::FrameView;
use shaketrack::render::{
    Frame, Ground, Light, Mount, PlacedTarget, RenderOptions, RenderScene, Renderer, SceneMotion,
    StaticMotion, SurfaceTexture, TargetPattern,
};

const FX: f64 = 3743.7326;
const RANGE: f64 = 35.0;

/// A nadir camera `RANGE` m above the ground at the origin: world X -> image x, world Y -> -y.
fn nadir_pose() -> Pose {
    Pose::from_matrix(
        &shaketrack::geometry::Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0),
        Vector3::new(0.0, 0.0, RANGE),
    )
}

fn small_camera(size: u32) -> Camera {
    let c = (f64::from(size) - 1.0) / 2.0;
    Camera::pinhole(FX, FX, c, c, size, size)
}

fn scene_with(target: Arc<dyn TargetPattern>, centre: [f64; 2], yaw: f64) -> RenderScene {
    RenderScene {
        camera: small_camera(128),
        ground: Ground {
            z_m: 0.0,
            texture: SurfaceTexture::flat(BLACK),
        },
        roof: None,
        towers: vec![],
        targets: vec![PlacedTarget {
            id: "T".into(),
            pattern: target,
            mount: Mount::Ground,
            centre,
            yaw,
        }],
        meshes: vec![],
        light: Light::sun_only([0.0, 0.0, 1.0]),
    }
}

/// Max |Δcentroid - Δshift| over a sweep of shifts across one pixel, in pixels.
fn centroid_residual(
    target: Arc<dyn TargetPattern>,
    yaw: f64,
    dir: [f64; 2],
    opts: RenderOptions,
) -> f64 {
    let motion = Arc::new(StaticMotion {
        camera_from_world: nadir_pose(),
        world_from_roof: Pose::identity(),
    });
    let (x0, y0, w) = (44i64, 44i64, 40usize);
    let centroid = |shift_px: f64| {
        let m = shift_px * RANGE / FX;
        let sc = scene_with(
            target.clone(),
            [dir[0] * m + 0.0013, dir[1] * m - 0.0021],
            yaw,
        );
        let r = Renderer::new(sc, motion.clone(), opts).unwrap();
        let irr = r.sensor_irradiance(0, 1, x0, y0, w, w);
        let v: Vec<f64> = irr.iter().map(|p| f64::from(p[0])).collect();
        signed_centroid(&v, w, w, x0 as f64, y0 as f64, BLACK[0])
    };
    let c0 = centroid(0.0);
    let mut worst: f64 = 0.0;
    for i in 1..=10 {
        let s = i as f64 / 10.0;
        let c = centroid(s);
        // World +Y is image -y.
        let ex = c0.0 + dir[0] * s;
        let ey = c0.1 - dir[1] * s;
        worst = worst.max((c.0 - ex).abs()).max((c.1 - ey).abs());
    }
    worst
}

#[test]
fn sub_pixel_shift_moves_the_centroid_exactly() {
    let checker: Arc<dyn TargetPattern> = Arc::new(Checker {
        n: 4,
        side: 0.2,
        dark: BLACK,
        light: WHITE,
        dark_parity: 0,
    });
    let rings: Arc<dyn TargetPattern> = Arc::new(Rings {
        side: 0.2,
        square: BLACK,
        discs: vec![(0.1, WHITE), (0.2 / 3.0, BLACK), (0.1 / 3.0, WHITE)],
    });
    let mut opts = RenderOptions::ideal();
    // The default PSF: σ ≈ 0.52 px applied on a 3 x 3 sub-pixel grid before pixel integration.
    opts.psf = shaketrack::render::Psf::default();
    assert_eq!(opts.psf.supersampling, 3);
    let box_only = RenderOptions::ideal();
    let mut report = Vec::new();
    let mut worst: f64 = 0.0;
    for (name, pat) in [("checker", &checker), ("rings", &rings)] {
        for yaw in [0.0f64, 0.35] {
            for dir in [[1.0, 0.0], [0.0, 1.0], [std::f64::consts::FRAC_1_SQRT_2; 2]] {
                let r = centroid_residual(pat.clone(), yaw, dir, opts);
                let rb = centroid_residual(pat.clone(), yaw, dir, box_only);
                report.push(format!(
                    "{name} yaw {yaw} dir {dir:?}: psf {r:.2e} px, box only {rb:.2e} px"
                ));
                worst = worst.max(r);
            }
        }
    }
    println!("{}", report.join("\n"));
    assert!(
        worst < 1e-3,
        "worst residual {worst} px:\n{}",
        report.join("\n")
    );
}

/// A moving scene: roof sways, camera drifts.
struct Sway;
impl SceneMotion for Sway {
    fn camera_from_world(&self, t: f64) -> Pose {
        let p = nadir_pose();
        Pose::new(
            p.rotation * nalgebra::Rotation3::new(Vector3::new(1e-4 * t.sin(), 0.0, 2e-4 * t)),
            p.translation + Vector3::new(0.01 * t, 0.0, 0.0),
        )
    }
    fn world_from_roof(&self, t: f64) -> Pose {
        Pose::new(
            nalgebra::Rotation3::identity(),
            Vector3::new(0.3 * (7.0 * t).sin(), 0.1 * (5.0 * t).cos(), 0.0),
        )
    }
}

fn busy_renderer(seed: u64) -> Arc<Renderer> {
    let mut scene = RenderScene::cd_phase2_empty(seed);
    scene.camera = Camera::pinhole(FX, FX, 80.3, 60.7, 160, 128);
    scene.camera.distortion = shaketrack::geometry::Distortion {
        k1: -0.08,
        k2: 0.05,
        p1: 1e-4,
        ..Default::default()
    };
    let checker: Arc<dyn TargetPattern> = Arc::new(Checker {
        n: 5,
        side: 0.2,
        dark: BLACK,
        light: WHITE,
        dark_parity: 0,
    });
    // Targets on the roof around the image centre (the roof is at 20.73 m, camera at 35 m).
    for (i, c) in [[0.0, 0.0], [0.25, 0.1], [-0.2, -0.15]].iter().enumerate() {
        scene.targets.push(PlacedTarget {
            id: format!("R{i}"),
            pattern: checker.clone(),
            mount: Mount::Roof,
            centre: *c,
            yaw: 0.3 * i as f64,
        });
    }
    let opts = RenderOptions {
        seed,
        sensor: shaketrack::render::Sensor {
            bayer: true,
            ..Default::default()
        },
        tile_size: 32,
        ..RenderOptions::default()
    };
    Arc::new(Renderer::new(scene, Arc::new(Sway), opts).unwrap())
}

fn fnv(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

#[test]
fn tiles_are_identical_however_rendered() {
    let r = busy_renderer(5);
    // Whole frame on a 3-thread pool.
    let full = {
        let f = Frame::new(r.clone(), 42);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        pool.install(|| f.rgb8())
    };
    // Tiles one by one in a scrambled order, single thread.
    let f2 = Frame::new(r.clone(), 42);
    let order = [
        5usize, 0, 17, 3, 11, 8, 1, 19, 2, 14, 7, 4, 6, 9, 10, 12, 13, 15, 16, 18, 20, 21, 22, 23,
        24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39,
    ];
    let tx = 160usize.div_ceil(32);
    for &i in order.iter().filter(|&&i| i < tx * 4) {
        let _ = f2.tile_rgb(i % tx, i / tx);
    }
    let scrambled = f2.rgb8();
    assert_eq!(fnv(full.as_raw()), fnv(scrambled.as_raw()));
    // One tile alone in a fresh frame, through the grey crop too.
    let f3 = Frame::new(r.clone(), 42);
    let alone = f3.tile_rgb(4, 2).to_vec();
    assert_eq!(f3.tiles_rendered(), 1);
    // The renderer's totals: two whole frames of 5 x 4 tiles and the one tile; reading a
    // cached tile again renders nothing.
    let _ = f3.tile_rgb(4, 2);
    let _ = f3.crop(130, 70, 2, 2);
    let n = r.rendered();
    assert_eq!(n.tiles, 2 * 20 + 1);
    assert_eq!(n.tile_instants, n.tiles * u64::from(f3.time_samples()));
    let mut from_full = Vec::new();
    for y in 64..96 {
        for x in 128..160 {
            from_full.extend_from_slice(&full.get_pixel(x, y).0);
        }
    }
    assert_eq!(fnv(&alone), fnv(&from_full));
    let g = f3.crop(130, 70, 8, 8);
    let p = full.get_pixel(133, 72).0;
    assert_eq!(g.get(3, 2), shaketrack::render::rgb2gray(p));
    // Crops render their missing tiles as regions: a window over 4 x 3 tiles (one region),
    // then one that overlaps it (the missing tiles of each tile row as runs), then the rest.
    let f4 = Frame::new(r.clone(), 42);
    let before = r.rendered().tiles;
    let a = f4.crop_rgb(20, 10, 100, 60);
    assert_eq!(f4.tiles_rendered(), 12);
    assert_eq!(r.rendered().tiles - before, 12);
    let b = f4.crop_rgb(90, 40, 60, 80);
    assert_eq!(f4.tiles_rendered(), 12 + 5);
    for (x0, y0, w, crop) in [(20usize, 10usize, 100usize, &a), (90, 40, 60, &b)] {
        for (i, px) in crop.iter().enumerate() {
            let (x, y) = (x0 + i % w, y0 + i / w);
            assert_eq!(
                *px,
                full.get_pixel(x as u32, y as u32).0,
                "pixel ({x}, {y})"
            );
        }
    }
    assert_eq!(fnv(f4.rgb8().as_raw()), fnv(full.as_raw()));
    assert_eq!(r.rendered().tiles - before, 20);
    // Another frame or another seed gives other bytes; the same seed on a new renderer the same.
    let other = Frame::new(r.clone(), 43).rgb8();
    assert_ne!(fnv(other.as_raw()), fnv(full.as_raw()));
    let same = Frame::new(busy_renderer(5), 42).rgb8();
    assert_eq!(fnv(same.as_raw()), fnv(full.as_raw()));
    let reseeded = Frame::new(busy_renderer(6), 42).rgb8();
    assert_ne!(fnv(reseeded.as_raw()), fnv(full.as_raw()));
}

#[test]
fn pixels_read_counts_the_union_of_the_reads() {
    let r = busy_renderer(7);
    let f = Frame::new(r.clone(), 3);
    let _ = f.crop_rgb(20, 10, 100, 60);
    assert_eq!(f.pixels_read(), 100 * 60);
    // Overlapping the first in x 90..120, y 40..70.
    let _ = f.crop_rgb(90, 40, 60, 80);
    assert_eq!(f.pixels_read(), 6000 + 4800 - 30 * 30);
    // Outside the frame the border is replicated: the window reads x 0..5 of row 0.
    let _ = f.crop(-5, -3, 10, 4);
    assert_eq!(f.pixels_read(), 9900 + 5);
    // Pixels read again count once; the far corner is new.
    let _ = f.crop_rgb(20, 10, 100, 60);
    let _ = f.pixel(0, 0);
    let _ = f.pixel(159, 127);
    assert_eq!(f.pixels_read(), 9906);
    // The renderer counts a frame's reads when the frame is dropped.
    assert_eq!(r.rendered().pixels_read, 0);
    drop(f);
    assert_eq!(r.rendered().pixels_read, 9906);
    // A whole frame reads every pixel; windows read from several threads count their union.
    let _ = Frame::new(r.clone(), 4).rgb8();
    assert_eq!(r.rendered().pixels_read, 9906 + 160 * 128);
    let g = Frame::new(r.clone(), 5);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    pool.install(|| {
        use rayon::prelude::*;
        (0..40).into_par_iter().for_each(|i| {
            let _ = g.crop_rgb(3 * i, 2 * i, 17, 9);
        });
    });
    // Window i covers x 3i..3i+17, y 2i..2i+9: rows y hold the union of the windows with
    // 2i <= y < 2i + 9, counted here by brute force.
    let mut union = 0;
    for y in 0..128isize {
        for x in 0..160isize {
            if (0..40isize)
                .any(|i| (3 * i..3 * i + 17).contains(&x) && (2 * i..2 * i + 9).contains(&y))
            {
                union += 1;
            }
        }
    }
    assert_eq!(g.pixels_read(), union);
}

/// The roof moving at constant velocity along X.
struct Glide {
    v: f64,
    camera: Pose,
}
impl SceneMotion for Glide {
    fn camera_from_world(&self, _t: f64) -> Pose {
        self.camera
    }
    fn world_from_roof(&self, t: f64) -> Pose {
        Pose::new(
            nalgebra::Rotation3::identity(),
            Vector3::new(self.v * t, 0.0, 0.0),
        )
    }
}

#[test]
fn rolling_shutter_and_motion_blur_put_the_target_where_its_row_saw_it() {
    // A ring on a roof 25 m below a nadir camera, gliding at 1 m/s: with a rolling shutter the
    // rows the target covers are read `row · readout / H` late, so its image is sheared and its
    // centroid sits where the target was at the exposure midpoint of the centroid's row.
    let rings: Arc<dyn TargetPattern> = Arc::new(Rings {
        side: 0.2,
        square: BLACK,
        discs: vec![(0.1, WHITE), (0.2 / 3.0, BLACK), (0.1 / 3.0, WHITE)],
    });
    let z_roof = RANGE - 25.0;
    let mut scene = scene_with(rings, [0.0, 0.0], 0.0);
    scene.targets[0].mount = Mount::Roof;
    scene.roof = Some(shaketrack::render::Roof {
        z_m: z_roof,
        centre: [0.0, 0.0],
        size_m: [4.0, 4.0],
        yaw: 0.0,
        texture: SurfaceTexture::flat(BLACK),
    });
    let v = 1.0;
    let frame = 3u64;
    for rolling in [false, true] {
        let mut opts = RenderOptions::ideal();
        opts.psf = shaketrack::render::Psf::default();
        opts.motion_blur = true;
        opts.rolling_shutter = rolling;
        opts.time_samples = 16;
        let r = Renderer::new(
            scene.clone(),
            Arc::new(Glide {
                v,
                camera: nadir_pose(),
            }),
            opts,
        )
        .unwrap();
        let n = r.time_samples_for_frame(frame);
        assert!(n > 1, "the glide must need several instants");
        let (x0, y0, w) = (30i64, 44i64, 70usize);
        let irr = r.sensor_irradiance(frame, n, x0, y0, w, 40);
        let vals: Vec<f64> = irr.iter().map(|p| f64::from(p[0])).collect();
        let (cx, cy) = signed_centroid(&vals, w, 40, x0 as f64, y0 as f64, BLACK[0]);
        // Truth: the centre at the exposure midpoint of row cy (pinhole, fronto-parallel roof).
        let t = opts.row_start_time(frame, cy, 128) + 0.5 * opts.exposure_time_s;
        let cam = small_camera(128);
        let expect_x = cam.cx + FX * v * t / 25.0;
        assert!(
            (cx - expect_x).abs() < 2e-3,
            "rolling {rolling}: centroid x {cx}, expected {expect_x}"
        );
    }
}

#[test]
fn a_mesh_in_front_of_the_ground_wins() {
    use glam::DVec3;
    // A horizontal two-triangle quad 5 m above the ground covering world X < 0 (image left).
    let quad = vec![
        [
            DVec3::new(-5.0, -5.0, 5.0),
            DVec3::new(0.0, -5.0, 5.0),
            DVec3::new(0.0, 5.0, 5.0),
        ],
        [
            DVec3::new(-5.0, -5.0, 5.0),
            DVec3::new(0.0, 5.0, 5.0),
            DVec3::new(-5.0, 5.0, 5.0),
        ],
    ];
    let mut scene = scene_with(
        Arc::new(Checker {
            n: 2,
            side: 0.01,
            dark: BLACK,
            light: WHITE,
            dark_parity: 0,
        }),
        [3.0, 3.0],
        0.0,
    );
    scene.meshes.push(shaketrack::render::Mesh::new(
        "slab",
        quad,
        [0.5, 0.25, 0.125],
    ));
    let motion = Arc::new(StaticMotion {
        camera_from_world: nadir_pose(),
        world_from_roof: Pose::identity(),
    });
    let r = Renderer::new(scene, motion, RenderOptions::ideal()).unwrap();
    let img = r.sensor_irradiance(0, 1, 0, 60, 128, 8);
    // The slab's edge X = 0 projects to x = cx = 63.5, the boundary between pixels 63 and 64.
    for y in 0..8 {
        for x in 0..128 {
            let p = img[y * 128 + x];
            let expect = if x <= 63 {
                [0.5f32, 0.25, 0.125]
            } else {
                [BLACK[0] as f32; 3]
            };
            for c in 0..3 {
                assert!(
                    (p[c] - expect[c]).abs() < 1e-6,
                    "pixel ({x}, {y}) channel {c}: {} vs {}",
                    p[c],
                    expect[c]
                );
            }
        }
    }
}
