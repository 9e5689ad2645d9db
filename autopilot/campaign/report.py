"""``report.html`` (one campaign) and ``compare`` (two): one self-contained HTML file each, figures
embedded as base64 PNG (matplotlib, Agg).

One campaign: its inputs, the convergence rate with a 95 % Wilson interval, the failures,
histograms of settle time, steady error and peak forces, each metric against each sampled input
with a rank correlation (what hurts most), and the worst 10 runs with their trajectories re-flown
and the command that replays each.
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from .fly import METRICS
from .results import load_dir_spec, read_results
from .spec import CampaignSpec

_NUMBER = re.compile(r"(?:(?<![^\s(=:,])[-+])?(?<![\w.])\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")

WORST_COUNT = 10
#: z of a two-sided 95 % interval
Z95 = 1.959963984540054
HIST_METRICS = ("settle_time_1m_s", "settle_time_0p1m_s", "steady_error_m", "peak_tau_u_N", "peak_tau_q_Nm",
                "peak_tau_r_Nm")
SCATTER_METRICS = ("steady_error_m", "settle_time_0p1m_s", "peak_tau_r_Nm")
#: The figure of metric against input and the worst-runs table show the inputs that matter most, so
#: both stay readable on a 1,400 px page (the rest: the rank-correlation table, results.parquet).
TOP_INPUTS = 4
#: What "worst" ranks by, as the report says it.
RANKING = "a failure first, then not converged, then the largest steady_error_m"


# ---------------------------------------------------------------------------------------------- statistics
def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (sensible at 0 % and 100 % too)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def spearman(x: list[float], y: list[float]) -> float | None:
    """Rank correlation of the pairs where both are finite (None with fewer than 3 or no spread)."""
    pairs = [(a, b) for a, b in zip(x, y) if _finite(a) and _finite(b)]
    if len(pairs) < 3:
        return None
    rx, ry = (_ranks([p[i] for p in pairs]) for i in (0, 1))
    if rx.std() == 0 or ry.std() == 0:
        return None
    return float(np.corrcoef(rx, ry)[0, 1])


def _ranks(values: list[float]) -> np.ndarray:
    """Average ranks (ties share their mean rank)."""
    v = np.asarray(values, dtype=float)
    order = np.argsort(v, kind="stable")
    ranks = np.empty(len(v))
    ranks[order] = np.arange(len(v), dtype=float)
    for value in np.unique(v):
        tie = v == value
        ranks[tie] = ranks[tie].mean()
    return ranks


def _finite(v) -> bool:
    return v is not None and not isinstance(v, bool) and math.isfinite(float(v))


def badness_key(row: dict[str, Any]):
    """Worst first: failed, then not converged, then the largest steady error."""
    steady = row["steady_error_m"] if _finite(row["steady_error_m"]) else math.inf
    return (0 if row["failure"] else 1, 0 if not row["converged"] else 1, -steady)


def worst_runs(rows: list[dict[str, Any]], count: int = WORST_COUNT) -> list[dict[str, Any]]:
    return sorted(rows, key=badness_key)[:count]


def convergence(rows: list[dict[str, Any]]) -> dict[str, Any]:
    n, k = len(rows), sum(1 for r in rows if r["converged"])
    lo, hi = wilson_interval(k, n)
    return {"runs": n, "converged": k, "rate": k / n if n else 0.0, "ci95": (lo, hi),
            "failed": sum(1 for r in rows if r["failure"])}


def input_effects(spec: CampaignSpec, rows: list[dict[str, Any]]) -> list[tuple[str, str, float, int]]:
    """(input, metric, rank correlation, runs it is over) for every sampled input and metric, strongest first."""
    out = []
    for name in sampled_inputs(spec):
        xs = [float(r[name]) if r[name] is not None else None for r in rows]
        for metric in (*SCATTER_METRICS, "converged"):
            ys = [float(r[metric]) if r[metric] is not None else None for r in rows]
            rho = spearman(xs, ys)
            if rho is not None:
                out.append((name, metric, rho, sum(1 for x, y in zip(xs, ys) if _finite(x) and _finite(y))))
    return sorted(out, key=lambda t: -abs(t[2]))


def top_inputs(spec: CampaignSpec, rows: list[dict[str, Any]], count: int = TOP_INPUTS) -> list[str]:
    """The ``count`` sampled inputs with the strongest rank correlation with any metric, strongest first."""
    out: list[str] = []
    for name, *_ in input_effects(spec, rows):
        if name not in out:
            out.append(name)
    rest = [n for n in sampled_inputs(spec) if n not in out]  # no correlation to rank them by
    return (out + rest)[:count]


def ranked_by(row: dict[str, Any]) -> str:
    """Why a run ranks where it does among the worst (:data:`RANKING`)."""
    if row["failure"]:
        return "failed"
    if not row["converged"]:
        return "not converged"
    return f"steady {_fmt(row['steady_error_m'])} m"


def sampled_inputs(spec: CampaignSpec) -> list[str]:
    """Inputs that vary from run to run (fixed ones are listed, not plotted)."""
    return [k for k, d in spec.inputs.items() if d.kind != "fixed" and not (d.kind == "choice" and len(set(map(repr, d.args))) == 1)]


# ---------------------------------------------------------------------------------------------- figures
def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return f'<img alt="figure" src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def histograms(tables: dict[str, list[dict[str, Any]]]) -> str:
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    for ax, metric in zip(axes.flat, HIST_METRICS):
        for label, rows in tables.items():
            vals = [r[metric] for r in rows if _finite(r[metric])]
            if vals:
                ax.hist(vals, bins=min(30, max(5, len(vals) // 3)), alpha=0.6, label=f"{label} ({len(vals)})")
        ax.set_title(metric)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return _png(fig)


def scatter_grid(spec: CampaignSpec, rows: list[dict[str, Any]]) -> str:
    """Each metric against the :data:`TOP_INPUTS` inputs that matter most, panels large enough to read."""
    names = top_inputs(spec, rows)
    if not names:
        return "<p>No input varies; nothing to plot against.</p>"
    plt = _plt()
    fig, axes = plt.subplots(len(SCATTER_METRICS), len(names), figsize=(3.8 * len(names) + 0.6, 3.0 * len(SCATTER_METRICS)),
                             squeeze=False)
    for i, metric in enumerate(SCATTER_METRICS):
        for j, name in enumerate(names):
            ax = axes[i][j]
            points = [(float(r[name]), r[metric], r["converged"]) for r in rows
                      if r[name] is not None and _finite(r[metric])]
            bad = [float(r[name]) for r in rows if r[name] is not None and not r["converged"]]
            if points:
                ax.scatter([p[0] for p in points], [p[1] for p in points], s=8,
                           c=["C0" if p[2] else "C3" for p in points])
            ys = [p[1] for p in points if p[1] > 0]
            if ys and max(ys) > 100 * min(ys):  # errors from centimetres to hundreds of metres
                ax.set_yscale("log")
            if metric == "settle_time_0p1m_s" and bad:  # no settle time: mark the unconverged at the axis
                ax.plot(bad, [0.0] * len(bad), "x", color="C3", ms=4)
            if i == len(SCATTER_METRICS) - 1:
                ax.set_xlabel(name, fontsize=11)
            if j == 0:
                ax.set_ylabel(metric, fontsize=11)
            ax.tick_params(labelsize=9)
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _png(fig)


#: Every how many control steps a re-flown track keeps a point (plot only; 10 Hz at 100 Hz).
TRACK_STRIDE = 10


def plan_track(spec: CampaignSpec, run_id: int) -> dict[str, list[float]]:
    """Run ``run_id`` re-flown: the vehicle's and the reference's (north, east) [m], thinned for plotting."""
    from .replay import fly_again

    res = fly_again(spec, run_id)
    return {"north": [s[0] for s in res.states[::TRACK_STRIDE]], "east": [s[1] for s in res.states[::TRACK_STRIDE]],
            "ref_north": [r[0] for r in res.refs[::TRACK_STRIDE]], "ref_east": [r[1] for r in res.refs[::TRACK_STRIDE]]}


def reflown_tracks(spec: CampaignSpec, run_ids: list[int], client=None) -> list[dict[str, list[float]]]:
    """The tracks of ``run_ids``, on the Dask ``client``'s workers when there is one."""
    if client is None:
        return [plan_track(spec, i) for i in run_ids]
    return client.gather(client.map(plan_track, [spec] * len(run_ids), run_ids, pure=False))


