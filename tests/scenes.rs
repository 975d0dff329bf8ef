//! Scene files: every file under `scenes/` loads and builds; malformed scenes give errors naming
//! file, line and key; the CD Phase II layout as the nominal camera sees it matches the article.
//! The three scenes whose records may not be copied (MID 13, 15, 16) load with `SHAKETRACK_SHARED`
//! set (`tests/data_support`).

#[path = "data_support/mod.rs"]
mod data;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use shaketrack::scene::spec::Axis;
use shaketrack::scene::{Mount, Preset, Scene, SceneError};

const SCENES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes");

fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            // Study files (not scenes) are checked by tests/study.rs.
            if path.file_name().is_some_and(|n| n == "studies") {
                continue;
            }
            toml_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
}

#[test]
fn every_scene_file_loads_and_builds() {
    let mut files = Vec::new();
    toml_files(Path::new(SCENES), &mut files);
    files.sort();
    assert!(files.len() >= 11, "found only {files:?}");
    for (f, scene) in data::load_scenes(&files) {
        assert!(!scene.targets.is_empty(), "{}", f.display());
    }
}

fn layout() -> Scene {
    Scene::load(format!("{SCENES}/cd-phase2/layout.toml")).unwrap()
}

#[test]
fn cd_phase2_layout_counts() {
    let s = layout();
    let mut per_type: BTreeMap<Preset, usize> = BTreeMap::new();
    let mut per_mount: BTreeMap<Mount, usize> = BTreeMap::new();
    for t in &s.targets {
        *per_type.entry(t.preset.unwrap()).or_default() += 1;
        *per_mount.entry(t.mount).or_default() += 1;
    }
    let expect = [
        (Preset::A, 3),
        (Preset::B, 5),
        (Preset::C, 2),
        (Preset::Type1, 4),
        (Preset::Type2, 5),
        (Preset::Type3, 7),
        (Preset::Type3R, 4),
        (Preset::Type3M, 2),
        (Preset::Type3S, 2),
        (Preset::Type4, 4),
    ];
    for (p, n) in expect {
        assert_eq!(per_type.get(&p).copied().unwrap_or(0), n, "{p}");
    }
    assert_eq!(per_mount[&Mount::Ground], 8);
    assert_eq!(per_mount[&Mount::Tower], 2);
    assert_eq!(per_mount[&Mount::Roof], 28);
    let regions: Vec<u32> = s.regions.iter().map(|r| r.id).collect();
    assert_eq!(regions, vec![1, 2, 3, 4, 5]);
    for t in s.targets.iter().filter(|t| t.mount == Mount::Roof) {
        assert!((t.centre_in_world.z - 20.73).abs() < 1e-12);
        assert!(t.region.is_some());
    }
    // Region 1 holds the target nearest the plan centre; region 2 is the north-east corner.
    let r2 = s.regions.iter().find(|r| r.id == 2).unwrap();
    assert!(r2.x_m[0] > 0.0 && r2.y_m[0] > 0.0);
    let channels: Vec<&str> = s
        .accelerometers
        .iter()
        .map(|a| a.channel.as_str())
        .collect();
    for ch in [
        "C048", "C050", "121", "122", "S433", "702", "S436", "C047", "127", "123", "124",
    ] {
        assert!(channels.contains(&ch), "{ch}");
    }
    assert_eq!(s.accelerometers.len(), 11);
    assert!(s.accelerometers.iter().all(|a| a.sample_rate_hz == 256.0));
}

