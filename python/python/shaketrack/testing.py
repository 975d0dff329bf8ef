"""Assertions for pytest: a tracker's regression gate against the simulator's exact truth.

    def test_my_tracker_stays_under_a_millimetre(sim):
        metrics = shaketrack.score(my_tracker(sim), sim, fail_above_mm=1.0)
        shaketrack.testing.assert_gate(metrics)
"""

from __future__ import annotations

from typing import Optional


def gate_failures(metrics: dict) -> list:
    """The failed cases of the CI gate in ``metrics`` (``score(..., fail_above_mm=...)``)."""
    gate = metrics.get("gate")
    if gate is None:
        raise ValueError("metrics has no gate: score with fail_above_mm=... to gate it")
    return [c for c in gate["cases"] if c["outcome"]["status"] == "failed"]


def assert_gate(metrics: dict) -> None:
    """Fails (``AssertionError``) when any case of the gate failed, listing each with its value:
    the same cases, verdicts and messages as ``validate --fail-above-mm`` and its ``junit.xml``."""
    failed = gate_failures(metrics)
    if failed:
        lines = [f"  {c['name']}: {c['outcome']['message']}" for c in failed]
        raise AssertionError(
            f"{len(failed)} of {len(metrics['gate']['cases'])} gate cases failed "
            f"(threshold {metrics['gate']['threshold_mm']} mm against the exact truth):\n"
            + "\n".join(lines)
        )


def assert_rmse_below(metrics: dict, mm: float, direction: Optional[str] = None) -> None:
    """Fails when a scored target's RMSE against the exact truth (in ``direction`` X or Y, or
    both) is above ``mm``, or is not finite."""
    bad = []
    for t in metrics["targets"]:
        if direction is not None and t["direction"] != direction:
            continue
        v = t["exact"]["value"]
        if v is None or not (v * 1e3 <= mm):
            shown = "not scored" if v is None else f"{v * 1e3:.3f} mm"
            bad.append(f"  {t['target']} {t['direction']}: {shown}")
    if bad:
        raise AssertionError(f"RMSE against the exact truth above {mm} mm:\n" + "\n".join(bad))
