"""One benchmark run: build the jobs, run them, write ``report.md``, ``results.json``, the
figures and the dataset export into one folder (what ``rlslm-bench`` does)."""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from rlslm_ros.core.jsonable import to_jsonable
from rlslm_ros.core.params import DEFAULT_SIGMA, PAPER_SIGMA
from rlslm_ros.evaluation.crowd_report import crowd_markdown, crowd_summary
from rlslm_ros.evaluation.dataset import export_dataset
from rlslm_ros.evaluation.paper import PaperConfig, paper_jobs, paper_sections
from rlslm_ros.evaluation.report import (
    SWEPT_METHODS,
    pareto_for,
    pareto_points,
    pareto_sweep,
    plot_pareto,
    plot_pareto_sweep,
    plot_paths_grid,
    suite_table,
    summarise_records,
    sweep_label,
    sweep_points,
)
from rlslm_ros.evaluation.runner import HEAVY_METHODS, Job, run_jobs
from rlslm_ros.evaluation.stats import PARETO_LENGTH_TOLERANCE
from rlslm_ros.evaluation.suites import Suite, parse_suites
from rlslm_ros.methods import BASELINE_METHODS, METHODS, MethodOptions, benchmark_methods

__all__ = ["BenchConfig", "run_bench", "plan_jobs", "estimate_cpu_seconds", "DEFAULT_POLICIES", "CROWD_POLICIES",
           "DEFAULT_SUITES",
           "QUICK_SUITES", "QUICK_LIMIT", "QUICK_PER_SCENARIO_STEPS", "RESULTS_FORMAT", "PARETO_SIGMAS",
           "QUICK_PARETO_SIGMAS"]

DEFAULT_POLICIES = benchmark_methods()
# On the CrowdNav suites: the generalist, the previous (static) one, the reactive robots, the
# straight line, and the oracle that knows the crowd's future (a reference).
CROWD_POLICIES = ("rlslm", "rlslm-static", "orca-robot", "socialforce-robot", "straight", "oracle")
DEFAULT_SUITES = ("single,multi,hrsc,mld,random:50,buildings,near_walls,crowdnav_circle,crowdnav_square,"
                  "crowdnav_circle_10,crowdnav_square_10")
# --quick: a handful of scenes per suite and a token training budget (bounded to minutes).
QUICK_SUITES = "single,multi,hrsc,mld,random:3,buildings:6,crowdnav_circle:3"
QUICK_LIMIT = 3
QUICK_PER_SCENARIO_STEPS = 300
QUICK_PAPER_LIMIT = 2
# The Pareto sweep's extra sigmas for rlslm and the oracle (the generalist covers [0, 24]).
PARETO_SIGMAS = (1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 24.0)
QUICK_PARETO_SIGMAS = (16.0,)
RESULTS_FORMAT = "rlslm-bench-results/1"
SUMMARY_FORMAT = "rlslm-bench-summary/1"


def machine_facts() -> dict[str, Any]:
    """Where a run ran: machine, cores, Python, the package version and the git commit (when known)."""
    import os
    import subprocess

    from rlslm_ros import __version__

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent,
                                capture_output=True, text=True, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {"machine": platform.machine(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "package_version": __version__, "commit": commit,
            "date": time.strftime("%Y-%m-%d")}


@dataclass(frozen=True)
class BenchConfig:
    """Everything one run needs.

    :param out_dir: output folder
    :param policies: method names for the main benchmark
    :param crowd_policies: method names for the CrowdNav suites
    :param suites: suite specs (see :mod:`rlslm_ros.evaluation.suites`)
    :param sigma: social weight of the main benchmark
    :param limit: at most this many scenes per suite (None: all)
    :param options: settings of the learned methods
    :param bench: run the main benchmark (False with ``--paper-only``)
    :param paper: also run the paper's experiments with this config (None: skip)
    :param pareto_sigmas: extra sigmas at which rlslm and the oracle (those of ``policies``) run
        on the generated suites, for the Pareto sweep; () runs none
    :param workers: process-pool size
    :param ray_address: run on Ray instead
    :param progress: show a progress bar
    :param quick: the bounded quick mode (noted in the report)
    :param command: the command line, for the report
    """

    out_dir: Path
    policies: tuple[str, ...] = DEFAULT_POLICIES
    crowd_policies: tuple[str, ...] = CROWD_POLICIES
    suites: str = DEFAULT_SUITES
    sigma: float = PAPER_SIGMA
    limit: int | None = None
    options: MethodOptions = MethodOptions()
    bench: bool = True
    paper: PaperConfig | None = None
    pareto_sigmas: tuple[float, ...] = PARETO_SIGMAS
    workers: int = 2
    ray_address: str | None = None
    progress: bool = True
    quick: bool = False
    command: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)


