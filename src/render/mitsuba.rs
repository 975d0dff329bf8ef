//! Export of a scene to the JSON description that `render/export_mitsuba.py` turns into a
//! Mitsuba 3 scene (the cross-check renderer).
//!
//! What is exported: the camera (K, pose, image size, a film crop), the plane surfaces as
//! rectangles at their mean albedo (placed 2 mm below the targets, as in the shared fixtures, so
//! targets lie exactly at their planes' heights), every target as a rectangle carrying a 16-bit
//! linear texture whose texels are the pattern's exact coverage of each texel square, and the sun
//! as a directional emitter of irradiance `π / to_sun.z` (a sun-lit horizontal diffuse surface then
//! has radiance equal to its albedo). Procedural textures, the sky term, meshes and the sensor
//! are not exported: the cross-check is of geometry, patterns and pixel integration. The
//! building's walls (vertical, from the ground to the roof's corners at the exported instant)
//! and each solid tower's (a target's pad) are exported as rectangles too, so that Mitsuba's
//! shadows are cast by the same solids as ours; the camera never sees them from above the
//! roof. Mitsuba's directional sun is a point: compare with a scene whose
//! `sun_angular_radius_rad` is 0, or only outside the shadows' penumbrae.
//!
//! Texture rows run with the target's local +y (row 0 at y = -h), columns with +x.

use std::path::{Path, PathBuf};

use serde_json::json;

use super::RenderError;
use super::pattern::TargetPattern;
use super::scene::{Mount, RenderScene};
use crate::geometry::{Point2, Pose};

