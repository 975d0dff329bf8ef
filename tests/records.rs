//! Reads every ground-motion file and reproduces the peak accelerations printed in its header (and
//! listed in the shared README's table), and checks that malformed input is an error naming the
//! file and the line. The records that may be copied are committed (`scenes/records/`,
//! `tests/fixtures/ground_motions/`) and always read; the others, and the shared folder's
//! `format_samples/`, are read with `SHAKETRACK_SHARED` set (`tests/data_support`).

#[path = "data_support/mod.rs"]
mod data;

use data::{committed_record, committed_record_files, files_in};
use shaketrack::motion::records::{
    Format, G, RecordError, detect_format, parse_record, read_components, read_record,
};
use std::path::{Path, PathBuf};

/// What the tests below read from the shared folder, for the line they print when they skip.
const NOT_COPYABLE: &str = "records marked \"no\" in shared/ground_motions: 01 Arleta, 02 Ferndale \
     2022 Fortuna, 03 Cape Mendocino Fortuna, 04 Maule Papudo, 06 K-NET AOM008; and its \
     format_samples/";

/// PGA per component in g as the README table lists them (3 decimals), in file/channel order.
fn readme_pga(file: &str) -> Option<&'static [f64]> {
    Some(match file {
        "ARL360.at2" => &[0.308],
        "ce89486SampleInput.v2" => &[0.396, 0.267, 0.111],
        "FOR090.AT2" => &[0.114],
        "papudo1002271.v1" => &[0.295, 0.155, 0.421],
        "RSN1111_KOBE_NIS000.csv" => &[0.509],
        "RSN1111_KOBE_NIS090.csv" => &[0.503],
        "AOM0081801241951.EW" => &[0.031],
        "AOM0081801241951.NS" => &[0.037],
        "AOM0081801241951.UD" => &[0.019],
        "RSN6_IMPVALL.I_I-ELC180-hor1.AT2" => &[0.281],
        "RSN6_IMPVALL.I_I-ELC270-hor2.AT2" => &[0.211],
        "RSN6_IMPVALL.I_I-ELC-UP.AT2" => &[0.178],
        "RSN753_LOMAP_CLS000-hor1.AT2" => &[0.645],
        "RSN753_LOMAP_CLS090-hor2.AT2" => &[0.483],
        "RSN753_LOMAP_CLS-UP.AT2" => &[0.458],
        "RSN1048_NORTHR_STC_032.csv" => &[0.413],
        "RSN1048_NORTHR_STC_122.csv" => &[0.422],
        _ => return None,
    })
}

/// Reads each file and checks every component's peak against its header (within the header's
/// resolution) and against the README table; returns how many of each were checked.
fn check_peaks(files: &[PathBuf]) -> (usize, usize) {
    let mut header_checked = 0;
    let mut table_checked = 0;
    for f in files {
        let rec = read_record(f).unwrap_or_else(|e| panic!("{e}"));
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let table = readme_pga(&name);
        for (i, c) in rec.components.iter().enumerate() {
            let peak = c.peak_m_s2();
            assert!(c.dt_s > 0.0 && c.acc_m_s2.len() > 100, "{name}");
            eprintln!(
                "{name:48} {:10} n={:6} dt={:.4} peak={:.5} g header={}",
                c.name,
                c.acc_m_s2.len(),
                c.dt_s,
                peak / G,
                c.header_peak_m_s2.map_or("-".into(), |h| format!(
                    "{:.5} g (±{:.5})",
                    h / G,
                    c.header_peak_resolution_m_s2.unwrap() / G
                )),
            );
            if let (Some(h), Some(r)) = (c.header_peak_m_s2, c.header_peak_resolution_m_s2) {
                assert!(
                    (peak - h).abs() <= r * (1.0 + 1e-9),
                    "{name} {}: peak {peak} vs header {h} ± {r}",
                    c.name
                );
                header_checked += 1;
            }
            if let Some(t) = table {
                assert!(
                    (peak / G - t[i]).abs() <= 0.0005 + 1e-9,
                    "{name} {}: {} g vs README {}",
                    c.name,
                    peak / G,
                    t[i]
                );
                table_checked += 1;
            }
        }
    }
    (header_checked, table_checked)
}

/// The committed copies of the four copyable records (05, 07, 08, 09: ten files, one component
/// each).
#[test]
fn every_committed_file_reproduces_its_header_peak() {
    let files = committed_record_files();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files.len(), 10, "{names:?}");
    let (header_checked, table_checked) = check_peaks(&files);
    // The four CSV files state their PGA; NGA-West2 AT2 headers state none.
    assert!(
        header_checked == 4 && table_checked == 10,
        "{header_checked} {table_checked}"
    );
}