def _check_policies(policies: Sequence[str]) -> None:
    """:raises ValueError: on an empty list or an unknown method."""
    unknown = [p for p in policies if p not in METHODS]
    if unknown:
        raise ValueError(f"unknown policy {unknown[0]!r}; expected some of {', '.join(METHODS)}")
    if not policies:
        raise ValueError("no policies given")


def _bench_jobs(cfg: BenchConfig, suites: Sequence[Suite]) -> list[Job]:
    def options(suite: Suite) -> MethodOptions:
        return replace(cfg.options, person_collisions=suite.person_collisions)

    jobs = [Job("bench", suite.name, scene, policy, cfg.sigma, "full", options(suite))
            for suite in suites if not suite.crowd for scene in suite.scenarios for policy in cfg.policies
            if suite.per_scene_training or policy not in HEAVY_METHODS]
    jobs += [Job("crowdnav", suite.name, scene, policy, cfg.sigma, "full", options(suite), max_steps=suite.max_steps)
             for suite in suites if suite.crowd for scene in suite.scenarios for policy in cfg.crowd_policies]
    # rlslm at the default comfort weight, beside the main tables' sigma, on every lattice suite
    # and every CrowdNav suite
    default_row = "rlslm" in cfg.policies and cfg.sigma != DEFAULT_SIGMA
    if default_row:
        jobs += [Job("bench", suite.name, scene, "rlslm", DEFAULT_SIGMA, "full", options(suite),
                     default_label())
                 for suite in suites if not suite.crowd for scene in suite.scenarios]
    if "rlslm" in cfg.crowd_policies and cfg.sigma != DEFAULT_SIGMA:
        jobs += [Job("crowdnav", suite.name, scene, "rlslm", DEFAULT_SIGMA, "full", options(suite), default_label(),
                     max_steps=suite.max_steps)
                 for suite in suites if suite.crowd for scene in suite.scenarios]
    swept = [p for p in SWEPT_METHODS if p in cfg.policies]
    jobs += [Job("pareto", suite.name, scene, policy, float(sigma), "full", options(suite),
                 sweep_label(policy, sigma))
             for sigma in cfg.pareto_sigmas if float(sigma) != cfg.sigma
             for suite in suites if suite.generated for scene in suite.scenarios for policy in swept
             if not (default_row and policy == "rlslm" and float(sigma) == DEFAULT_SIGMA)]
    return jobs


def default_label() -> str:
    """The label of rlslm's row at the default comfort weight (:data:`DEFAULT_SIGMA`)."""
    return sweep_label("rlslm", DEFAULT_SIGMA)


def table_labels(cfg: BenchConfig, policies: Sequence[str] | None = None) -> tuple[str, ...]:
    """The rows of a suite table: the methods (default: the lattice suites'), with rlslm's
    default-comfort row after rlslm."""
    methods = tuple(cfg.policies if policies is None else policies)
    if "rlslm" not in methods or cfg.sigma == DEFAULT_SIGMA:
        return methods
    i = methods.index("rlslm") + 1
    return (*methods[:i], default_label(), *methods[i:])


# Measured on this 2-core machine (one torch thread, other jobs running): training seconds per
# environment step of each preset, and a generous per-episode time of every other method.
TRAIN_SECONDS_PER_STEP = {"paper": 18.0 / 10_000, "default": 13.0 / 50_000}
OTHER_SECONDS_PER_EPISODE = 0.5


def plan_jobs(cfg: BenchConfig) -> list[Job]:
    """The jobs :func:`run_bench` would run (suites resolved, nothing executed).

    :raises ValueError: on unknown policies or suites
    """
    jobs: list[Job] = []
    if cfg.bench:
        _check_policies(cfg.policies)
        _check_policies(cfg.crowd_policies)
        jobs += _bench_jobs(cfg, parse_suites(cfg.suites, cfg.limit))
    if cfg.paper is not None:
        jobs += paper_jobs(cfg.paper)
    return jobs


