//! `shaketrack scene check FILE`.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use shaketrack::motion::building::STANDARD_GRAVITY;
use shaketrack::motion::input::InputOptions;
use shaketrack::motion::truth::Truth;
use shaketrack::scene::{Mount, Scene};

/// Loads and checks a scene, then prints the summary to stdout.
pub fn check(file: &Path, seed: Option<u64>) -> anyhow::Result<()> {
    let mut scene = Scene::load(file)?;
    if let Some(seed) = seed {
        scene.seed = seed;
    }
    // The platen's processed input (the records or synthetics, filtered, integrated and scaled
    // to the scene's PIA): its peak displacements are what the table would have to stroke.
    // What `run` checks before it simulates: the same function, the same message.
    shaketrack::pipeline::closed_loop::check_analysable(&scene)?;
    let truth = Truth::from_scene(&scene)?;
    let mut out = std::io::stdout().lock();
    write_summary(&scene, &mut out)?;
    let t = &truth.table;
    writeln!(
        out,
        "\ntable input (as the simulator plays it): peak acceleration X {:.3} Y {:.3} Z {:.3} g, peak displacement (stroke) X {:.3} Y {:.3} Z {:.3} m",
        t.peak_acc_m_s2[0] / STANDARD_GRAVITY,
        t.peak_acc_m_s2[1] / STANDARD_GRAVITY,
        t.peak_acc_m_s2[2] / STANDARD_GRAVITY,
        t.peak_stroke_m[0],
        t.peak_stroke_m[1],
        t.peak_stroke_m[2]
    )?;
    let limits = scene.ground_motion.stroke_limit_m;
    for (k, name) in ["X", "Y", "Z"].iter().enumerate() {
        if let Some(limit) = limits[k]
            && scene.ground_motion.components[k].is_some()
        {
            writeln!(
                out,
                "  {name}: stroke limit {limit:.3} m, high-passed at {:.3} Hz{}",
                t.highpass_hz[k],
                if t.highpass_hz[k] > InputOptions::default().highpass_hz {
                    " (raised to fit the stroke)"
                } else {
                    ""
                }
            )?;
        }
    }
    Ok(())
}

