"""The SLM comfort-length frontier that the Pareto claim of issue 6 is judged against.

The oracle maximises ``-steps - sigma * discomfort``, so sweeping sigma traces the lowest mean
SLM discomfort any lattice policy can reach at each mean path-length ratio. A method whose
(length ratio, discomfort) point lies on or below this curve cannot be beaten on discomfort by
any SLM policy at equal or shorter length.

    .venv/bin/python benchmarks/pareto_frontier.py [--sigmas 0.5,2,8,12,16] [--json out.json]

Scenes: the generated single, multi, HRSC and MLD suites (112 scenes), as in ``rlslm-bench``.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rlslm_ros.core.generators import hrsc_suite, mld_suite, multi_suite, single_suite
from rlslm_ros.core.metrics import evaluate_path
from rlslm_ros.core.scenario import Scenario
from rlslm_ros.planners.oracle import plan_oracle


def _point(args: tuple[Scenario, float]) -> tuple[float, float]:
    scene, sigma = args
    plan = plan_oracle(scene, sigma=sigma)
    m = evaluate_path(plan.path, scene, sigma=sigma)
    return m.discomfort, m.path_length_ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigmas", default="0,0.5,1,2,4,8,12,16", help="comma-separated sigmas")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None)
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
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