/// Every file in the shared folder's records and format samples.
#[test]
fn every_shared_file_reproduces_its_header_peak() {
    let Some(shared) = data::shared(NOT_COPYABLE) else {
        return;
    };
    let gm = shared.join("ground_motions");
    let mut files = Vec::new();
    for entry in std::fs::read_dir(gm.join("records")).unwrap() {
        files.extend(files_in(&entry.unwrap().path()));
    }
    files.extend(files_in(&gm.join("format_samples")));
    files.sort();
    assert!(
        files.len() >= 22,
        "expected all shared files, found {}",
        files.len()
    );
    let (header_checked, table_checked) = check_peaks(&files);
    assert!(
        header_checked >= 18 && table_checked == 21,
        "{header_checked} {table_checked}"
    );
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const AT2_1999: &str = "PACIFIC ENGINEERING AND ANALYSIS STRONG-MOTION DATA\r\r\n\
TEST 01/01/99, STATION, 090\r\r\n\
ACCELERATION TIME HISTORY IN UNITS OF G\r\r\n\
   7   .0200   NPTS, DT\r\r\n\
 .1000E-01-.2500E+00   .3E-02\r\r\n\
-0.0130321-0.0131104 .02 -1.0E-3\r\r\n";

#[test]
fn at2_1999_header_cr_cr_lf_and_run_together_numbers() {
    let d = tempfile::tempdir().unwrap();
    let p = write(&d, "T.AT2", AT2_1999);
    let r = read_record(&p).unwrap();
    assert_eq!(r.format, Format::PeerAt2);
    let c = &r.components[0];
    assert_eq!(c.name, "090");
    assert_eq!(c.dt_s, 0.02);
    let want = [0.01, -0.25, 0.003, -0.0130321, -0.0131104, 0.02, -0.001];
    assert_eq!(c.acc_m_s2.len(), 7);
    for (a, w) in c.acc_m_s2.iter().zip(want) {
        assert!((a - w * G).abs() < 1e-15);
    }
}

fn expect_err(name: &str, text: &str) -> (RecordError, String) {
    let d = tempfile::tempdir().unwrap();
    let p = write(&d, name, text);
    let e = read_record(&p).expect_err("malformed input must fail");
    let msg = e.to_string();
    assert!(msg.contains(name), "error must name the file: {msg}");
    (e, msg)
}

fn line_of(e: &RecordError) -> usize {
    match e {
        RecordError::UnknownFormat { line, .. }
        | RecordError::Malformed { line, .. }
        | RecordError::BadValue { line, .. }
        | RecordError::Truncated { line, .. }
        | RecordError::ExtraData { line, .. }
        | RecordError::OutOfRange { line, .. } => *line,
        RecordError::Io { .. } => 0,
    }
}

#[test]
fn malformed_input_names_file_and_line() {
    // Truncated AT2: NPTS says 9, 7 values follow.
    let (e, _) = expect_err("trunc.AT2", &AT2_1999.replace("7   .0200", "9   .0200"));
    assert!(
        matches!(
            e,
            RecordError::Truncated {
                expected: 9,
                found: 7,
                ..
            }
        ),
        "{e}"
    );
    // Wrong NPTS the other way: more values than announced.
    let (e, _) = expect_err("extra.AT2", &AT2_1999.replace("7   .0200", "5   .0200"));
    assert!(matches!(e, RecordError::ExtraData { line: 6, .. }), "{e}");
    // NaN in the data, line 6.
    let (e, msg) = expect_err("nan.AT2", &AT2_1999.replace(" .02 ", " NaN "));
    assert!(matches!(e, RecordError::BadValue { line: 6, .. }), "{e}");
    assert!(msg.contains(":6:"), "{msg}");
    // Garbage in the data.
    let (e, _) = expect_err("junk.AT2", &AT2_1999.replace(".3E-02", "x.3E-02"));
    assert_eq!(line_of(&e), 5, "{e}");
    // Unknown header.
    let (e, _) = expect_err("what.txt", "SOMETHING ELSE\n1 2 3\n");
    assert!(
        matches!(e, RecordError::UnknownFormat { line: 1, .. }),
        "{e}"
    );
    assert_eq!(detect_format("SOMETHING ELSE\n"), None);
    // Bad NPTS line in an AT2 forced by format.
    let d = tempfile::tempdir().unwrap();
    let p = write(
        &d,
        "bad4.AT2",
        &AT2_1999.replace("7   .0200   NPTS, DT", "NPTS= seven"),
    );
    let e = shaketrack::motion::records::read_record_as(&p, Format::PeerAt2).unwrap_err();
    assert!(matches!(e, RecordError::Malformed { line: 4, .. }), "{e}");
    // CSV: non-uniform time and a missing column.
    let csv = "# x\ntime_s,acc_g\n0.00,0.1\n0.01,0.2\n0.02,0.3\n0.04,0.1\n";
    let (e, _) = expect_err("gap.csv", csv);
    assert!(matches!(e, RecordError::Malformed { line: 6, .. }), "{e}");
    let (e, _) = expect_err("cols.csv", "time_s,acc_g\n0.00,0.1\n0.01\n");
    assert!(matches!(e, RecordError::Malformed { line: 3, .. }), "{e}");
    let (e, _) = expect_err("inf.csv", "time_s,acc_g\n0.00,0.1\n0.01,inf\n");
    assert!(matches!(e, RecordError::BadValue { line: 3, .. }), "{e}");
}

/// The first channel of a shared multi-channel file, cut short, must fail at the right line.
#[test]
fn truncated_real_files_fail_at_their_last_line() {
    let Some(shared) = data::shared(
        "records 02 Ferndale 2022 Fortuna and 04 Maule Papudo and format_samples/test.knet, \
         marked \"no\" in shared/ground_motions",
    ) else {
        return;
    };
    let gm = shared.join("ground_motions");
    let v2 = std::fs::read_to_string(
        gm.join("records/02_ferndale2022_fortuna_89486/ce89486SampleInput.v2"),
    )
    .unwrap();
    let lines: Vec<&str> = v2.split('\n').collect();
    // Keep the header and 100 data lines of channel 1 (header line 46, data from 47).
    let cut = lines[..146].join("\n");
    let (e, _) = expect_err("cut.v2", &cut);
    assert!(
        matches!(
            e,
            RecordError::Truncated {
                expected: 10100,
                found: 800,
                line: 146,
                ..
            }
        ),
        "{e}"
    );
    let knet = std::fs::read_to_string(gm.join("format_samples/test.knet")).unwrap();
    let lines: Vec<&str> = knet.lines().collect();
    let (e, _) = expect_err("cut.knet", &lines[..400].join("\n"));
    assert!(matches!(e, RecordError::Truncated { .. }), "{e}");
    let v1 =
        std::fs::read_to_string(gm.join("records/04_maule2010_papudo/papudo1002271.v1")).unwrap();
    // Drop one data line in channel 1: the time sequence breaks.
    let mut lines: Vec<&str> = v1.lines().collect();
    lines.remove(1000);
    let (e, _) = expect_err("gap.v1", &lines.join("\n"));
    assert!(
        matches!(
            e,
            RecordError::Malformed { .. } | RecordError::Truncated { .. }
        ),
        "{e}"
    );
}

#[test]
fn components_of_unequal_length() {
    let r = read_components(&[
        committed_record("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"),
        committed_record("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC270-hor2.AT2"),
        committed_record("07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC-UP.AT2"),
    ])
    .unwrap();
    let n: Vec<usize> = r.components.iter().map(|c| c.acc_m_s2.len()).collect();
    assert_eq!(r.component_named("up").unwrap().acc_m_s2.len(), 5378);
    assert_eq!(n, vec![5372, 5346, 5378]);
    let t = parse_record("time_s,acc_g\n0,0.5\n0.01,-1\n", Path::new("mem.csv"), None).unwrap();
    assert_eq!(t.components[0].peak_m_s2(), G);
}

#[test]
fn knet_start_time_and_mean_removal() {
    let Some(shared) =
        data::shared("record 06 K-NET AOM008, marked \"no\" in shared/ground_motions")
    else {
        return;
    };
    let k =
        read_record(shared.join("ground_motions/records/06_knet_AOM008_2018/AOM0081801241951.EW"))
            .unwrap();
    assert_eq!(k.start_time.as_deref(), Some("2018/01/24 19:51:21"));
    // Mean removed before scaling.
    let mean = k.components[0].acc_m_s2.iter().sum::<f64>() / 13800.0;
    assert!(mean.abs() < 1e-12);
}

#[test]
fn cosmos_units_code_and_data_errors_name_the_line() {
    let Some(shared) = data::shared("shared/ground_motions/format_samples/, not for copying")
    else {
        return;
    };
    let v2c =
        std::fs::read_to_string(shared.join(
            "ground_motions/format_samples/us1000hyfh_akbmrp_AKBMR--n.1000hyfh.BNZ.--.acc.V2c",
        ))
        .unwrap();
    let mut lines: Vec<String> = v2c.lines().map(str::to_string).collect();
    // Units code (integer header #3, line 15) 4 -> 2.
    let orig = lines[14].clone();
    lines[14] = orig.replacen("       4     120", "       2     120", 1);
    let (e, msg) = expect_err("units.V2c", &lines.join("\n"));
    assert!(matches!(e, RecordError::Malformed { line: 15, .. }), "{e}");
    assert!(msg.contains("units code"), "{msg}");
    lines[14] = orig;
    // A NaN in the data at line 1000.
    let good = std::mem::replace(&mut lines[999], "            NaN".into());
    let (e, _) = expect_err("nan.V2c", &lines.join("\n"));
    assert!(matches!(e, RecordError::BadValue { line: 1000, .. }), "{e}");
    lines[999] = good;
    // Data cut before End-of-data.
    let (e, _) = expect_err("cut.V2c", &lines[..2000].join("\n"));
    assert!(
        matches!(
            e,
            RecordError::Truncated {
                expected: 42000,
                ..
            }
        ),
        "{e}"
    );
}