fn write_summary(s: &Scene, out: &mut impl Write) -> std::io::Result<()> {
    let cam = &s.camera.camera;
    let view = s.view_summary();
    writeln!(out, "scene {:?} ({}): OK", s.name, s.file.display())?;
    writeln!(
        out,
        "camera: {}x{} px, fx {:.1} fy {:.1} px, principal point ({:.2}, {:.2}), {:.2} fps, exposure {:.4} s, readout {:.4} s",
        cam.width,
        cam.height,
        cam.fx,
        cam.fy,
        cam.cx,
        cam.cy,
        s.camera.frame_rate_hz,
        s.camera.exposure_s,
        s.camera.rolling_shutter_readout_s
    )?;
    let h = s.uav.hover_point;
    writeln!(
        out,
        "uav: hover at ({:.2}, {:.2}, {:.2}) m, yaw {:.1} deg; {:.2} m above the roof plane Z0 = {:.2} m",
        h.x,
        h.y,
        h.z,
        s.uav.yaw_rad.to_degrees(),
        h.z - s.building.roof_z(),
        s.building.roof_z()
    )?;
    writeln!(
        out,
        "recording: {:.1} s ({} frames), {:.1} s before shaking, seed {}",
        s.duration_s,
        s.frame_count(),
        s.pre_event_s,
        s.seed
    )?;

    // Targets per type and mount.
    let mut counts: BTreeMap<(Mount, String), usize> = BTreeMap::new();
    for t in &s.targets {
        *counts.entry((t.mount, t.type_label())).or_default() += 1;
    }
    writeln!(out, "\n{} targets:", s.targets.len())?;
    for mount in [Mount::Ground, Mount::Tower, Mount::Roof] {
        let of: Vec<String> = counts
            .iter()
            .filter(|((m, _), _)| *m == mount)
            .map(|((_, label), n)| format!("{n} x {label}"))
            .collect();
        if !of.is_empty() {
            writeln!(out, "  {:<7} {}", mount.name(), of.join(", "))?;
        }
    }

    writeln!(out, "\nground sampling per mount (nominal camera):")?;
    for g in &view.gsd {
        writeln!(
            out,
            "  {:<7} {:>2} targets  {:.2}-{:.2} mm/px  sides {:.1}-{:.1} px",
            g.mount.name(),
            g.count,
            1e3 * g.min_m_per_px,
            1e3 * g.max_m_per_px,
            g.side_px[0],
            g.side_px[1]
        )?;
    }

    writeln!(out, "\nframe footprint:")?;
    for (label, fp) in [
        ("ground", &view.ground_footprint),
        ("roof", &view.roof_footprint),
    ] {
        match fp {
            Some(f) => writeln!(
                out,
                "  {label:<7} Z = {:>5.2} m: {:.2} x {:.2} m (X x Y), top-left corner at ({:.2}, {:.2})",
                f.z_m, f.width_x_m, f.width_y_m, f.corners[0].x, f.corners[0].y
            )?,
            None => writeln!(out, "  {label:<7} (a corner ray misses the plane)")?,
        }
    }

    writeln!(out, "\npixels per target:")?;
    writeln!(
        out,
        "  {:<9} {:<8} {:<7} {:>9} {:>9} {:>8} {:>9} {:>9}",
        "id", "type", "mount", "u [px]", "v [px]", "side px", "mm/px", "edge px"
    )?;
    for v in &view.targets {
        writeln!(
            out,
            "  {:<9} {:<8} {:<7} {:>9.1} {:>9.1} {:>8.1} {:>9.2} {:>9.0}",
            v.id,
            v.type_label.trim_start_matches("Type "),
            v.mount.name(),
            v.centre_px.x,
            v.centre_px.y,
            v.side_px,
            1e3 * v.gsd_m_per_px,
            v.edge_clearance_px
        )?;
    }

    if !s.regions.is_empty() {
        writeln!(out, "\nroof regions and sensors:")?;
        for r in &s.regions {
            let targets = s.targets.iter().filter(|t| t.region == Some(r.id)).count();
            let sensors: Vec<String> = s
                .accelerometers
                .iter()
                .filter(|a| a.region == r.id)
                .map(|a| format!("{} ({})", a.channel, a.axis.name()))
                .collect();
            let plan = s
                .ground_motion
                .comparison
                .iter()
                .find(|c| c.region == r.id)
                .map(|c| format!("; truth X {} Y {}", c.x, c.y))
                .unwrap_or_default();
            writeln!(
                out,
                "  region {} ({}): {} targets, sensors {}{}",
                r.id,
                r.description,
                targets,
                sensors.join(", "),
                plan
            )?;
        }
    }
    let gm = &s.ground_motion;
    if !gm.description.is_empty() || gm.components.iter().any(Option::is_some) {
        writeln!(out, "\nground motion: {}", gm.description)?;
        for (axis, c) in ["x", "y", "z"].iter().zip(&gm.components) {
            if let Some(c) = c {
                let src = match &c.source {
                    shaketrack::scene::MotionSource::Record {
                        path,
                        format,
                        channel,
                    } => {
                        format!("record {} ({format:?}, channel {channel})", path.display())
                    }
                    shaketrack::scene::MotionSource::Synthetic(sy) => format!(
                        "synthetic M{} at {} km, {} bar",
                        sy.magnitude, sy.distance_km, sy.stress_drop_bar
                    ),
                };
                let pia = c
                    .pia
                    .map(|a| format!(", PIA {:.2} g", a / 9.806_65))
                    .unwrap_or_default();
                writeln!(out, "  {axis}: {src}{pia}")?;
            }
        }
    }
    Ok(())
}