#[test]
fn nominal_view_matches_the_article() {
    let s = layout();
    // fx of the P1 from its data sheet.
    assert!((s.camera.camera.fx - 35.0 * 3840.0 / 35.9).abs() < 1e-9);
    let v = s.view_summary();
    assert_eq!(v.targets.len(), 38);
    for t in &v.targets {
        for c in &t.corners_px {
            assert!(
                c.x >= -0.5 && c.y >= -0.5 && c.x <= 3839.5 && c.y <= 2159.5,
                "{} at {c:?}",
                t.id
            );
        }
        let (lo, hi) = match t.mount {
            Mount::Roof => (0.008, 0.0105),
            Mount::Ground => (0.014, 0.016),
            Mount::Tower => (0.0095, 0.011),
        };
        assert!(
            t.gsd_m_per_px >= lo && t.gsd_m_per_px <= hi,
            "{} {:?}: {} m/px",
            t.id,
            t.mount,
            t.gsd_m_per_px
        );
    }
    // Nadir pinhole: GSD is depth / f exactly on every plane.
    let f = s.camera.camera.fx;
    let roof = v.gsd.iter().find(|g| g.mount == Mount::Roof).unwrap();
    assert!((roof.min_m_per_px - (55.0 - 20.73) / f).abs() < 1e-9);
    assert!((roof.max_m_per_px - (55.0 - 20.73) / f).abs() < 1e-9);
    let ground = v.gsd.iter().find(|g| g.mount == Mount::Ground).unwrap();
    assert!((ground.min_m_per_px - 55.0 / f).abs() < 1e-9);
    // Footprint on the ground: 3840 x 2160 px of 14.69 mm, about 56 x 32 m.
    let fp = v.ground_footprint.unwrap();
    assert!((fp.width_x_m - 3840.0 * 55.0 / f).abs() < 1e-6);
    assert!((fp.width_y_m - 2160.0 * 55.0 / f).abs() < 1e-6);
}

#[test]
fn tests_of_table1_and_table5() {
    // (MID, PIA x, y, z, Table 5 X sensors for regions 2, 3, 5).
    let table = [
        (7, [0.38, 0.52, 0.45], ["121", "702", "123"]),
        (8, [0.59, 0.83, 0.73], ["S433", "702", "S433"]),
        (12, [0.38, 0.41, 0.75], ["121", "702", "123"]),
        (13, [0.42, 0.34, 0.0], ["121", "702", "123"]),
        (14, [0.58, 0.40, 0.30], ["121", "S433", "123"]),
        (15, [0.59, 0.63, 1.16], ["S433", "S433", "S433"]),
        (16, [0.64, 0.52, 0.0], ["121", "S433", "123"]),
        (17, [0.79, 0.55, 0.45], ["121", "S433", "123"]),
        (18, [0.65, 0.92, 0.75], ["S433", "S433", "123"]),
    ];
    let g = 9.806_65;
    let path = |mid: u32| PathBuf::from(format!("{SCENES}/cd-phase2/mid{mid:02}.toml"));
    let scenes = data::load_scenes(&table.map(|(mid, _, _)| path(mid)));
    for (mid, pia, xs) in table {
        let Some((_, s)) = scenes.iter().find(|(p, _)| *p == path(mid)) else {
            continue;
        };
        assert_eq!(s.targets.len(), 38, "MID {mid}");
        for axis in [Axis::X, Axis::Y, Axis::Z] {
            let c = &s.ground_motion.components[axis.index()];
            let want = pia[axis.index()];
            if want == 0.0 {
                assert!(c.is_none(), "MID {mid} {axis:?}");
            } else {
                let got = c.as_ref().unwrap().pia.unwrap();
                assert!((got - want * g).abs() < 1e-12, "MID {mid} {axis:?}");
            }
        }
        // The layout limits the vertical stroke (LHPOST6's vertical actuators), nothing else.
        assert_eq!(s.ground_motion.stroke_limit_m, [None, None, Some(0.127)]);
        let plan = &s.ground_motion.comparison;
        assert_eq!(plan.len(), 5);
        for (region, x) in [(2, xs[0]), (3, xs[1]), (5, xs[2])] {
            assert_eq!(
                plan.iter().find(|c| c.region == region).unwrap().x,
                x,
                "MID {mid}"
            );
        }
        assert_eq!(plan.iter().find(|c| c.region == 1).unwrap().x, "C048");
        assert_eq!(plan.iter().find(|c| c.region == 4).unwrap().y, "127");
    }
}

