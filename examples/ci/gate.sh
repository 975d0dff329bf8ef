#!/usr/bin/env bash
# A CI regression gate for a displacement tracker: simulate the committed CI scene
# (scenes/ci.toml: the CD Phase II layout, 2 s of the strongest shaking, an exact truth that is
# the same on every machine), run the tracker on its frames, and fail the job when a target's
# RMSE against the exact truth grows above GATE_MM millimetres. Copy it and set TRACKER_CMD.
#
# Environment (all optional):
#   TRACKER_CMD  the tracker, run by bash with FRAMES (folder of frame_KKKKKK.png), SURVEY
#                (survey.toml: calibration, target coordinates, ROIs) and TRACK_OUT (the track
#                folder it must write: displacements.csv, camera.csv, summary.json, see
#                src/pipeline/track.rs) in its environment; default: shaketrack's own refined
#                trackers with the article's fixed roof plane (`track --method refined`; this
#                scene's roof stays level, and `--plane rigid` measured 1.2-2.3 mm in Y at the
#                corner regions against 0.2-0.44 mm for every target with the fixed plane).
#   GATE_MM      the bound, mm (default 1.0); METHOD=MM pairs are not needed here: one track.
#   SCENE        the scene (default scenes/ci.toml of this repository).
#   MAX_FRAMES   simulate only the first N frames (default: all 119; each 4K frame takes about
#                3 CPU-s and 8 MB).
#   REPORT_DIR   where the scores are kept (default ./shaketrack-gate): junit.xml for the CI
#                system, metrics.json, metrics.csv, report.html. Replaced on the next run only
#                if shaketrack wrote it; any other folder there is refused, never touched.
#   SHAKETRACK   the shaketrack binary (default: on PATH, else built here with cargo).
#
# Exit code: 0 the gate passed; 3 the gate failed (the scores are written in full first, the
# failed targets are listed on stderr); 1 an error (a message names the file); the tracker's
# own exit code if it fails.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
scene="${SCENE:-$root/scenes/ci.toml}"
gate_mm="${GATE_MM:-1.0}"
report_dir="${REPORT_DIR:-$PWD/shaketrack-gate}"
export CI=1 # no progress bars

if [[ -z "${SHAKETRACK:-}" ]]; then
  if command -v shaketrack >/dev/null 2>&1; then
    SHAKETRACK="$(command -v shaketrack)"
  else
    (cd "$root" && cargo build --release --quiet --bin shaketrack)
    SHAKETRACK="$root/target/release/shaketrack"
  fi
fi
export SHAKETRACK

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

echo "== simulate $scene"
sim_args=()
[[ -n "${MAX_FRAMES:-}" ]] && sim_args+=(--max-frames "$MAX_FRAMES")
"$SHAKETRACK" simulate "$scene" --out "$work/sim" ${sim_args[@]+"${sim_args[@]}"}

export FRAMES="$work/sim/frames" SURVEY="$work/sim/survey.toml" TRACK_OUT="$work/track"
default_tracker='"$SHAKETRACK" track --frames "$FRAMES" --survey "$SURVEY" --out "$TRACK_OUT" --method refined --plane fixed'
echo "== tracker: ${TRACKER_CMD:-$default_tracker}"
bash -c "${TRACKER_CMD:-$default_tracker}"
[[ -f "$TRACK_OUT/displacements.csv" ]] || {
  echo "error: the tracker wrote no $TRACK_OUT/displacements.csv" >&2
  exit 1
}

echo "== validate, gate at $gate_mm mm against the exact truth"
status=0
"$SHAKETRACK" validate --track "$TRACK_OUT" --truth "$work/sim" --out "$report_dir" --force \
  --fail-above-mm "$gate_mm" || status=$?
if [[ -f "$report_dir/junit.xml" ]]; then
  echo "JUnit XML: $report_dir/junit.xml"
fi
exit "$status"
