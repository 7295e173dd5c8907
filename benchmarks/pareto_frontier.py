"""The SLM comfort-length frontier that the Pareto claim of issue 6 is judged against.

The oracle maximises ``-steps - sigma * discomfort``, so sweeping sigma traces the lowest mean
SLM discomfort any lattice policy can reach at each mean path-length ratio. A method whose
(length ratio, discomfort) point lies on or below this curve cannot be beaten on discomfort by
any SLM policy at equal or shorter length.

    .venv/bin/python benchmarks/pareto_frontier.py [--sigmas 0.5,2,8,12,16] [--json out.json]
        [--results docs/results/paper/results.json --png frontier.png]

Scenes: the generated single, multi, HRSC and MLD suites (112 scenes), as in ``rlslm-bench``.
With ``--results``, the methods of an ``rlslm-bench`` run on the same suites are drawn on the
same axes (their mean over the successful episodes of those four suites).
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rlslm_ros.bench.report import policy_means
from rlslm_ros.bench.suites import GENERATED_SUITES
from rlslm_ros.core.generators import hrsc_suite, mld_suite, multi_suite, single_suite
from rlslm_ros.core.metrics import evaluate_path
from rlslm_ros.core.scenario import Scenario
from rlslm_ros.planners.oracle import plan_oracle


def _point(args: tuple[Scenario, float]) -> tuple[float, float]:
    scene, sigma = args
    plan = plan_oracle(scene, sigma=sigma)
    m = evaluate_path(plan.path, scene, sigma=sigma)
    return m.discomfort, m.path_length_ratio


# Methods whose path depends on sigma (the baselines ignore it).
SIGMA_DEPENDENT = ("rlslm", "oracle", "rlslm-per-scenario")


def method_points(results_json: Path, tag_sigma: bool = False) -> dict[str, tuple[float, float]]:
    """Mean (path-length ratio, discomfort) per method over the generated suites of a bench run,
    on the scenes every method completed (:func:`rlslm_ros.bench.report.policy_means`, as the
    report's Pareto table).

    :param tag_sigma: append the run's sigma to each sigma-dependent method's name
    """
    run = json.loads(results_json.read_text(encoding="utf-8"))
    records = [ep for ep in run["episodes"] if ep["experiment"] == "bench"]
    points = {}
    for name, (discomfort, length_ratio) in policy_means(records, GENERATED_SUITES).items():
        if tag_sigma and name in SIGMA_DEPENDENT:
            name = f"{name} (σ={run['sigma']:g})"
        points[name] = (length_ratio, discomfort)
    return points


def plot(rows: list[dict], methods: dict[str, tuple[float, float]], out: Path) -> None:
    """The frontier (oracle over sigma) with the methods' points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    xs = [r["mean_path_length_ratio"] for r in rows]
    ys = [r["mean_discomfort"] for r in rows]
    ax.plot(xs, ys, "-o", color="0.3", label="SLM frontier (oracle, sigma sweep)")
    for r in rows:
        ax.annotate(f"σ={r['sigma']:g}", (r["mean_path_length_ratio"], r["mean_discomfort"]),
                    textcoords="offset points", xytext=(4, 4), fontsize=7, color="0.3")
    for name, (x, y) in sorted(methods.items()):
        ax.plot([x], [y], "s", label=name)
    ax.set_xlabel("mean path-length ratio")
    ax.set_ylabel("mean SLM discomfort (full SLM)")
    ax.set_title("Comfort against length on the generated suites")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigmas", default="0,0.5,1,2,4,8,12,16", help="comma-separated sigmas")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--results", type=Path, nargs="*", default=[],
                        help="rlslm-bench results.json files to overlay (e.g. runs at several --sigma)")
    parser.add_argument("--png", type=Path, default=None, help="write the figure here")
    args = parser.parse_args()
    scenes = single_suite() + multi_suite() + hrsc_suite() + mld_suite()
    rows = []
    with ProcessPoolExecutor(args.workers) as pool:
        for sigma in (float(s) for s in args.sigmas.split(",")):
            points = np.array(list(pool.map(_point, [(sc, sigma) for sc in scenes], chunksize=8)))
            rows.append({"sigma": sigma, "mean_discomfort": float(points[:, 0].mean()),
                         "mean_path_length_ratio": float(points[:, 1].mean()), "scenes": len(scenes)})
            print(f"oracle sigma {sigma:>5g}: mean discomfort {rows[-1]['mean_discomfort']:.3f} at path-length "
                  f"ratio {rows[-1]['mean_path_length_ratio']:.3f} ({len(scenes)} scenes)", flush=True)
    methods: dict[str, tuple[float, float]] = {}
    for results in args.results:
        methods.update(method_points(results, tag_sigma=len(args.results) > 1))
    for name, (x, y) in sorted(methods.items()):
        print(f"{name:>20}: mean discomfort {y:.3f} at path-length ratio {x:.3f}")
    if args.json is not None:
        args.json.write_text(json.dumps({"frontier": rows, "methods": methods}, indent=1), encoding="utf-8")
    if args.png is not None:
        plot(rows, methods, args.png)
        print(f"-> {args.png}")


if __name__ == "__main__":
    main()