def estimate_cpu_seconds(jobs: Sequence[Job]) -> dict[str, tuple[int, float]]:
    """Per method label: (job count, estimated CPU seconds), from the measured rates above.

    :param jobs: the planned jobs
    """
    from rlslm_ros.training.config import resolve_config

    out: dict[str, tuple[int, float]] = {}
    for job in jobs:
        if job.policy == "rlslm-per-scenario":
            preset = job.options.per_scenario_preset
            steps = job.options.per_scenario_steps or resolve_config(preset).total_timesteps
            seconds = steps * TRAIN_SECONDS_PER_STEP.get(preset, TRAIN_SECONDS_PER_STEP["paper"])
            label = f"{job.name} [{preset}, {steps} steps]"
        else:
            seconds, label = OTHER_SECONDS_PER_EPISODE, job.name
        n, total = out.get(label, (0, 0.0))
        out[label] = (n + 1, total + seconds)
    return out


def run_bench(cfg: BenchConfig) -> dict[str, Any]:
    """Run the benchmark and write its outputs.

    :param cfg: the run's settings
    :return: ``{"records", "files", "pareto", "wall_time_s"}``
    :raises ValueError: on unknown policies or suites (before any work starts)
    """
    t0 = time.perf_counter()
    suites: list[Suite] = []
    if cfg.bench:
        _check_policies(cfg.policies)
        _check_policies(cfg.crowd_policies)
        suites = parse_suites(cfg.suites, cfg.limit)
    jobs = _bench_jobs(cfg, suites) if cfg.bench else []
    if cfg.paper is not None:
        jobs += paper_jobs(cfg.paper)
    if not jobs:
        raise ValueError("nothing to run (no benchmark and no --paper)")
    out = Path(cfg.out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    records = run_jobs(jobs, cfg.workers, cfg.ray_address, cfg.progress)
    wall = time.perf_counter() - t0

    files: dict[str, Path] = {}
    bench_records = [r for r in records if r["experiment"] == "bench"]
    # rlslm's default-comfort row is a point of the sweep only when the sweep asks for that sigma
    in_sweep = DEFAULT_SIGMA in {float(v) for v in cfg.pareto_sigmas}
    sweep_records = [r for r in records if r["experiment"] in ("bench", "pareto")
                     and (in_sweep or r["label"] != default_label())]
    for suite in suites:
        if suite.crowd:
            continue
        files[f"paths_{suite.name}"] = plot_paths_grid(suite.name, suite.scenarios, bench_records,
                                                       fig_dir / f"paths_{suite.name}.png", labels=list(cfg.policies))
    if bench_records:
        files["pareto"] = plot_pareto(bench_records, fig_dir / "comfort_vs_efficiency.png")
    generated = [s.name for s in suites if s.generated]
    verdict = pareto_for(bench_records, generated) if generated else None
    points = pareto_points(sweep_records, generated) if generated else {}
    sweep = pareto_sweep(points)
    if len(sweep) > 1 or any(r["experiment"] == "pareto" for r in records):
        files["pareto_sweep"] = plot_pareto_sweep(points, fig_dir / "pareto_sweep.png")
    # The run's verdict: the first sigma at which the claim holds, else the main sigma's.
    verdict = next((v for _, v in sweep if v.holds), verdict)

    scenes = [(s.name, sc) for s in suites for sc in s.scenarios]
    seen = {(sfx, sc.name) for sfx, sc in scenes}
    for job in jobs:  # the paper's scenes too, once each
        if (job.suite, job.scenario.name) not in seen:
            seen.add((job.suite, job.scenario.name))
            scenes.append((job.suite, job.scenario))
    files.update({f"dataset_{k}": v for k, v in export_dataset(out / "dataset", scenes, records).items()})

    body = {"format": RESULTS_FORMAT, "command": cfg.command, "sigma": cfg.sigma, "wall_time_s": wall,
            "options": asdict(cfg.options), "episodes": records}
    files["results"] = out / "results.json"
    files["results"].write_text(json.dumps(body, indent=1), encoding="utf-8")
    summary = {"format": SUMMARY_FORMAT, "command": cfg.command, "sigma": cfg.sigma, "wall_time_s": wall,
               "machine": machine_facts(), "groups": summarise_records(records) + crowd_summary(records),
               "pareto": {label: {"discomfort": d, "path_length_ratio": q} for label, (d, q) in points.items()},
               "pareto_verdicts": [{"sigma": sigma, "holds": v.holds, "reason": v.reason} for sigma, v in sweep]}
    files["summary"] = out / "summary.json"
    files["summary"].write_text(json.dumps(to_jsonable(summary), indent=1), encoding="utf-8")

    counted = [r for r in records if r["experiment"] in ("bench", "crowdnav", "pareto")]
    sections = ([_bench_markdown(cfg, suites, bench_records, verdict, generated, wall, points, sweep, counted)]
                if cfg.bench
                else [f"# rlslm-bench report\n\nCommand: `{cfg.command}`; wall time {wall:.0f} s."])
    crowd_lines, crowd_files = crowd_markdown(records, suites, table_labels(cfg, cfg.crowd_policies), fig_dir)
    files.update(crowd_files)
    if crowd_lines:
        sections.append("\n".join(crowd_lines))
    if cfg.paper is not None:
        sections.append(paper_sections(records, fig_dir, cfg.paper))
    files["report"] = out / "report.md"
    files["report"].write_text("\n\n".join(sections) + "\n", encoding="utf-8")
    return {"records": records, "files": files, "pareto": verdict, "pareto_sweep": sweep, "wall_time_s": wall}


def _pareto_markdown(cfg: BenchConfig, records: Sequence[dict[str, Any]], generated: Sequence[str],
                     points: dict[str, tuple[float, float]], sweep: Sequence[tuple[float, Any]]) -> list[str]:
    """The Pareto section: every point's means, and the claim at each sigma of rlslm."""
    n_scenes = len({(r["suite"], r["scenario"]) for r in records if r["suite"] in generated})
    tol = PARETO_LENGTH_TOLERANCE
    lines = [f"On the generated suites ({', '.join(generated)}; {n_scenes} scenes), over the scenes that every "
             "baseline and every σ point of rlslm and of the oracle (the SLM frontier, for reference) completed "
             "successfully. Discomfort is always measured with the full SLM, whatever σ a method ran at; the "
             "baselines ignore σ.", "",
             "![Pareto sweep](figures/pareto_sweep.png)", "",
             "| method | mean discomfort | mean length ratio |", "|---|---|---|"]
    lines += [f"| {k} | {d:.3f} | {q:.3f} |" for k, (d, q) in points.items()]
    if not sweep:
        return lines + ["", "rlslm did not complete the generated suites, so the claim is not judged.", ""]
    best = sweep[0][1].best_baseline
    shortest = sweep[0][1].shortest_baseline
    lines += ["", f"**The claim**: rlslm has lower mean discomfort than every baseline "
              f"({', '.join(b for b in BASELINE_METHODS if b in cfg.policies)}), at a path-length ratio within "
              f"{tol:.0%} of the best baseline's. The best baseline is the most comfortable one, here **{best}**. "
              f"The last column is the stricter reading, against the shortest baseline ({shortest}).", "",
              f"| rlslm at σ | discomfort | length ratio | beats every baseline | ratio vs {best} | claim | "
              f"ratio vs {shortest} |", "|---|---|---|---|---|---|---|"]
    for sigma, v in sweep:
        d, q = points[v.candidate]
        beats = all(b in v.lower_discomfort_than for b in BASELINE_METHODS if b in points)
        lines.append(f"| {sigma:g} | {d:.3f} | {q:.3f} | {'yes' if beats else 'no'} | {v.length_ratio_gap:+.1%} "
                     f"| **{'holds' if v.holds else 'fails'}** | {v.gap_to_shortest:+.1%} |")
    holding = [(s, v) for s, v in sweep if v.holds]
    if holding:
        sigma, v = holding[0]
        at = ", ".join(f"{s:g}" for s, _ in holding)
        lines += ["", f"**Verdict: holds** at σ = {at}. At σ = {sigma:g}: {v.reason}."]
    else:
        lines += ["", f"**Verdict: does not hold** at any σ of the sweep: {sweep[-1][1].reason}."]
    if not any(v.holds_against_shortest for _, v in sweep):
        lines += ["", f"Against the shortest baseline ({shortest}) it holds at no σ of the sweep."]
        window = (1 + tol) * points[shortest][1]
        frontier = [points[label][0] for _, label in sweep_points(points, "oracle") if points[label][1] <= window]
        if frontier and min(frontier) >= points[best][0]:
            lines[-1] += (f" Nor does the SLM frontier reach it: the oracle maximises −steps − σ·discomfort on the "
                          f"same 0.45 m lattice, so its σ curve traces the least discomfort reachable at each length, "
                          f"and its best point within that window (ratio ≤ {window:.3f}) has discomfort "
                          f"{min(frontier):.3f}, not below {best}'s {points[best][0]:.3f}.")
    return lines + [""]


def _bench_markdown(cfg: BenchConfig, suites: Sequence[Suite], records: Sequence[dict[str, Any]], verdict: Any,
                    generated: Sequence[str], wall: float, points: dict[str, tuple[float, float]],
                    sweep: Sequence[tuple[float, Any]], counted: Sequence[dict[str, Any]]) -> str:
    """The report's main section; its header counts ``counted``, every episode of the lattice
    suites, the CrowdNav suites and the sweep."""
    n_bad = sum(r["status"] != "ok" for r in counted)
    lines = ["# rlslm-bench report", "",
             f"Command: `{cfg.command or 'rlslm-bench'}`  ",
             f"Wall time: {wall:.0f} s on {platform.machine()} ({cfg.workers} worker(s)"
             + (f", Ray at {cfg.ray_address}" if cfg.ray_address else "") + ").  ",
             f"σ = {cfg.sigma:g}; {len(counted)} episodes ({n_bad} not run, see the notes under the tables).", "",
             "## How to read this", "",
             "- Every method moves in the environment's 0.45 m lattice steps (baselines are planned, then driven "
             "by a pure-pursuit follower), so the metrics compare like with like. Metrics follow docs/design.md §6 on "
             "the driven path; discomfort is always measured with the full SLM.",
             "- Cells are mean ± 95% confidence half-width (Student t) over the suite's scenes; `success` is a rate, "
             "`in front` the mean number of persons whose front the path crosses, `turns` the heading changes.",
             "- The oracle is the SLM-optimal lattice path for the environment's own objective: a reference "
             "(upper bound on return), not a baseline.",
             ]
    if cfg.quick:
        lines.append(f"- **Quick mode:** at most {QUICK_LIMIT} scenes per suite; `rlslm-per-scenario` trained "
                     f"with only {cfg.options.per_scenario_steps} steps (the paper uses 10,000), so its row shows "
                     "the machinery, not the method.")
    elif "rlslm-per-scenario" in cfg.policies:
        steps = cfg.options.per_scenario_steps
        lines.append(f"- `rlslm-per-scenario`: preset `{cfg.options.per_scenario_preset}`"
                     + (f", {steps} steps" if steps else " (its own budget)") + " per scene.")
    lines += [f"- {n}" for n in cfg.notes]
    lines.append("")
    for suite in suites:
        if suite.crowd:
            continue
        lines += [f"## Suite `{suite.name}` ({len(suite.scenarios)} scenes)", "",
                  suite_table(records, suite.name, table_labels(cfg)), "",
                  f"![paths on {suite.name}](figures/paths_{suite.name}.png)", ""]
    lines += ["## Comfort versus efficiency (the Pareto claim)", "",
              "![comfort vs efficiency](figures/comfort_vs_efficiency.png)", ""]
    if verdict is not None:
        lines += _pareto_markdown(cfg, records, generated, points, sweep)
    lines += ["## Files", "",
              "- `summary.json`: per suite, method, sigma and variant, the mean ± 95% CI of every metric, the "
              "Pareto points and verdicts, and where the run ran (compact; the one to keep);",
              "- `results.json`: every episode (metrics, raw and smoothed path, status, notes);",
              "- `dataset/`: `dataset.json`, `scenarios.csv`, `persons.csv`, `paths.csv` (docs/dataset_format.md);",
              "- `figures/`: path grids per suite, the comfort-vs-efficiency scatter" +
              (", the paper's experiments." if cfg.paper is not None else ".")]
    return "\n".join(lines)
