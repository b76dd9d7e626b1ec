#!/usr/bin/env python3
"""Writes docs/results.md from the runs of scripts/results (their metrics.json, episodes.csv,
sweep.csv and report.md) and copies the figures it shows into docs/figures/.

    python3 scripts/results.py RUNS RESULTS_MD FIGURES_DIR ELAPSED_SECONDS [--games]

With --games only the section "Two games with known answers" is rewritten, in place in an
existing RESULTS_MD, from the runs `scripts/results --games` makes.

Every number in the document comes from those files; the prose around them says only what the
numbers decide (a claim is "reproduced" when the engine's effect has the paper's sign and a
Holm-adjusted p at most 0.05). Edit this file, not docs/results.md.
"""

import csv
import json
import math
import platform
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

RUNS, OUT, FIGURES, ELAPSED = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4])
GAMES_ONLY = sys.argv[5:] == ["--games"]
GAMES_HEADING = "## Two games with known answers: the homicidal chauffeur and the lady in the lake"
ALPHA = 0.05


def num(x, digits=4):
    """A number as the reports print it: `digits` significant figures, no trailing zeros."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if x == 0:
        return "0"
    decimals = max(0, min(6, digits - 1 - math.floor(math.log10(abs(x)))))
    text = f"{x:,.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return text.replace("-", "−")


def estimate(e, signed=False):
    if e is None:
        return "—"
    sign = "+" if signed and e["mean"] > 0 else ""
    return f"{sign}{num(e['mean'])} [{num(e['lo'])}, {num(e['hi'])}]"


def p_text(p):
    if p is None:
        return "—"
    return f"{p:.1e}".replace("-", "−") if p < 0.001 else num(p, 2)


def command(name):
    return (RUNS / f"{name}.command").read_text().strip().replace(f" --out {RUNS}/{name}", "")


def metrics(name):
    return json.loads((RUNS / name / "metrics.json").read_text())


def row(m, key):
    return next((r for r in m["rows"] if r["key"] == key), None)


def episodes(name):
    """Rows of a run's or experiment's episodes.csv, by condition ('' for a run)."""
    by = defaultdict(list)
    with open(RUNS / name / "episodes.csv", newline="") as f:
        for r in csv.DictReader(f):
            by[r.get("condition", "")].append(r)
    return by


def window_summary(rows, lo, hi):
    """Outcome rates, mean steps, steps per escape and mean return over episodes lo..hi."""
    chosen = [r for r in rows if lo <= int(r["episode"]) <= hi]
    n = len(chosen)
    outcomes = defaultdict(int)
    for r in chosen:
        outcomes[r["outcome"]] += 1
    escapes = [int(r["steps"]) for r in chosen if r["outcome"] == "escape"]
    return {
        "rate": {o: c / n for o, c in outcomes.items()},
        "steps": sum(int(r["steps"]) for r in chosen) / n,
        "steps_escape": sum(escapes) / len(escapes) if escapes else None,
        "return": sum(float(r["return"]) for r in chosen) / n,
    }


def verdict(r, direction):
    """Whether row r shows the effect in `direction` (+1: FRT higher, −1: FRT lower) at Holm p ≤ α."""
    e = r["effect"]
    if e is None or r["p_holm"] is None:
        return False
    null = 1.0 if r["effect_kind"] == "ratio" else 0.0
    return r["significant"] and (e["mean"] - null) * direction > 0


def copy_figure(name, file, as_name):
    source = RUNS / name / file
    if source.exists():
        shutil.copyfile(source, FIGURES / as_name)
    return f"figures/{as_name}"


def figures_block(name, prefix, trajectories, caption):
    """Experiment `name`'s outcome rates and learning curves, then two of its trajectory figures
    side by side, copied into the figures folder as PREFIX_*.png."""
    rates = copy_figure(name, "outcome_rates.png", f"{prefix}_outcome_rates.png")
    curves = copy_figure(name, "learning_curves.png", f"{prefix}_learning_curves.png")
    left, right = (
        copy_figure(name, f"trajectory_{t}.png", f"{prefix}_{t}.png") for t in trajectories
    )
    return (
        f"![{prefix} outcome rates per block of episodes, every condition]({rates})\n\n"
        f"![{prefix} learning curves]({curves})\n\n"
        f'<img src="{left}" width="45%"> <img src="{right}" width="45%">\n\n*{caption}*\n'
    )


HEADLINE = ["jumpstart", "asymptotic", "total", "time_to_threshold", "transfer_ratio"]
HEADLINE_NAMES = {
    "jumpstart": "jumpstart",
    "asymptotic": "asymptotic performance",
    "total": "total (area)",
    "time_to_threshold": "time to threshold",
}


def rows_table(m):
    lines = [
        "| metric | with FRT | from scratch | FRT vs scratch | p | Holm p | marked |",
        "|---|---:|---:|---:|---:|---:|:---:|",
    ]
    for r in m["rows"]:
        lines.append(
            f"| {r['name']} | {estimate(r['frt'])} | {estimate(r['scratch'])} | "
            f"{estimate(r['effect'], True)}{' (ratio)' if r['effect_kind'] == 'ratio' else ''} | "
            f"{p_text(r['p'])} | {p_text(r['p_holm'])} | {'yes' if r['significant'] else ''} |"
        )
    return "\n".join(lines)


def survival_line(m):
    s = m["survival"]

    def median(c):
        hi = num(c["hi"]) if c["hi"] is not None else "…"
        return f"{num(c['median'])} [{num(c['lo'])}, {hi}] ({c['reached']} of {c['trials']} reached)"

    rmst = s.get("rmst")
    test = (
        f"; restricted mean difference {estimate(rmst['difference'], True)}, Holm p = "
        f"{p_text(rmst['p_holm'])}"
        if rmst
        else ""
    )
    return (
        f"Kaplan–Meier median time to threshold (log-log 95% interval; a trial that never reaches "
        f"the threshold is censored at {m['episodes']} episodes): with FRT {median(s['frt'])}, "
        f"from scratch {median(s['scratch'])}{test}."
    )


def last_window(m, condition, key):
    """`condition`'s mean over trials of the report row `key`, from metrics.json: FRT's and
    scratch's from the report's rows, a control's from its own table."""
    if condition in ("frt", "scratch"):
        r = row(m, key)
        return r[condition]["mean"] if r and r[condition] else None
    table = next((c for c in m.get("controls", []) if c["name"] == condition), None)
    r = table and next((r for r in table["rows"] if r["key"] == key), None)
    return r["control"]["mean"] if r and r["control"] else None


