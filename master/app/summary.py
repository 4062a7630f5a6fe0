"""The five lines ``semiactive-ftc run`` ends with: what ran, the headline metrics and
where the files are, read back from the committed ``metrics.json``."""

from __future__ import annotations

import json
from pathlib import Path

from fmus.metrics import ALARM, ALPHA_BAND, relative_change

HEADLINE = (("peak_zs", "peak |zs|", "m"), ("peak_zdef", "peak |zdef|", "m"),
            ("rms_zs_ddot", "RMS zs_ddot", "m/s²"))


def _num(x: float | None, unit: str = "") -> str:
    return "-" if x is None else f"{x:.4g}{' ' + unit if unit else ''}"


def _count(n: int, what: str) -> str:
    return f"{n} {what}{'' if n == 1 else 's'}"


def _comparison(m: dict, a: str, b: str) -> str:
    parts = []
    for key, name, _ in HEADLINE:
        change = relative_change(m[a].get(key), m[b].get(key))
        parts.append(f"{name} {'-' if change is None else f'{change:+.2f} %'}")
    return f"{a} vs {b}: " + ", ".join(parts) + " (negative: lower with FTC)"


def _estimate(name: str, m: dict, true: float | None) -> str:
    """alpha_hat against the truth: where it ended and settled (a constant fault), how far
    it was from alpha(t) over the second half and when it detected the fault."""
    parts = []
    if m.get("alpha_hat_final") is not None:
        end = f"{m['alpha_hat_final']:.4g} at the end"
        if true is not None:
            settle = m.get("alpha_hat_settle_time")
            end += f" (true {true:g}), " + ("never settled" if settle is None else
                                            f"within {ALPHA_BAND:g} from {settle:.3g} s")
        parts.append(end)
    if m.get("alpha_hat_mae") is not None:
        parts.append(f"mean |alpha_hat - alpha| {m['alpha_hat_mae']:.3g} over the second half")
    if m.get("alpha_hat_detect_time") is not None:
        parts.append(f"fault detected (alpha_hat < {ALARM:g}) "
                     f"{m['alpha_hat_detect_time']:.3g} s after its onset")
    return f"alpha_hat of {name}: " + "; ".join(parts) if parts else ""


def lines(out: Path, names: list[str], alphas: dict[str, float | None]) -> list[str]:
    """At most five lines; ``alphas``: each run's constant true alpha (None: it varies)."""
    doc = json.loads((Path(out) / "metrics.json").read_text())
    m, given = doc["runs"], doc.get("overrides") or []
    head = "ftc" if "ftc" in m else next(iter(m))
    what = (f"{doc['scenario']} ({doc.get('configuration', 'paper')} configuration), "
            f"{_count(len(m), 'run')}, " + (f"--set {' '.join(given)}" if given else "no --set"))
    headline = f"{head}: " + ", ".join(f"{name} {_num(m[head].get(k), unit)}"
                                       for k, name, unit in HEADLINE)
    out_lines = [what, headline]
    if "nominal" in m and head == "ftc":
        out_lines.append(_comparison(m, "ftc", "nominal"))
    estimate = _estimate(head, m[head], alphas.get(head))
    if estimate:
        out_lines.append(estimate)
    figures = sum(n.endswith(".png") for n in names)
    out_lines.append(f"results in {out}/: {_count(len(m), 'run')} (CSV + JSON), "
                     f"metrics.json, metrics.md, {_count(figures, 'figure')}")
    return out_lines
