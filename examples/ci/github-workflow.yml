# A GitHub Actions job that gates a tracker on shaketrack's CI scene (examples/ci/gate.sh) and
# publishes the JUnit XML, so each target's RMSE against the exact truth shows in the run's test
# report and a target above the bound fails the check. Copy it to .github/workflows/ of the
# tracker's repository; set TRACKER_CMD to the tracker (see examples/ci/README.md).
name: displacement gate

on:
  push:
  pull_request:

jobs:
  shaketrack-gate:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    permissions:
      contents: read
      checks: write # for the test report
    env:
      CI: "1"
      GATE_MM: "1.0"
      # The tracker: reads $FRAMES and $SURVEY, writes a track folder at $TRACK_OUT.
      # TRACKER_CMD: python my_tracker.py --frames "$FRAMES" --survey "$SURVEY" --out "$TRACK_OUT"
      REPORT_DIR: ${{ github.workspace }}/shaketrack-gate
    steps:
      - uses: actions/checkout@v4 # the tracker's repository
      - uses: actions/checkout@v4
        with:
          repository: OWNER/shaketrack # where shaketrack lives
          path: shaketrack
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
        with:
          workspaces: shaketrack
      - name: Build shaketrack
        run: cargo build --release --locked --manifest-path shaketrack/Cargo.toml --bin shaketrack
      - name: Simulate, track, gate
        run: |
          export SHAKETRACK="$PWD/shaketrack/target/release/shaketrack"
          shaketrack/examples/ci/gate.sh
      - name: Publish the JUnit XML
        if: always() # also (above all) when the gate failed
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: shaketrack-gate/junit.xml
          check_name: shaketrack gate
          detailed_summary: true
          include_passed: true
      - name: Keep the scores and the report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: shaketrack-gate
          path: shaketrack-gate/
