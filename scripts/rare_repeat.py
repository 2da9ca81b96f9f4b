#!/usr/bin/env python3
"""Fly a [rare_event] campaign again under other seeds and check its stated
error against the spread of the repetitions (issue #18: an estimate whose
stated error does not match repeated runs is the failure to look for).

    python3 scripts/rare_repeat.py campaigns/rare/hover-gust-is.toml \
        --reps 10 --reference 7.7e-4 [--gauntlet PATH] [--out DIR]

Repetition k is the spec with `seed = FIRST + k` (default FIRST 1001) and its
own directory under --out (default runs/repeat-<name>); a repetition already
finished there is read, not flown again. Per repetition it prints p̂, the
stated CoV and 95 % interval, whether the estimator trusts it, its effective
sample size (importance sampling), whether the interval holds --reference,
and p̂ split by outcome: vehicle lost or not (from the final stage's rows,
importance sampling). Then the mean, the empirical CoV against the mean
stated one, and the coverage. Needs polars (the CI venv has it).
"""
import argparse
import glob
import json
import os
import re
import statistics
import subprocess
import sys

import polars as pl


def spec_with_seed(text: str, seed: int, name: str) -> str:
    text, n = re.subn(r"(?m)^seed\s*=.*$", f"seed = {seed}", text)
    if n != 1:
        sys.exit("the spec needs exactly one top-level `seed = ...` line")
    return re.sub(r'(?m)^name\s*=.*$', f'name = "{name}"', text, count=1)


def finished(d: str) -> bool:
    try:
        with open(os.path.join(d, "campaign.json")) as f:
            return (json.load(f).get("rare") or {}).get("finished", False)
    except FileNotFoundError:
        return False


def by_outcome(d: str) -> tuple[float, float] | None:
    """p̂'s parts from lost vehicles and from the other failures (importance
    sampling's final stage; None for another method)."""
    df = pl.concat(
        [pl.read_parquet(f) for f in sorted(glob.glob(os.path.join(d, "runs", "*.parquet")))],
        how="diagonal_relaxed",
    )
    fin = df.filter(pl.col("rare_final"))
    if fin.height == 0:
        return None
    x = fin.with_columns(((pl.col("margin") < 0) * pl.col("rare_log_weight").exp()).alias("x"))
    lost = x.filter(pl.col("outcome") != "completed")["x"].sum() / fin.height
    other = x.filter(pl.col("outcome") == "completed")["x"].sum() / fin.height
    return lost, other


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=1001)
    ap.add_argument("--reference", type=float, required=True, help="the p_fail the intervals should hold")
    ap.add_argument("--gauntlet", default="gauntlet")
    ap.add_argument("--campaigns", default="campaigns")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    text = open(a.spec).read()
    name = re.search(r'(?m)^name\s*=\s*"([^"]+)"', text).group(1)
    out = a.out or os.path.join("runs", f"repeat-{name}")
    os.makedirs(out, exist_ok=True)
    rows = []
    for k in range(a.reps):
        seed = a.first_seed + k
        d = os.path.join(out, f"seed-{seed}")
        if not finished(d):
            spec = os.path.join(out, f"seed-{seed}.toml")
            with open(spec, "w") as f:
                f.write(spec_with_seed(text, seed, f"{name}-seed-{seed}"))
            print(f"repetition {k + 1}/{a.reps}: seed {seed}, flying into {d}", file=sys.stderr)
            done = subprocess.run(
                [a.gauntlet, "campaign", "run", spec, "--campaigns", a.campaigns, "--out", d],
                capture_output=True,
                text=True,
            )
            if done.returncode != 0:
                sys.exit(f"seed {seed}: gauntlet campaign run failed:\n{done.stderr[-2000:]}")
        rare = json.load(open(os.path.join(d, "campaign.json")))["rare"]
        if len(rare["strata"]) != 1:
            sys.exit("one fault stratum only: the per-stratum figures below assume it")
        s = rare["strata"][0]
        split = by_outcome(d)
        trusted = bool(s.get("converged")) and s.get("reliable", True) is not False
        rows.append(
            dict(
                seed=seed,
                p=s["p"],
                cov=s["cov"],
                lower95=s["lower95"],
                upper95=s["upper95"],
                trusted=trusted,
                ess=s.get("effective_sample_size"),
                holds=s["lower95"] <= a.reference <= s["upper95"],
                split=split,
            )
        )
    print("| seed | p̂ | CoV | 95 % interval | trusted | ESS | holds reference | p̂ lost vehicle | p̂ other |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ess = "–" if r["ess"] is None else f"{r['ess']:.0f}"
        split = "– | –" if r["split"] is None else f"{r['split'][0]:.2e} | {r['split'][1]:.2e}"
        print(
            f"| {r['seed']} | {r['p']:.3e} | {r['cov']:.3f} | [{r['lower95']:.3e}, {r['upper95']:.3e}] | "
            f"{'yes' if r['trusted'] else 'no'} | {ess} | {'yes' if r['holds'] else 'no'} | {split} |"
        )
    ps = [r["p"] for r in rows]
    mean = statistics.mean(ps)
    empirical = statistics.stdev(ps) / mean if len(ps) > 1 else float("nan")
    stated = statistics.mean(r["cov"] for r in rows)
    held = sum(r["holds"] for r in rows)
    trusted_held = sum(r["holds"] for r in rows if r["trusted"])
    n_trusted = sum(r["trusted"] for r in rows)
    print(
        f"\nmean p̂ {mean:.3e} (reference {a.reference:.3e}); empirical CoV {empirical:.3f}, "
        f"mean stated CoV {stated:.3f} (ratio {empirical / stated:.2f}); "
        f"intervals holding the reference {held}/{len(rows)}; trusted {n_trusted}, of which {trusted_held} hold it"
        + (
            ""
            if any(r["split"] is None for r in rows)
            else f"; mean p̂ from lost vehicles {statistics.mean(r['split'][0] for r in rows):.2e}"
        )
    )


if __name__ == "__main__":
    main()