/// Writes a scene into a temporary folder next to a copy of the layout and loads it.
fn load_text(scene: &str) -> Result<Scene, SceneError> {
    let dir = tempfile::tempdir().unwrap();
    let layout = std::fs::read_to_string(format!("{SCENES}/cd-phase2/layout.toml")).unwrap();
    std::fs::write(dir.path().join("layout.toml"), layout).unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, scene).unwrap();
    Scene::load(&path)
}

fn expect_parse(scene: &str, line: usize, key: &str) -> String {
    match load_text(scene) {
        Err(e @ SceneError::Parse { .. }) => {
            let SceneError::Parse {
                location, key: k, ..
            } = &e
            else {
                unreachable!()
            };
            assert!(location.file.ends_with("bad.toml"), "{e}");
            assert_eq!(location.line, line, "{e}");
            assert_eq!(k, key, "{e}");
            e.to_string()
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

fn expect_invalid(scene: &str, file: &str, line: usize, subject: &str) -> String {
    match load_text(scene) {
        Err(e @ SceneError::Invalid { .. }) => {
            let SceneError::Invalid {
                location,
                subject: s,
                ..
            } = &e
            else {
                unreachable!()
            };
            assert!(location.file.ends_with(file), "{e}");
            assert_eq!(location.line, line, "{e}");
            assert_eq!(s, subject, "{e}");
            e.to_string()
        }
        other => panic!("expected an invalid-scene error, got {other:?}"),
    }
}

#[test]
fn unknown_key_names_file_line_and_key() {
    let msg = expect_parse(
        "extends = \"layout.toml\"\n\n[camera]\nframe_rate_hz = 30.0\nshutter_angle = 180\n",
        5,
        "camera.shutter_angle",
    );
    assert!(msg.contains("unknown field"), "{msg}");
}

#[test]
fn wrong_type_names_file_line_and_key() {
    let msg = expect_parse(
        "extends = \"layout.toml\"\nseed = 3\n[uav]\nyaw_deg = \"north\"\n",
        4,
        "uav.yaw_deg",
    );
    assert!(msg.contains("bad.toml:4"), "{msg}");
}

#[test]
fn wrong_type_in_an_array_of_tables() {
    let scene = "extends = \"layout.toml\"\n[[towers]]\nid = \"T1\"\nposition_m = [-16.0, -7.0]\nheight_m = \"tall\"\n";
    expect_parse(scene, 5, "towers[0].height_m");
}

#[test]
fn syntax_error_names_the_line() {
    let msg = expect_parse("seed = 1\nname = \"x\nduration_s = 3\n", 2, "");
    assert!(msg.contains("bad.toml:2"), "{msg}");
    // No key to name: no empty `` before the parser's message.
    assert!(!msg.contains("``"), "{msg}");
}

const ROOF_TARGET: &str =
    "\n[[targets]]\nid = \"extra\"\ntype = \"3\"\nmount = \"roof\"\nposition_m = [0.0, -1.0]\n";

fn with_layout_targets(extra: &str) -> String {
    // Arrays replace the base's: restate the layout's targets and add one.
    let layout = std::fs::read_to_string(format!("{SCENES}/cd-phase2/layout.toml")).unwrap();
    let targets_start = layout.find("[[targets]]").unwrap();
    let regions_start = layout.find("[[regions]]").unwrap();
    format!(
        "extends = \"layout.toml\"\n{}{}",
        &layout[targets_start..regions_start],
        extra
    )
}

fn line_of(text: &str, needle: &str) -> usize {
    text[..text.rfind(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn a_valid_extra_target_is_accepted() {
    let s = load_text(&with_layout_targets(ROOF_TARGET)).unwrap();
    let t = s.target("extra").unwrap();
    assert_eq!(t.region, Some(1));
    assert_eq!(s.targets.len(), 39);
}

#[test]
fn unknown_preset_is_an_error_at_its_line() {
    let text = with_layout_targets(&ROOF_TARGET.replace("\"3\"", "\"3_X\""));
    let line = line_of(&text, "type = \"3_X\"");
    let msg = expect_invalid(&text, "bad.toml", line, "target extra");
    assert!(msg.contains("unknown target type `3_X`"), "{msg}");
}

#[test]
fn duplicate_id_is_an_error() {
    let text = with_layout_targets(&ROOF_TARGET.replace("extra", "r1-t3"));
    let line = line_of(&text, "id = \"r1-t3\"");
    let msg = expect_invalid(&text, "bad.toml", line, "target r1-t3");
    assert!(msg.contains("duplicate"), "{msg}");
}

#[test]
fn target_out_of_view_is_an_error() {
    let extra =
        "\n[[targets]]\nid = \"far\"\ntype = \"B\"\nmount = \"ground\"\nposition_m = [29.0, 0.0]\n";
    let text = with_layout_targets(extra);
    let line = line_of(&text, "[[targets]]\nid = \"far\"");
    let msg = expect_invalid(&text, "bad.toml", line, "target far");
    assert!(msg.contains("outside the nominal camera"), "{msg}");
}

#[test]
fn roof_target_off_the_roof_is_an_error() {
    let text = with_layout_targets(&ROOF_TARGET.replace("[0.0, -1.0]", "[5.2, 0.0]"));
    let line = line_of(&text, "position_m = [5.2, 0.0]");
    let msg = expect_invalid(&text, "bad.toml", line, "target extra");
    assert!(msg.contains("roof plan"), "{msg}");
}

#[test]
fn hidden_and_crowded_targets_are_errors() {
    // Just outside the building's plan on the ground: the roof hides it from above.
    let hidden =
        "\n[[targets]]\nid = \"hid\"\ntype = \"B\"\nmount = \"ground\"\nposition_m = [6.5, 0.0]\n";
    let msg = load_text(&with_layout_targets(hidden))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("hidden"), "{msg}");
    // Beyond tower T2 (top 16.5 m at (16.5, 7.5)) as seen from the camera: the tower's box
    // hides it (the layout's A2 stood here before the check existed).
    let behind_tower =
        "\n[[targets]]\nid = \"bt\"\ntype = \"B\"\nmount = \"ground\"\nposition_m = [23.5, 11.0]\n";
    let text = with_layout_targets(behind_tower);
    let line = line_of(&text, "[[targets]]\nid = \"bt\"");
    let msg = expect_invalid(&text, "bad.toml", line, "target bt");
    assert!(
        msg.contains("hidden from the nominal camera by tower T2"),
        "{msg}"
    );
    // 20 cm from another roof target: inside its ROI.
    let crowded = ROOF_TARGET.replace("[0.0, -1.0]", "[0.0, 0.6]");
    let msg = load_text(&with_layout_targets(&crowded))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("ROI reaches"), "{msg}");
}

#[test]
fn render_and_output_values_are_checked() {
    let msg = expect_invalid(
        "extends = \"layout.toml\"\n[output]\nframe_stride = 0\n",
        "bad.toml",
        3,
        "output.frame_stride",
    );
    assert!(msg.contains("at least 1"), "{msg}");
    let msg = expect_invalid(
        "extends = \"layout.toml\"\n[render]\ntile_size_px = 40\n",
        "bad.toml",
        2,
        "render.tile_size_px",
    );
    assert!(msg.contains("multiple of 16"), "{msg}");
    let msg = expect_parse(
        "extends = \"layout.toml\"\n[render]\nvignetting = true\n",
        3,
        "render.vignetting",
    );
    assert!(msg.contains("string") || msg.contains("variant"), "{msg}");
    let msg = expect_invalid(
        "extends = \"layout.toml\"\n[render]\nsun_angular_diameter_deg = 9.0\n",
        "bad.toml",
        2,
        "render.sun_angular_diameter_deg",
    );
    assert!(msg.contains("0.533"), "{msg}");
}

#[test]
fn cast_shadows_follow_the_render_keys() {
    let s = load_text("extends = \"layout.toml\"\n").unwrap();
    let light = shaketrack::render::bridge::light(&s);
    assert!(light.cast_shadows);
    assert!((light.sun_angular_radius_rad.to_degrees() - 0.2666).abs() < 1e-9);
    let s = load_text(
        "extends = \"layout.toml\"\n[render]\ncast_shadows = false\nsun_angular_diameter_deg = 0.0\n",
    )
    .unwrap();
    let light = shaketrack::render::bridge::light(&s);
    assert!(!light.cast_shadows);
    assert_eq!(light.sun_angular_radius_rad, 0.0);
}

#[test]
fn sensor_in_no_region_is_an_error() {
    let text = "extends = \"layout.toml\"\n[[accelerometers]]\nchannel = \"X1\"\naxis = \"x\"\nposition_m = [0.0, 1.8]\n";
    let msg = expect_invalid(text, "bad.toml", 5, "accelerometer X1");
    assert!(msg.contains("no roof region"), "{msg}");
}

#[test]
fn layout_errors_name_the_layout_file() {
    // A scene overriding the building so that the layout's roof targets fall off the roof:
    // the error points at the target's line in layout.toml.
    let text = "extends = \"layout.toml\"\n[building]\nplan_m = [6.0, 6.0]\n";
    let err = load_text(text).unwrap_err();
    let loc = err.location().unwrap();
    assert!(loc.file.ends_with("layout.toml"), "{err}");
    assert!(err.to_string().contains("roof plan"), "{err}");
}

#[test]
fn comparison_plan_is_checked() {
    let text = "extends = \"layout.toml\"\n[ground_motion]\ncomparison = [\n  { region = 2, x = \"122\", y = \"122\" },\n]\n";
    let msg = expect_invalid(text, "bad.toml", 4, "ground_motion.comparison");
    assert!(msg.contains("measures y, not x"), "{msg}");
}

#[test]
fn stroke_limit_is_checked() {
    let text = "extends = \"layout.toml\"\n[ground_motion]\nstroke_limit_m = { z = -0.1 }\n";
    let msg = expect_invalid(text, "bad.toml", 3, "ground_motion.stroke_limit_m.z");
    assert!(msg.contains("must be positive"), "{msg}");
    let msg = expect_parse(
        "extends = \"layout.toml\"\n[ground_motion]\nstroke_limit_m = { w = 0.1 }\n",
        3,
        "ground_motion.stroke_limit_m.w",
    );
    assert!(msg.contains("unknown field"), "{msg}");
}

#[test]
fn scene_check_shows_a_vertical_synthetic_fitted_to_the_stroke() {
    // MID 7's vertical is a Boore synthetic; at seed 0 its 0.45 g would ask a stroke of about
    // 0.38 m, beyond the layout's 0.127 m, so the check reports a raised high-pass corner.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shaketrack"))
        .args([
            "scene",
            "check",
            &format!("{SCENES}/cd-phase2/mid07.toml"),
            "--seed",
            "0",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("seed 0"), "{stdout}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("table input"))
        .unwrap();
    let z: f64 = line
        .rsplit("Z ")
        .next()
        .and_then(|t| t.trim_end_matches(" m").parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(z <= 0.127 && z > 0.05, "{line}");
    let zl = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("Z: stroke limit"));
    let zl = zl.unwrap_or_else(|| panic!("{stdout}"));
    assert!(zl.contains("raised to fit the stroke"), "{zl}");
}

#[test]
fn extends_loop_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.toml"), "extends = \"b.toml\"\n").unwrap();
    std::fs::write(dir.path().join("b.toml"), "extends = \"a.toml\"\n").unwrap();
    let err = Scene::load(dir.path().join("a.toml")).unwrap_err();
    assert!(matches!(err, SceneError::Extends { .. }), "{err}");
}

#[test]
fn cli_checks_the_default_scene() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shaketrack"))
        .args(["scene", "check", &format!("{SCENES}/default.toml")])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("38 targets"), "{stdout}");
    assert!(stdout.contains("roof"), "{stdout}");
    assert!(stdout.contains("mm/px"), "{stdout}");
    // A broken file: non-zero exit and the file:line on stderr.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "seed = 1\nbogus = 2\n").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shaketrack"))
        .args(["scene", "check", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad.toml:2"), "{stderr}");
}

#[test]
fn minimal_scene_takes_the_article_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("minimal.toml");
    std::fs::write(
        &path,
        "[[targets]]\nid = \"g\"\ntype = \"A\"\nmount = \"ground\"\nposition_m = [12.0, 3.0]\n",
    )
    .unwrap();
    let s = Scene::load(&path).unwrap();
    assert_eq!(s.name, "minimal");
    assert_eq!(s.duration_s, 60.0);
    assert_eq!(s.camera.frame_rate_hz, 59.94);
    assert_eq!(
        (s.camera.camera.width, s.camera.camera.height),
        (3840, 2160)
    );
    assert!((s.camera.camera.fx - 35.0 * 3840.0 / 35.9).abs() < 1e-9);
    assert_eq!(s.building.height_m, 20.73);
    assert_eq!(s.building.plan_m, [10.52, 10.46]);
    assert_eq!(s.building.periods_s.x, 1.14);
    assert_eq!(s.building.periods_s.y, 0.95);
    assert_eq!(s.building.periods_s.torsion, 0.71);
    assert_eq!(
        s.uav.hover_point,
        shaketrack::geometry::Point3::new(0.0, 0.0, 55.0)
    );
    assert_eq!(s.survey.roi_size_px, 51);
    assert_eq!(s.survey.target_sigma_m, 0.003);
    // The target projects where a nadir pinhole puts it: u = cx + fx X / Z, v = cy - fy Y / Z.
    let v = s.target_view(&s.targets[0]).unwrap();
    let c = &s.camera.camera;
    assert!((v.centre_px.x - (c.cx + c.fx * 12.0 / 55.0)).abs() < 1e-9);
    assert!((v.centre_px.y - (c.cy - c.fy * 3.0 / 55.0)).abs() < 1e-9);
}

#[test]
fn inline_patterns_load_and_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("inline.toml");
    let good = r#"
[[targets]]
id = "board"
mount = "ground"
position_m = [12.0, 3.0]
pattern = { checkerboard = { rows = 4, cols = 5, tile_m = 0.06, dark = [0.05, 0.05, 0.3], first_tile_dark = false, margin_m = 0.02 } }

[[targets]]
id = "rings"
mount = "ground"
position_m = [-12.0, 3.0]
pattern = { rings = { square_m = 0.3, edges = [ { radius_m = 0.14, inside = "red" }, { radius_m = 0.07, inside = 0.5 } ] } }
"#;
    std::fs::write(&path, good).unwrap();
    let s = Scene::load(&path).unwrap();
    assert_eq!(s.targets[0].pattern.corner_lattice().len(), 30);
    let [w, h] = s.targets[0].pattern.outer_size_m();
    assert!((w - 0.34).abs() < 1e-12 && (h - 0.28).abs() < 1e-12);
    assert_eq!(s.targets[1].pattern.ring_radii(), vec![0.14, 0.07]);
    // Radii not decreasing: an error at the pattern's line naming the target.
    std::fs::write(&path, good.replace("radius_m = 0.07", "radius_m = 0.2")).unwrap();
    let err = Scene::load(&path).unwrap_err();
    let SceneError::Invalid {
        location, subject, ..
    } = &err
    else {
        panic!("{err}")
    };
    assert_eq!(
        (location.line, subject.as_str()),
        (12, "target rings"),
        "{err}"
    );
    // An unknown key inside the inline pattern is a parse error at its line.
    std::fs::write(
        &path,
        good.replace("tile_m = 0.06", "tile_m = 0.06, tiles = 3"),
    )
    .unwrap();
    let err = Scene::load(&path).unwrap_err();
    assert!(matches!(err, SceneError::Parse { .. }), "{err}");
    assert_eq!(err.location().unwrap().line, 6, "{err}");
    assert!(err.to_string().contains("tiles"), "{err}");
}

#[test]
fn defaulted_value_errors_point_at_the_scene_file() {
    // duration_s shorter than the default pre_event_s (8 s): the error names the scene file.
    let msg = expect_invalid(
        "extends = \"layout.toml\"\nduration_s = 5.0\n",
        "bad.toml",
        1,
        "pre_event_s",
    );
    assert!(msg.contains("duration_s = 5"), "{msg}");
}