fn io_err(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// A 4 x 4 row-major matrix of `world_from_rest · T(centre, z) · Rz(yaw) · S(hx, hy, 1)`.
fn rect_to_world(
    rest: &Pose,
    centre: [f64; 2],
    z: f64,
    yaw: f64,
    hx: f64,
    hy: f64,
) -> Vec<Vec<f64>> {
    let (c, s) = (yaw.cos(), yaw.sin());
    let r = rest.rotation.matrix();
    let local = nalgebra::Matrix4::new(
        c * hx,
        -s * hy,
        0.0,
        centre[0],
        s * hx,
        c * hy,
        0.0,
        centre[1],
        0.0,
        0.0,
        1.0,
        z,
        0.0,
        0.0,
        0.0,
        1.0,
    );
    let mut w = nalgebra::Matrix4::identity();
    w.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    w.fixed_view_mut::<3, 1>(0, 3).copy_from(&rest.translation);
    let m = w * local;
    (0..4)
        .map(|i| (0..4).map(|j| m[(i, j)]).collect())
        .collect()
}

/// Rasterises a pattern's exact coverage into a `n x n` linear RGB texture (texel = exact mean
/// over its square; background share painted with `background`).
pub fn pattern_texture(pattern: &dyn TargetPattern, n: u32, background: [f64; 3]) -> Vec<[f32; 3]> {
    let h = pattern.half_extent_m();
    let t = 2.0 * h / f64::from(n);
    let mut out = Vec::with_capacity((n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            let x0 = -h + f64::from(i) * t;
            let y0 = -h + f64::from(j) * t;
            let poly = [
                Point2::new(x0, y0),
                Point2::new(x0 + t, y0),
                Point2::new(x0 + t, y0 + t),
                Point2::new(x0, y0 + t),
            ];
            let c = pattern.coverage(&poly);
            out.push(std::array::from_fn(|k| {
                (c.covered_rgb[k] + c.uncovered * background[k]) as f32
            }));
        }
    }
    out
}

/// Writes `dir/scene.json` and `dir/textures/<target>.png` for a Mitsuba render of the crop
/// `[x0, y0, w, h]` (OpenCV pixel indices of the top-left pixel and the size) of `scene` seen from
/// `camera_from_world` with the roof at `world_from_roof`, at `spp` samples per pixel. Returns the
/// JSON path.
pub fn export_scene(
    scene: &RenderScene,
    camera_from_world: &Pose,
    world_from_roof: &Pose,
    crop: [u32; 4],
    spp: u32,
    texture_px: u32,
    dir: &Path,
) -> Result<PathBuf, RenderError> {
    let tex_dir = dir.join("textures");
    std::fs::create_dir_all(&tex_dir).map_err(|e| io_err(&tex_dir, e))?;
    let cam = &scene.camera;
    let r = camera_from_world.rotation.matrix();
    let t = camera_from_world.translation;
    const BELOW: f64 = 0.002;
    let ident = Pose::identity();
    let mut planes = vec![json!({
        "name": "ground",
        "albedo": scene.ground.texture.base_rgb,
        "to_world": rect_to_world(&ident, [camera_from_world.centre().x, camera_from_world.centre().y],
            scene.ground.z_m - BELOW, 0.0, 500.0, 500.0),
    })];
    if let Some(roof) = &scene.roof {
        planes.push(json!({
            "name": "roof",
            "albedo": roof.texture.base_rgb,
            "to_world": rect_to_world(world_from_roof, roof.centre, roof.z_m - BELOW, roof.yaw,
                0.5 * roof.size_m[0], 0.5 * roof.size_m[1]),
        }));
    }
    for (k, tw) in scene.towers.iter().enumerate() {
        planes.push(json!({
            "name": format!("tower{k}"),
            "albedo": tw.texture.base_rgb,
            "to_world": rect_to_world(&ident, tw.centre, tw.z_m - BELOW, tw.yaw,
                0.5 * tw.size_m[0], 0.5 * tw.size_m[1]),
        }));
    }
    // Walls under the roof at its exported pose, and under every solid tower.
    let mut walls = Vec::new();
    let z_floor = scene.ground.z_m - BELOW;
    let mut add_walls = |name: &str, corners: [[f64; 3]; 4]| {
        for i in 0..4 {
            let (a, b) = (corners[i], corners[(i + 1) % 4]);
            let z_top = 0.5 * (a[2] + b[2]);
            let (mx, my, mz) = (
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (z_top + z_floor),
            );
            let (ux, uy) = (0.5 * (b[0] - a[0]), 0.5 * (b[1] - a[1]));
            let hz = 0.5 * (z_top - z_floor);
            // Columns: the edge's half vector, the vertical half vector, the unit normal.
            let l = (ux * ux + uy * uy).sqrt().max(1e-12);
            let (nx, ny) = (uy / l, -ux / l);
            walls.push(json!({
                "name": format!("{name}_wall{i}"),
                "albedo": scene.ground.texture.base_rgb,
                "to_world": [[ux, 0.0, nx, mx], [uy, 0.0, ny, my], [0.0, hz, 0.0, mz], [0.0, 0.0, 0.0, 1.0]],
            }));
        }
    };
    let rect_corners = |rest: &Pose, c: [f64; 2], z: f64, yaw: f64, size: [f64; 2]| {
        let (co, si) = (yaw.cos(), yaw.sin());
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(sx, sy)| {
            let (lx, ly) = (0.5 * size[0] * sx, 0.5 * size[1] * sy);
            let p = rest.transform_point(&crate::geometry::Point3::new(
                c[0] + co * lx - si * ly,
                c[1] + si * lx + co * ly,
                z,
            ));
            [p.x, p.y, p.z]
        })
    };
    if let Some(roof) = &scene.roof {
        add_walls(
            "roof",
            rect_corners(
                world_from_roof,
                roof.centre,
                roof.z_m - BELOW,
                roof.yaw,
                roof.size_m,
            ),
        );
    }
    for (k, tw) in scene.towers.iter().enumerate() {
        if tw.solid && tw.z_m > scene.ground.z_m {
            add_walls(
                &format!("tower{k}"),
                rect_corners(&ident, tw.centre, tw.z_m - BELOW, tw.yaw, tw.size_m),
            );
        }
    }
    let mut targets = Vec::new();
    for tg in &scene.targets {
        let (rest, z, bg) = match tg.mount {
            Mount::Ground => (ident, scene.ground.z_m, scene.ground.texture.base_rgb),
            Mount::Roof => {
                let roof = scene
                    .roof
                    .as_ref()
                    .ok_or_else(|| RenderError::InvalidOptions {
                        reason: format!("target {} is on the roof but there is none", tg.id),
                    })?;
                (*world_from_roof, roof.z_m, roof.texture.base_rgb)
            }
            Mount::Tower(k) => (ident, scene.towers[k].z_m, scene.towers[k].texture.base_rgb),
        };
        let h = tg.pattern.half_extent_m();
        let texels = pattern_texture(tg.pattern.as_ref(), texture_px, bg);
        let file = format!("textures/{}.png", tg.id);
        super::output::write_png16(&dir.join(&file), texture_px, texture_px, &texels)?;
        targets.push(json!({
            "id": tg.id,
            "texture": file,
            "to_world": rect_to_world(&rest, tg.centre, z, tg.yaw, h, h),
        }));
    }
    let s = scene.light.to_sun;
    let doc = json!({
        "description": "shaketrack scene for a Mitsuba 3 cross-check (render/export_mitsuba.py)",
        "camera": {
            "fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy,
            "width": cam.width, "height": cam.height,
            "R": [[r[(0,0)], r[(0,1)], r[(0,2)]], [r[(1,0)], r[(1,1)], r[(1,2)]], [r[(2,0)], r[(2,1)], r[(2,2)]]],
            "t": [t.x, t.y, t.z],
            "centre": [camera_from_world.centre().x, camera_from_world.centre().y, camera_from_world.centre().z],
        },
        "crop": { "x0": crop[0], "y0": crop[1], "width": crop[2], "height": crop[3] },
        "spp": spp,
        "sun": { "to_sun": s, "irradiance": std::f64::consts::PI / s[2] },
        "planes": planes,
        "walls": walls,
        "targets": targets,
        "roof_pose": { "R": (0..3).map(|i| (0..3).map(|j| world_from_roof.rotation.matrix()[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                        "t": [world_from_roof.translation.x, world_from_roof.translation.y, world_from_roof.translation.z] },
    });
    let path = dir.join("scene.json");
    let text = serde_json::to_string_pretty(&doc).map_err(|e| io_err(&path, e))?;
    std::fs::write(&path, text).map_err(|e| io_err(&path, e))?;
    Ok(path)
}