def trajectories(spec: CampaignSpec, runs: list[dict[str, Any]], client=None) -> str:
    """The worst runs re-flown (plan view, vehicle against reference); failed runs are skipped."""
    flyable = [r for r in runs if not r["failure"]]
    if not flyable:
        return "<p>All of the worst runs failed; nothing to re-fly.</p>"
    tracks = reflown_tracks(spec, [r["run_id"] for r in flyable], client)
    plt = _plt()
    cols = min(5, len(flyable))
    rows_n = math.ceil(len(flyable) / cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(3.2 * cols, 3.0 * rows_n), squeeze=False)
    for ax in axes.flat:
        ax.set_visible(False)
    for ax, run, track in zip(axes.flat, flyable, tracks):
        ax.set_visible(True)
        ax.plot(track["ref_east"], track["ref_north"], "k--", lw=0.8, label="reference")
        ax.plot(track["east"], track["north"], "C3", lw=1.0, label="vehicle")
        ax.set_title(f"run {run['run_id']}: {run['steady_error_m']:.3g} m", fontsize=8)
        ax.set_xlabel("east [m]", fontsize=7)
        ax.set_ylabel("north [m]", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_aspect("equal", adjustable="datalim")
    axes.flat[0].legend(fontsize=6)
    fig.tight_layout()
    return _png(fig)


# ---------------------------------------------------------------------------------------------- html
CSS = ("body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse;font-size:13px}"
       "td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}th{background:#eee}"
       "td.l,th.l{text-align:left}code{background:#f4f4f4;padding:1px 3px;white-space:nowrap}img{max-width:100%}"
       "table.worst td:nth-child(6){max-width:22em;text-align:left}")


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return html.escape(str(v))


def _table(header: list[str], rows: list[list[Any]], left: int = 1) -> str:
    th = "".join(f'<th class="{"l" if i < left else ""}">{html.escape(h)}</th>' for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c if isinstance(c, str) and c.startswith("<") else _fmt(c)}</td>'
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _page(title: str, body: str) -> str:
    return (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>{body}</body></html>\n")


def inputs_section(spec: CampaignSpec) -> str:
    settings = [["scenario", spec.mission or spec.scenario or "paper"], ["duration_s", spec.duration_s or "scenario's"],
                ["rate_hz", spec.rate_hz], ["plant", spec.plant], ["controller", spec.controller_kind],
                ["current_compensation", spec.current_compensation], ["actuator_aware", spec.actuator_aware],
                ["nav_model", spec.nav_model], ["runs", spec.runs], ["seed", spec.seed]]
    sampled = set(sampled_inputs(spec))
    dists = [[name, d.kind, ", ".join(_fmt(a) for a in d.args)] for name, d in spec.inputs.items() if name in sampled]
    constant = [[name, ", ".join(_fmt(a) for a in d.args)] for name, d in spec.inputs.items() if name not in sampled]
    out = ("<h2>Inputs</h2>" + _table(["setting", "value"], settings, left=2) + "<p></p>"
           + _table(["sampled input", "distribution", "parameters"], dists, left=3))
    if constant:  # the same in every run: here, not in the tables of runs
        out += "<p></p>" + _table(["constant input", "value"], constant, left=2)
    return out


def failure_kind(failure: str) -> str:
    """A failure's text with its numbers replaced by ``#``: 3,500 pitch-guard failures at 1,000
    different pitch angles are one kind of failure, and the table says how many runs had it."""
    return _NUMBER.sub("#", failure)


def convergence_section(rows: list[dict[str, Any]]) -> str:
    c = convergence(rows)
    lo, hi = c["ci95"]
    text = (f"<h2>Convergence</h2><p><b>{c['converged']} of {c['runs']} runs converged ({100 * c['rate']:.1f} %, "
            f"95 % interval {100 * lo:.1f}-{100 * hi:.1f} %)</b>: below 0.1 m by the end and staying there. "
            f"{c['failed']} failed.</p>")
    failures = Counter(failure_kind(r["failure"]) for r in rows if r["failure"])
    if failures:
        text += _table(["failure (numbers as #)", "runs"], [[f, n] for f, n in failures.most_common()], left=1)
    quant = []
    for m in METRICS:
        vals = sorted(r[m] for r in rows if _finite(r.get(m)))
        if vals:
            quant.append([m, len(vals), vals[0], _quantile(vals, 0.5), _quantile(vals, 0.9), vals[-1]])
    return text + "<p></p>" + _table(["metric", "runs", "min", "median", "90 %", "max"], quant)


def _quantile(sorted_vals: list[float], q: float) -> float:
    return float(np.quantile(np.asarray(sorted_vals), q))


def effects_section(spec: CampaignSpec, rows: list[dict[str, Any]]) -> str:
    eff = input_effects(spec, rows)
    table = _table(["input", "metric", "rank correlation", "runs"], [list(e) for e in eff[:20]], left=2)
    return ("<h2>What hurts most</h2><p>Spearman rank correlation of each sampled input with each metric "
            "(converged counts as 1; settle times only exist for the runs that settled), strongest first; "
            "then every metric against every input "
            "(red: not converged).</p>" + table + scatter_grid(spec, rows))


def worst_section(spec: CampaignSpec, rows: list[dict[str, Any]], campaign_dir: Path, refly: bool, client=None) -> str:
    worst = worst_runs(rows)
    names = top_inputs(spec, rows)
    header = ["replay", "ranked by", "run", "steady_error_m", "settle_time_0p1m_s", "failure", *names]
    body = [[f"<code>auv-campaign replay {html.escape(str(campaign_dir))} {r['run_id']} --out runs/replay-{r['run_id']}</code>",
             ranked_by(r), r["run_id"], r["steady_error_m"], r["settle_time_0p1m_s"], r["failure"] or "",
             *(r[n] for n in names)]
            for r in worst]
    out = (f"<h2>The worst {len(worst)} runs</h2><p>Worst first by {RANKING}. Beside them the {len(names)} "
           "inputs that matter most (the rank correlations above); every input of a run is in results.parquet, "
           "and its replay flies it again.</p>" + _table(header, body, left=2).replace("<table>", '<table class="worst">', 1))
    if refly:
        out += "<h3>Re-flown</h3>" + trajectories(spec, worst, client)
    return out


def render_report(spec: CampaignSpec, rows: list[dict[str, Any]], campaign_dir: Path, refly: bool = True,
                  client=None) -> str:
    intro = (f"<p>{html.escape(spec.description)}</p><p>Replay any run alone through the auv-sim harness: "
             f"<code>auv-campaign replay {html.escape(str(campaign_dir))} RUN_ID --out RUNDIR</code></p>")
    body = (intro + inputs_section(spec) + convergence_section(rows) + "<h2>Distributions</h2>"
            + histograms({spec.name: rows}) + effects_section(spec, rows)
            + worst_section(spec, rows, campaign_dir, refly, client))
    return _page(f"Campaign {spec.name}: {len(rows)} runs", body)


def write_report(campaign_dir: Path, refly: bool = True, client=None) -> Path:
    """Write ``DIR/report.html``; the worst runs are re-flown on ``client`` (a Dask client) if given."""
    spec = load_dir_spec(campaign_dir)
    rows = read_results(campaign_dir).to_pylist()
    path = Path(campaign_dir) / "report.html"
    path.write_text(render_report(spec, rows, Path(campaign_dir), refly, client), encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------- compare
def render_compare(a: tuple[str, CampaignSpec, list], b: tuple[str, CampaignSpec, list]) -> str:
    (la, sa, ra), (lb, sb, rb) = a, b
    ca, cb = convergence(ra), convergence(rb)
    head = [["campaign", la, lb], ["controller", sa.controller_kind, sb.controller_kind],
            ["current_compensation", sa.current_compensation, sb.current_compensation],
            ["runs", ca["runs"], cb["runs"]], ["seed", sa.seed, sb.seed],
            ["converged", f"{ca['converged']} ({100 * ca['rate']:.1f} %, 95 %: {100 * ca['ci95'][0]:.1f}-{100 * ca['ci95'][1]:.1f})",
             f"{cb['converged']} ({100 * cb['rate']:.1f} %, 95 %: {100 * cb['ci95'][0]:.1f}-{100 * cb['ci95'][1]:.1f})"],
            ["failed", ca["failed"], cb["failed"]]]
    body = _table(["", "A", "B"], head, left=3)
    quant = []
    for m in METRICS:
        va = sorted(r[m] for r in ra if _finite(r.get(m)))
        vb = sorted(r[m] for r in rb if _finite(r.get(m)))
        quant.append([m, _quantile(va, 0.5) if va else None, _quantile(vb, 0.5) if vb else None,
                      _quantile(va, 0.9) if va else None, _quantile(vb, 0.9) if vb else None])
    body += "<h2>Metrics</h2>" + _table(["metric", "A median", "B median", "A 90 %", "B 90 %"], quant)
    body += paired_section(ra, rb, same_inputs=sa.inputs == sb.inputs and sa.seed == sb.seed)
    body += "<h2>Distributions</h2>" + histograms({f"A {la}": ra, f"B {lb}": rb})
    return _page(f"Compare {la} and {lb}", body)


def paired_section(ra: list, rb: list, same_inputs: bool) -> str:
    """Run by run on the run ids both have (the same draws when seed and inputs match)."""
    by_b = {r["run_id"]: r for r in rb}
    pairs = [(r, by_b[r["run_id"]]) for r in ra if r["run_id"] in by_b]
    note = ("same seed and inputs: run N saw the same draws in both" if same_inputs
            else "the seeds or inputs differ: run N is not the same draw in both")
    both = sum(1 for x, y in pairs if x["converged"] and y["converged"])
    only_a = sum(1 for x, y in pairs if x["converged"] and not y["converged"])
    only_b = sum(1 for x, y in pairs if y["converged"] and not x["converged"])
    diffs = [y["steady_error_m"] - x["steady_error_m"] for x, y in pairs
             if _finite(x["steady_error_m"]) and _finite(y["steady_error_m"])]
    rows = [["runs in both", len(pairs)], ["converged in both", both], ["only in A", only_a], ["only in B", only_b],
            ["median steady_error_m B - A", _quantile(sorted(diffs), 0.5) if diffs else None],
            ["B better (smaller steady error)", sum(1 for d in diffs if d < 0)]]
    return f"<h2>Run by run</h2><p>{note}.</p>" + _table(["", "value"], rows)


def write_compare(dir_a: Path, dir_b: Path, out: Path) -> Path:
    sides = []
    for d in (dir_a, dir_b):
        spec = load_dir_spec(d)
        sides.append((f"{spec.name} ({d})", spec, read_results(d).to_pylist()))
    out.write_text(render_compare(sides[0], sides[1]), encoding="utf-8")
    return out