def controls_table(m, conditions, outcome_keys):
    """Every target condition's outcome rates, steps and (for a return curve) return over the
    report's last window, as the engine measured them."""
    keys = [f"rate_{o}_last" for o in outcome_keys] + ["steps_last"]
    names = [f"{o} rate" for o in outcome_keys] + ["steps"]
    if m["curve"]["label"] != "steps per episode":
        keys.append("asymptotic")
        names.append(m["curve"]["label"])
    lines = [
        f"| condition (last {m['options']['window']} episodes) | " + " | ".join(names) + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for condition, label in conditions:
        values = [last_window(m, condition, k) for k in keys]
        if all(v is None for v in values):
            continue
        cells = [num(v, 3) if k.startswith("rate_") else num(v) for k, v in zip(keys, values)]
        lines.append(f"| {label} | {' | '.join(cells)} |")
    return "\n".join(lines)


def controls_effects(m):
    """Each control against FRT with learning: control − FRT of the headline rows, Holm p."""
    keys = ["time_to_threshold", "jumpstart", "asymptotic", "total"]
    lines = [
        "| control | " + " | ".join(f"{HEADLINE_NAMES[k]}, control − FRT (Holm p)" for k in keys) + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for c in m.get("controls", []):
        cells = []
        for k in keys:
            r = next((r for r in c["rows"] if r["key"] == k), None)
            cells.append("—" if r is None else f"{estimate(r['effect'], True)} ({p_text(r['p_holm'])})")
        lines.append(f"| {c['label']} | {' | '.join(cells)} |")
    return "\n".join(lines)


def control_row(m, control, key):
    c = next(c for c in m["controls"] if c["name"] == control)
    return next(r for r in c["rows"] if r["key"] == key)


CONDITIONS = [
    ("frt", "FRT, learning"),
    ("scratch", "scratch, learning"),
    ("frt_no_learning", "FRT's initial weights, no learning (β0 = 0)"),
    ("scratch_no_learning", "zeros, no learning (β0 = 0)"),
    ("actor_only", "FRT's actor, critic from zeros"),
    ("critic_only", "FRT's critic, actor from zeros"),
    ("shuffled", "FRT's values on permuted rules"),
]


def spread_table(prefix, seeds):
    lines = [
        "| seed | " + " | ".join(f"{HEADLINE_NAMES[k]}, FRT − scratch (Holm p)" for k in HEADLINE[:4]) + " |",
        "|---|" + "---:|" * 4,
    ]
    effects = defaultdict(list)
    for s in seeds:
        m = metrics(f"{prefix}_seed{s}")
        cells = []
        for k in HEADLINE[:4]:
            r = row(m, k)
            effects[k].append(r["effect"]["mean"])
            cells.append(f"{estimate(r['effect'], True)} ({p_text(r['p_holm'])})")
        lines.append(f"| {s} | {' | '.join(cells)} |")
    summary = []
    for k in HEADLINE[:4]:
        v = effects[k]
        mean = sum(v) / len(v)
        sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
        summary.append(f"{num(mean)} (sd {num(sd)})")
    lines.append(f"| mean over {len(seeds)} runs | {' | '.join(summary)} |")
    return "\n".join(lines)


def machine():
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return f"{os.cpu_count()} cores ({model}), {platform.system()}"


def commit():
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def seeds_present(prefix):
    return sorted(
        int(p.name.removeprefix(f"{prefix}_seed")) for p in RUNS.glob(f"{prefix}_seed*") if p.is_dir()
    )


def barrier(gamma):
    """β* = √(1 − γ²) + γ·arcsin γ − 1: games::chauffeur::barrier_capture_ratio."""
    return math.sqrt(1 - gamma * gamma) + gamma * math.asin(gamma) - 1


def critical_speed_ratio():
    """k* = sec θ with tan θ = θ + π (Newton's method), as tests/chauffeur_lake.rs."""
    theta = 1.3
    for _ in range(50):
        theta -= (math.tan(theta) - theta - math.pi) / (1 / math.cos(theta) ** 2 - 1)
    return 1 / math.cos(theta)


def sweep_size(name):
    """Trials per point, episodes per trial and the late window of sweep `name`, from its run.json."""
    config = json.loads((RUNS / name / "run.json").read_text())["config"]
    return (config["sweep"]["sweep"]["trials"], config["base"]["run"]["episodes"],
            config["sweep"]["metrics"]["window"])


def sweep_points(name, keys, metric):
    """Each point of sweep `name`: its values of `keys` and `metric`'s mean."""
    with open(RUNS / name / "sweep.csv", newline="") as f:
        return [(tuple(float(r[k]) for k in keys), float(r[f"{metric}_mean"])) for r in csv.DictReader(f)]


def crossing(points, level):
    """Where a curve of (x, y) points, x ascending, first crosses `level` (linear between
    points), None when it never does; the side it starts on says which way."""
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if (y0 - level) * (y1 - level) <= 0 and y0 != y1:
            return x0 + (level - y0) * (x1 - x0) / (y1 - y0)
    return None


def svg(path, width, height, body):
    path.write_text(
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'font-family="sans-serif" font-size="12">\n<rect width="100%" height="100%" fill="white"/>\n'
        + "\n".join(body) + "\n</svg>\n"
    )


def chauffeur_figure(points, window, file):
    """The late capture rate over γ × β as a heatmap, with the barrier β*(γ) drawn on it."""
    gammas = sorted({g for (g, _), _ in points})
    betas = sorted({b for (_, b), _ in points})
    dg, db = gammas[1] - gammas[0], betas[1] - betas[0]
    g_lo, g_hi = gammas[0] - dg / 2, gammas[-1] + dg / 2
    b_lo, b_hi = max(0.0, betas[0] - db / 2), betas[-1] + db / 2
    left, top, w, h = 60, 30, 400, 300
    x = lambda g: left + (g - g_lo) / (g_hi - g_lo) * w
    y = lambda b: top + h - (b - b_lo) / (b_hi - b_lo) * h
    body = [f'<text x="{left}" y="18">late capture rate (last {window} episodes), learned car and evader</text>']
    for (g, b), rate in points:
        shade = int(255 * (1 - rate))
        body.append(f'<rect x="{x(g - dg / 2):.1f}" y="{y(b + db / 2):.1f}" width="{w / len(gammas):.1f}" '
                    f'height="{h / len(betas):.1f}" fill="rgb({shade},{shade},255)"/>')
        body.append(f'<text x="{x(g):.1f}" y="{y(b) + 4:.1f}" text-anchor="middle" '
                    f'fill="{"white" if rate > 0.6 else "black"}">{rate:.2f}</text>')
    curve = [(g_lo + i * (g_hi - g_lo) / 100) for i in range(101)]
    line = " ".join(f"{x(g):.1f},{y(min(b_hi, barrier(g))):.1f}" for g in curve if g > 0)
    body.append(f'<polyline points="{line}" fill="none" stroke="red" stroke-width="2.5"/>')
    body.append(f'<text x="{x(g_lo) + 6:.1f}" y="{y(barrier(g_lo + 0.1)) - 8:.1f}" fill="red">'
                f'barrier β* = √(1−γ²) + γ·arcsin γ − 1: capture from every start above</text>')
    for g in gammas:
        body.append(f'<text x="{x(g):.1f}" y="{top + h + 16}" text-anchor="middle">{g:g}</text>')
    for b in betas:
        body.append(f'<text x="{left - 6}" y="{y(b) + 4:.1f}" text-anchor="end">{b:g}</text>')
    body.append(f'<text x="{left + w / 2}" y="{top + h + 34}" text-anchor="middle">speed ratio γ = v_E / v_P</text>')
    body.append(f'<text x="14" y="{top + h / 2}" transform="rotate(-90 14 {top + h / 2})" '
                'text-anchor="middle">capture ratio β = l / R</text>')
    svg(FIGURES / file, left + w + 20, top + h + 46, body)


def lake_figure(points, marks, window, file):
    """The late escape rate against k, with each (k, label) of `marks` drawn as a line."""
    left, top, w, h = 60, 30, 400, 240
    k_lo, k_hi = points[0][0], points[-1][0]
    x = lambda k: left + (k - k_lo) / (k_hi - k_lo) * w
    y = lambda r: top + h - r * h
    body = [f'<text x="{left}" y="18">late escape rate (last {window} episodes), learned lady, scripted runner</text>',
            f'<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="black"/>']
    for r in (0, 0.5, 1):
        body.append(f'<text x="{left - 6}" y="{y(r) + 4:.1f}" text-anchor="end">{r:g}</text>')
    for k, _ in points:
        body.append(f'<text x="{x(k):.1f}" y="{top + h + 16}" text-anchor="middle">{k:g}</text>')
    for n, (k, label) in enumerate(marks):
        dy = 14 * (n + 1)
        body.append(f'<line x1="{x(k):.1f}" y1="{top}" x2="{x(k):.1f}" y2="{top + h}" stroke="red" stroke-dasharray="5,3"/>')
        body.append(f'<text x="{x(k) + 4:.1f}" y="{top + dy}" fill="red">{label}</text>')
    line = " ".join(f"{x(k):.1f},{y(r):.1f}" for k, r in points)
    body.append(f'<polyline points="{line}" fill="none" stroke="blue" stroke-width="2"/>')
    body += [f'<circle cx="{x(k):.1f}" cy="{y(r):.1f}" r="3" fill="blue"/>' for k, r in points]
    body.append(f'<text x="{left + w / 2}" y="{top + h + 34}" text-anchor="middle">speed ratio k (runner over lady)</text>')
    svg(FIGURES / file, left + w + 20, top + h + 46, body)


def games_section():
    """The section on the two games whose answers are known in closed form."""
    out = []
    w = out.append
    w(GAMES_HEADING + "\n")
    w("Two of Isaacs' games, each with its answer known over a whole parameter range, say whether "
      "learning finds the optimal strategy (the games: docs/design.md; the analytic facts on the "
      "games alone, with scripted play: `crates/facl-core/tests/chauffeur_lake.rs`).\n")

    w("### The homicidal chauffeur: the learned capture boundary against the barrier\n")
    trials, episodes_run, window = sweep_size("sweep_chauffeur")
    w(f"`{command('sweep_chauffeur')}`: the car (turn rate at most v_P/R) and the evader (simple "
      f"motion) both learn, {trials} trials × {episodes_run} episodes per point; late: the last "
      f"{window} episodes. The car can capture from every start "
      "if and only if β > β*(γ) = √(1 − γ²) + γ·arcsin γ − 1 (red).\n")
    points = sweep_points("sweep_chauffeur", ["game.speed_ratio", "game.capture_ratio"], "rate_capture_last")
    chauffeur_figure(points, window, "chauffeur_capture.svg")
    w("![late capture rate over γ × β with the barrier](figures/chauffeur_capture.svg)\n")
    level = 0.9  # "nearly always": the level read as capture from every start
    w(f"The learned boundary at each γ: the β at which the late capture rate first reaches {level} "
      "(linear between grid points), against β*.\n")
    w("| γ | β* | learned boundary | learned − β* | capture rate at the largest β |")
    w("|---:|---:|---:|---:|---:|")
    gaps = []
    for g in sorted({g for (g, _), _ in points}):
        curve = sorted((b, r) for (gg, b), r in points if gg == g)
        learned = curve[0][0] if curve[0][1] >= level else crossing(curve, level)
        if learned is None:
            text, gap = f"none (never {level} up to β = {curve[-1][0]:g})", "—"
        else:
            first = curve[0][1] >= level
            text = f"≤ {learned:g}" if first else num(learned, 3)
            gap = num(learned - barrier(g), 2)
            gaps.append((g, learned - barrier(g), first))
        w(f"| {g:g} | {num(barrier(g), 3)} | {text} | {gap} | {num(curve[-1][1], 3)} |")
    never = [g for g in sorted({g for (g, _), _ in points}) if g not in [x for x, _, _ in gaps]]
    step = sorted({b for (_, b), _ in points})[1] - sorted({b for (_, b), _ in points})[0]
    w("")
    if gaps:
        w(f"Where the learned car reaches a capture rate of {level}, its boundary lies "
          f"{num(min(d for _, d, _ in gaps), 2)} to {num(max(d for _, d, _ in gaps), 2)} in β from the "
          "barrier. ")
    near = [g for g, d, _ in gaps if abs(d) <= step]
    low = [g for g, d, _ in gaps if d < -step]
    high = [g for g, d, _ in gaps if d > step]
    said = lambda gs: ", ".join(f"{g:g}" for g in gs)
    if near:
        w(f"At γ = {said(near)} it is within one grid step ({step:g}) of β*: at this grid's "
          "resolution learning reaches the optimum's boundary there (above β* the car learns to "
          "capture; a boundary below β* means the learned evader does not find the escape the "
          "barrier leaves it). ")
    if low:
        w(f"At γ = {said(low)} the car captures nearly always below the barrier, where an evader "
          "playing well escapes from some starts: the learned evader stops short of the optimum (it "
          "runs from the car instead of keeping inside its turning circle). ")
    if high:
        w(f"At γ = {said(high)} the car needs β well above β* to capture: the learned car stops "
          "short of the optimum. ")
    if never:
        w(f"At γ = {said(never)} the learned car never reaches {level}, even above the barrier where "
          "capture is guaranteed: the optimum is not reached, and the failure is the car's — against "
          "a fast evader it must first turn away to come round (the swerve the barrier describes), "
          "which a car rewarded for closing the distance each step does not find.")
    w("")

    m = metrics("chauffeur_frt")
    r, j, a = row(m, "time_to_threshold"), row(m, "jumpstart"), row(m, "asymptotic")
    c = row(m, "rate_capture_last")
    w(f"FRT within the game, one evader → two (`{command('chauffeur_frt')}`; steps per episode): "
      f"time to threshold {estimate(r['frt'])} with FRT against {estimate(r['scratch'])} from scratch "
      f"(FRT − scratch {estimate(r['effect'], True)}, Holm p {p_text(r['p_holm'])}); jumpstart "
      f"{estimate(j['effect'], True)}; asymptote {estimate(a['effect'], True)}; late capture rate "
      f"{num(c['frt']['mean'], 3)} with FRT, {num(c['scratch']['mean'], 3)} from scratch.\n")
    last = m["episodes"] - 1
    w(figures_block("chauffeur_frt", "chauffeur_frt", [f"scratch_episode{last}", f"frt_episode{last}"],
                    f"The homicidal chauffeur, 1 car against 2 evaders, episode {last}: from scratch (left), with FRT (right)"))

    w("### The lady in the lake: the learned escape boundary against π + 1 and k*\n")
    k_naive, k_star = math.pi + 1, critical_speed_ratio()
    game = json.loads((RUNS / "sweep_lake" / "run.json").read_text())["config"]["base"]["game"]
    trials, episodes_run, window = sweep_size("sweep_lake")
    start = math.hypot(*game["lady_start"]) / game["radius"]
    k_dash = math.pi / (1 - start)
    w(f"`{command('sweep_lake')}`: the lady learns, the runner runs the shorter arc toward her polar "
      f"angle; {trials} trials × {episodes_run} episodes per point, late: the last {window}. She can escape if and only if k < k* = {num(k_star, 7)} "
      f"(tan θ = θ + π, k* = sec θ); the naive plan (out to r/k keeping the runner opposite, then "
      f"straight out) only for k < π + 1 = {num(k_naive, 7)}; a straight dash from her start "
      f"({num(start, 3)}·r from the centre, the runner opposite) only for k < π/(1 − {num(start, 3)}) = "
      f"{num(k_dash, 4)}.\n")
    lake = sorted((k, r) for (k,), r in sweep_points("sweep_lake", ["game.speed_ratio"], "rate_escape_last"))
    lake_figure(lake, [(k_dash, "straight dash from the start"), (k_naive, "π + 1: naive plan"),
                       (k_star, "k*: J-shaped plan")], window, "lake_escape.svg")
    w("![late escape rate against k, with π + 1 and k* marked](figures/lake_escape.svg)\n")
    caps = dict((k, r) for (k,), r in sweep_points("sweep_lake", ["game.speed_ratio"], "rate_cap_last"))
    w("| k | late escape rate | late cap rate (still swimming at the step cap) | an escape possible by |")
    w("|---:|---:|---:|---|")
    for k, rate in lake:
        plan = ("a straight dash" if k < k_dash else "the naive plan" if k < k_naive
                else "the J-shaped plan" if k < k_star else "no plan")
        w(f"| {k:g} | {num(rate, 3)} | {num(caps[k], 3)} | {plan} |")
    half = crossing(lake, 0.5)
    best = max(lake, key=lambda t: t[1])
    stalls = sum(caps.values()) / len(caps)
    w("")
    if half is not None:
        w(f"The learned boundary (late escape rate 0.5) is at k = {num(half, 3)}: "
          f"{num(half - k_dash, 2)} from the straight dash's {num(k_dash, 4)}, "
          f"{num(half - k_naive, 2)} from π + 1 and {num(half - k_star, 2)} from k*.")
        if abs(half - k_dash) < abs(half - k_naive):
            w("Learning stops short of the naive plan: the lady learns the straight dash from where "
              "she starts, which pays within a second (tens of steps), and not the move out to r/k "
              "with the runner kept opposite, whose worth shows only at a landing seconds later, far "
              "beyond the discount's horizon, while every step of it on the way pays nothing more "
              "than staying put. The J-shaped plan, which needs the runner committed to the long way "
              "round before she leaves the r/k circle, is further still.")
        elif abs(half - k_naive) <= abs(half - k_star):
            w("Learning reaches the naive plan and stops there: the J-shaped plan needs the runner "
              "committed to the long way round before she leaves the r/k circle, a state the naive "
              "plan never visits.")
        else:
            w("Learning reaches the optimum's boundary.")
        w("")
    else:
        w(f"The late escape rate never reaches 0.5 on [{lake[0][0]:g}, {lake[-1][0]:g}] (at most "
          f"{num(best[1], 3)}, at k = {best[0]:g}): there is no learned boundary to set against π + 1 "
          f"or k*, and learning stops short of even a straight dash.")
    if stalls > 0.5:
        w(f"Over the grid she stays in the lake to the step cap in {num(stalls, 3)} of the late "
          "episodes, which the critic bootstraps: staying beats a landing she expects to lose.")
    w("")

    m = metrics("lake_frt")
    r, e = row(m, "time_to_threshold"), row(m, "rate_escape_last")
    w(f"FRT within the game, a coarse rule base → a fine one (`{command('lake_frt')}`; her return): "
      f"time to threshold FRT − scratch {estimate(r['effect'], True)} (Holm p {p_text(r['p_holm'])}); "
      f"late escape rate {num(e['frt']['mean'], 3)} with FRT, {num(e['scratch']['mean'], 3)} from scratch.")
    if r["p_holm"] is not None and r["p_holm"] <= ALPHA:
        w("FRT reaches the threshold " + ("later" if r["effect"]["mean"] > 0 else "sooner") + " than "
          "learning from scratch (marked): " + ("the coarse lady's rules, spread over the fine grid, "
                                              "start her on a worse plan than zeros do." if r["effect"]["mean"] > 0
                                              else "the coarse rules carry over."))
    w("")
    last = m["episodes"] - 1
    w(figures_block("lake_frt", "lake_frt", [f"scratch_episode{last}", f"frt_episode{last}"],
                    f"The lady in the lake, fine rule base, episode {last}: from scratch (left), with FRT (right)"))
    return out


def main():
    FIGURES.mkdir(parents=True, exist_ok=True)
    if GAMES_ONLY:
        text = OUT.read_text()
        before, _, after = text.partition(GAMES_HEADING)
        rest = after.split("\n## ", 1)
        tail = "\n## " + rest[1] if len(rest) == 2 else ""
        OUT.write_text(before + "\n".join(games_section()) + "\n" + tail)
        return
    out = []
    w = out.append
    w("# Results\n")
    w(
        f"Written by `scripts/results` (this file is generated: edit `scripts/results.py`) at commit "
        f"`{commit()}`, on {machine()}, CPU path; the whole script took {ELAPSED} s. Each table "
        "names the command that made it; every run's files are in the script's output directory. "
        "Intervals are 95% studentized-bootstrap intervals over trials; p is the paired sign-flip "
        "test (time to threshold: the bootstrap-t test), adjusted by Holm over each report's rows; "
        "\"marked\" means Holm p ≤ 0.05 (docs/statistics.md). Where the paper and the defaults "
        "differ: docs/design.md.\n"
    )

    # Learning works.
    run = episodes("learning")[""]
    control = episodes("learning_control")[""]
    w("## Learning works: pursuit 1v1\n")
    w(f"`{command('learning')}` and its no-learning control `{command('learning_control')}` (the "
      "critic learns, the actor stays at 0: the evader goes straight, with decaying noise).\n")
    w("| | episodes | escape | capture | cap | steps | steps per escape | return |")
    w("|---|---|---:|---:|---:|---:|---:|---:|")
    for label, rows in [("learner", run), ("control (β0 = 0)", control)]:
        for lo, hi in [(0, 99), (900, 999)]:
            s = window_summary(rows, lo, hi)
            w(f"| {label} | {lo}–{hi} | {num(s['rate'].get('escape', 0), 3)} | "
              f"{num(s['rate'].get('capture', 0), 3)} | {num(s['rate'].get('cap', 0), 3)} | "
              f"{num(s['steps'])} | {num(s['steps_escape'])} | {num(s['return'])} |")
    optimum = math.ceil((15 - math.sqrt(50)) / (1.2 * 0.1 - 0.1 * 1.0))
    late = window_summary(run, 900, 999)["steps_escape"]
    w(f"\nThe straight-line optimum from the start is ⌈(15 − √50)/0.02⌉ = {optimum} steps; the "
      f"learned evader ends at {num(late)} steps per escape, {num(100 * (late / optimum - 1), 2)}% "
      "above it.\n")

    pursuit_seeds = seeds_present("pursuit")
    territory_seeds = seeds_present("territory")
    p1, t1 = metrics("pursuit_seed1"), metrics("territory_seed1")
    pe, te = episodes("pursuit_seed1"), episodes("territory_seed1")

    # Claim by claim.
    def steps_at(by, condition, episode):
        return window_summary(by[condition], episode - 10, episode + 9)["steps"]

    tt, tot = row(p1, "time_to_threshold"), row(p1, "total")
    ttt = row(t1, "time_to_threshold")
    escape_last = row(p1, "rate_escape_last")
    heading = [metrics(f"territory_heading_seed{s}") for s in (1, 2, 3)]
    heading_effects = [row(m, "time_to_threshold")["effect"]["mean"] for m in heading]
    heading_marked = sum(verdict(row(m, "time_to_threshold"), -1) for m in heading)
    claims = [
        ("Pursuit 1v1 → 1v3: FRT converges to the escape policy faster (§4.1.2, Figs. 7, 8)",
         "no number (curves)",
         f"time to threshold {estimate(tt['effect'], True)} episodes, Holm p {p_text(tt['p_holm'])}",
         verdict(tt, -1), ""),
        ("Pursuit: the agent accumulates more reward with FRT (area under the curve, Figs. 7, 8)",
         "no number (curves)",
         f"total reward {estimate(tot['effect'], True)}, Holm p {p_text(tot['p_holm'])}",
         verdict(tot, +1),
         "FRT's first episodes are long escapes that pay the step penalty (0.6 per step) every "
         "step, where scratch is caught quickly; the area counts them"),
        ("Pursuit: at episode 500 the evader escapes in ≈ 350 steps with FRT, ≈ 400 without (Figs. 9, 10)",
         "350 vs 400 steps",
         f"{num(steps_at(pe, 'frt', 500))} vs {num(steps_at(pe, 'scratch', 500))} steps (episodes 490–509)",
         False,
         "the paper gives no starts; from these the fastest straight escape takes 656 steps"),
        ("Pursuit: both conditions converge to escaping the three pursuers (Fig. 6)",
         "escape",
         f"escape rate, last 50 episodes: {num(escape_last['frt']['mean'], 3)} with FRT, "
         f"{num(escape_last['scratch']['mean'], 3)} from scratch",
         escape_last["frt"]["mean"] >= 0.95 and escape_last["scratch"]["mean"] >= 0.95, ""),
        ("Territory 1v1 → 1v2: with FRT the equilibrium is reached considerably faster (§4.2.2, Figs. 13, 14)",
         "no number (curves)",
         f"time to threshold in steps per episode {estimate(ttt['effect'], True)} episodes, Holm p "
         f"{p_text(ttt['p_holm'])}",
         verdict(ttt, -1), ""),
        ("Territory: at episode 300 the agents do notably better with FRT (Figs. 15, 16)",
         "no number (trajectories)",
         f"{num(steps_at(te, 'frt', 300))} vs {num(steps_at(te, 'scratch', 300))} steps per episode "
         "(episodes 290–309)",
         steps_at(te, "frt", 300) < steps_at(te, "scratch", 300), ""),
        ("Territory, heading-action variant (not the paper's game): FRT speeds learning up",
         "—",
         "time to threshold " + ", ".join(num(x) for x in heading_effects) + " episodes over seeds 1–3",
         heading_marked == 3,
         f"{heading_marked} of 3 seeds marked: an agent that can reverse at once needs little of "
         "the source's steering"),
    ]
    w("## The paper's claims, one by one\n")
    w(f"Seed 1, 30 trials per condition (`{command('pursuit_seed1')}`, "
      f"`{command('territory_seed1')}`, `{command('territory_heading_seed1')}` with seeds 1–3).\n")
    w("| the paper's claim | the paper's number | this engine | reproduced? | why not |")
    w("|---|---|---|:---:|---|")
    for claim, paper, here, ok, why in claims:
        w(f"| {claim} | {paper} | {here} | {'yes' if ok else 'no'} | {'' if ok else why} |")
    w("")

    # Pursuit.
    w("## Pursuit–evasion: evader 490 → 1,176,490 rules\n")
    w(f"`{command('pursuit_seed1')}`: {p1['pairs']} trial pairs, threshold {num(p1['threshold'])} "
      f"(return; reached by {p1['reached_frt']} with FRT and {p1['reached_scratch']} from scratch).\n")
    w(rows_table(p1) + "\n")
    w(survival_line(p1) + "\n")
    w("Every target condition, last 50 episodes (the no-learning controls train both conditions "
      "again with β0 = 0 on the same seeds):\n")
    w(controls_table(p1, CONDITIONS, ["escape", "capture", "cap"]) + "\n")
    last = {c: last_window(p1, c, "steps_last") for c, _ in CONDITIONS}
    if last["scratch_no_learning"] is not None:
        slowest_learner = max(last["frt"], last["scratch"])
        w(f"{'Neither learner' if slowest_learner > last['scratch_no_learning'] else 'Not every learner'} "
          f"ends as fast as the evader that never learns: {num(last['frt'])} steps with FRT and "
          f"{num(last['scratch'])} from scratch, against {num(last['scratch_no_learning'])} for zero "
          f"weights (straight ahead with decaying noise) and 656 for the fastest straight line. "
          "The return threshold rewards escaping at all, which FRT's start already does "
          "(the controls below measure how much of the saved time is learning in the target).\n")
    w("**What explains the gain.** Each control against FRT with learning, paired by trial "
      "(positive time: the control is slower to the threshold):\n")
    w(controls_effects(p1) + "\n")
    frozen_tt = control_row(p1, "frt_no_learning", "time_to_threshold")
    actor_tt = control_row(p1, "actor_only", "time_to_threshold")
    critic_tt = control_row(p1, "critic_only", "time_to_threshold")
    w(f"Frozen FRT (the target's actor never learns) − FRT with learning: "
      f"{estimate(frozen_tt['effect'], True)} episodes to the return threshold (Holm p "
      f"{p_text(frozen_tt['p_holm'])}), against the {num(-tt['effect']['mean'])} episodes FRT saves "
      f"over scratch: {'most' if frozen_tt['effect']['mean'] < -0.5 * tt['effect']['mean'] else 'little'} "
      "of the speed-up to this threshold is the source's head start, not learning in the target. "
      f"FRT's actor alone − full FRT: {estimate(actor_tt['effect'], True)} episodes; its critic "
      f"alone: {estimate(critic_tt['effect'], True)}; the source's values on shuffled rules: "
      f"{estimate(control_row(p1, 'shuffled', 'time_to_threshold')['effect'], True)}. The outcome "
      "threshold below asks instead when the escape rate reaches 0.9 and stays there.\n")
    po = metrics("pursuit_outcome_threshold")
    po_tt = row(po, "time_to_threshold")
    po_frozen = control_row(po, "frt_no_learning", "time_to_threshold")
    w(f"With the outcome threshold (`{command('pursuit_outcome_threshold')}`): FRT − scratch "
      f"{estimate(po_tt['effect'], True)} episodes (Holm p {p_text(po_tt['p_holm'])}); frozen FRT − "
      f"FRT {estimate(po_frozen['effect'], True)} (Holm p {p_text(po_frozen['p_holm'])}).\n")
    w("Frozen FRT − FRT, time to the return threshold, over the independent runs:\n")
    w("| seed | frozen FRT − FRT (Holm p) | FRT − scratch (Holm p) |")
    w("|---|---:|---:|")
    for seed in pursuit_seeds:
        m = metrics(f"pursuit_seed{seed}")
        f, t = control_row(m, "frt_no_learning", "time_to_threshold"), row(m, "time_to_threshold")
        w(f"| {seed} | {estimate(f['effect'], True)} ({p_text(f['p_holm'])}) | "
          f"{estimate(t['effect'], True)} ({p_text(t['p_holm'])}) |")
    w("")
    w(figures_block("pursuit_seed1", "pursuit", ("frt_episode500", "scratch_episode500"),
                    "Trial 0 at episode 500, with FRT (left) and from scratch (right)."))

    # Territory.
    w("## Guarding a territory: invader 490 → 24,010 rules, the paper's game (turn rate)\n")
    w(f"`{command('territory_seed1')}`: {t1['pairs']} trial pairs, threshold "
      f"{num(t1['threshold'])} steps per episode (reached by {t1['reached_frt']} with FRT and "
      f"{t1['reached_scratch']} from scratch).\n")
    w(rows_table(t1) + "\n")
    w(survival_line(t1) + "\n")
    w(controls_table(t1, CONDITIONS, ["capture", "reach", "cap"]) + "\n")
    frozen = last_window(t1, "frt_no_learning", "steps_last")
    learned = last_window(t1, "frt", "steps_last")
    if frozen is not None:
        w(f"Steps per episode reward ending the game, not playing it well: the frozen FRT weights end "
          f"episodes in {num(frozen)} steps on average over the last {t1['options']['window']} "
          f"episodes, learning FRT in "
          f"{num(learned)}. Read the territory speed-up with the capture rate and the distance from "
          "the rational capture point beside it.\n")
    w("**What explains the gain**, each control against FRT with learning:\n")
    w(controls_effects(t1) + "\n")
    w(figures_block("territory_seed1", "territory", ("source_episode599", "frt_episode300"),
                    "The 1v1 source at its last episode (left) and the 1v2 target with FRT at "
                    "episode 300 (right), trial 0."))

    # Spread.
    w("## The headline effects over independent runs\n")
    w(f"The same experiments on seeds {', '.join(map(str, pursuit_seeds))} (`--seed S`), 30 trials each.\n")
    w("**Pursuit–evasion**\n")
    w(spread_table("pursuit", pursuit_seeds) + "\n")
    w("**Guarding a territory**\n")
    w(spread_table("territory", territory_seeds) + "\n")

    # The paper's n.
    w("## At the paper's 10 trials\n")
    families = []
    for name, label in [("pursuit_n10", "Pursuit"), ("territory_n10", "Territory")]:
        m = metrics(name)
        r = row(m, "time_to_threshold")
        marked = sum(x["significant"] for x in m["rows"])
        families.append(m["holm_family"])
        w(f"- {label} (`{command(name)}`): time to threshold {estimate(r['effect'], True)}, Holm p "
          f"{p_text(r['p_holm'])}; {marked} of {len(m['rows'])} rows marked.")
    w(f"\nWith 10 pairs the smallest sign-flip p is 2/2¹⁰ = 0.002, so Holm over a report's "
      f"{min(families)}–{max(families)} tested rows (its controls' tables included) can mark only "
      "effects on which almost every pair agrees (docs/statistics.md).\n")

    # Variants.
    w("## Territory variants (not the paper's game)\n")
    w("| experiment | seed | time to threshold FRT − scratch (Holm p) | asymptote FRT − scratch (Holm p) | capture rate, last 50, FRT / scratch |")
    w("|---|---|---:|---:|---:|")
    variants = [(f"territory_heading_seed{s}", "heading action", s) for s in (1, 2, 3)]
    variants.append(("territory_relative_seed1", "relative bearings, periodic inputs", 1))
    for name, label, s in variants:
        m = metrics(name)
        r, a, c = row(m, "time_to_threshold"), row(m, "asymptotic"), row(m, "rate_capture_last")
        w(f"| {label} (`{command(name)}`) | {s} | {estimate(r['effect'], True)} ({p_text(r['p_holm'])}) | "
          f"{estimate(a['effect'], True)} ({p_text(a['p_holm'])}) | "
          f"{num(c['frt']['mean'], 3)} / {num(c['scratch']['mean'], 3)} |")
    w("")

    # Selective and multi-source.
    w("## Selective and multi-source FRT (pursuit, seed 1)\n")
    w("| transfer | command | time to threshold with FRT | FRT − scratch (Holm p) | jumpstart FRT − scratch | asymptote FRT − scratch |")
    w("|---|---|---:|---:|---:|---:|")
    for name, label in [("pursuit_seed1", "all source rules (the paper)"),
                        ("pursuit_selective", "selective: only rules learning updated"),
                        ("pursuit_multisource", "multi-source: the 1v1 rules for each pursuer, averaged")]:
        m = metrics(name)
        r, j, a = row(m, "time_to_threshold"), row(m, "jumpstart"), row(m, "asymptotic")
        w(f"| {label} | `{command(name)}` | {estimate(r['frt'])} | {estimate(r['effect'], True)} "
          f"({p_text(r['p_holm'])}) | {estimate(j['effect'], True)} | {estimate(a['effect'], True)} |")
    w("")

    # Sweeps.
    w("## Sweeps\n")
    for name, title in [
        ("sweep_penalty", "The step penalty of the 1v1 task"),
        ("sweep_territory_sigma", "Guarding a territory: the target's exploration noise σ0"),
        ("sweep_pursuit_gamma", "Pursuit: the target's γ and σ decay"),
        ("sweep_transfer", "Pursuit: the target's step penalty"),
    ]:
        report = (RUNS / name / "report.md").read_text()
        best = report.split("## Best point", 1)[1].split("## Points", 1)[0].strip()
        table = "## Points" + report.split("## Points", 1)[1].split("Every metric with", 1)[0]
        w(f"### {title}\n")
        w(f"`{command(name)}`.\n")
        w(best + "\n")
        w(table.replace("## Points", "").strip() + "\n")
        for png in sorted((RUNS / name).glob("*.png")):
            as_name = f"{name}.png" if png.name == "sweep.png" else f"{name}_{png.name}"
            w(f"![{title}]({copy_figure(name, png.name, as_name)})\n")
    out += games_section()
    OUT.write_text("\n".join(out) + "\n")


main()
