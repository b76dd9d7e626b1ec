#!/usr/bin/env python3
"""Writes docs/results.md from the runs of scripts/results (their metrics.json, episodes.csv,
sweep.csv and report.md) and copies the figures it shows into docs/figures/.

    python3 scripts/results.py RUNS RESULTS_MD FIGURES_DIR ELAPSED_SECONDS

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


def main():
    FIGURES.mkdir(parents=True, exist_ok=True)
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
    OUT.write_text("\n".join(out) + "\n")


main()
