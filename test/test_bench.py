"""rlslm-bench: statistics helpers, the bench policy layer, the dataset export, the quick mode
end to end, a tiny --paper run, and the optional Ray backend."""

import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rlslm_ros.cli.bench import main as bench_main
from rlslm_ros.cli.common import run_cli
from rlslm_ros.core.generators import single_suite
from rlslm_ros.core.random_scenes import EVAL_SEEDS
from rlslm_ros.core.scenario import Person, Room, Scenario, save_scenarios
from rlslm_ros.evaluation.dataset import DATASET_FORMAT, export_dataset, load_dataset, load_dataset_csv
from rlslm_ros.evaluation.paper import PaperConfig, in_front_count, paper_jobs
from rlslm_ros.evaluation.report import pareto_points, pareto_sweep, sweep_sigma
from rlslm_ros.evaluation.runner import Job, run_job, run_jobs
from rlslm_ros.evaluation.stats import mean_ci, pareto_claim
from rlslm_ros.evaluation.suites import parse_suite, parse_suites
from rlslm_ros.methods import BASELINE_METHODS, METHODS, MethodOptions, benchmark_methods, run_method

# Along the lattice heading 0 (+x): the straight line is exactly a lattice path.
OPEN_SPACE = Scenario("open", (2.0, 7.5), (13.0, 7.5), (), Room(15.0, 15.0))
ONE_PERSON = Scenario("one", (2.0, 7.5), (13.0, 7.5), (Person(7.5, 7.6, math.pi / 2),), Room(15.0, 15.0))


@pytest.fixture(scope="module")
def fake_generalist(tmp_path_factory) -> Path:
    """An untrained A2C with the generalist observation and action spaces that heads for the goal
    (with the shield): exercises the machinery only."""
    import torch
    from stable_baselines3 import A2C

    from rlslm_ros.core.env import SocialNavEnv

    env = SocialNavEnv(ONE_PERSON, obs_mode="generalist")
    model = A2C("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, seed=0, device="cpu")
    with torch.no_grad():  # always wants relative action 0, the full step down the goal's heading
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
        model.policy.action_net.bias[0] = 10.0
    path = tmp_path_factory.mktemp("gen") / "generalist.zip"
    model.save(path)
    return path


# --- statistics -------------------------------------------------------------------------------

def test_mean_ci_against_a_hand_computed_case():
    # 1, 2, 3, 4: mean 2.5, s = sqrt(5/3) = 1.290994, sem = 0.645497, t(0.975, 3) = 3.182446.
    ci = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert ci.mean == pytest.approx(2.5)
    assert ci.half_width == pytest.approx(3.182446 * 0.645497, rel=1e-5)
    assert ci.n == 4 and ci.format(2) == "2.50 ± 2.05"
    # Non-finite values are left out; one value has no interval; identical values a zero one.
    assert mean_ci([1.0, 2.0, 3.0, 4.0, math.inf, math.nan]).half_width == pytest.approx(ci.half_width)
    assert math.isnan(mean_ci([7.0]).half_width) and mean_ci([7.0]).format() == "7.000"
    assert mean_ci([3.0, 3.0, 3.0]).half_width == 0.0
    assert mean_ci([]).n == 0 and mean_ci([]).format() == "n/a"
    with pytest.raises(ValueError, match="confidence"):
        mean_ci([1.0, 2.0], confidence=1.0)


def test_pareto_claim_helper():
    base = {"straight": (5.0, 1.00), "nbody": (3.0, 1.05), "companion": (2.0, 1.20)}
    ok = pareto_claim({**base, "rlslm": (1.5, 1.08)})
    # the best baseline is the most comfortable one: companion; 1.08 / 1.20 - 1 = -10%
    assert ok.holds and ok.best_baseline == "companion" and ok.length_ratio_gap == pytest.approx(-0.10)
    assert ok.shortest_baseline == "straight" and ok.gap_to_shortest == pytest.approx(0.08)
    assert ok.holds_against_shortest
    assert set(ok.lower_discomfort_than) == {"straight", "nbody", "companion"}
    longer = pareto_claim({**base, "rlslm": (1.5, 1.25)})  # +4.2% on companion, +25% on straight
    assert longer.holds and not longer.holds_against_shortest
    too_long = pareto_claim({**base, "rlslm": (1.5, 1.33)})
    assert not too_long.holds and "10.8% above that of companion" in too_long.reason
    not_comfier = pareto_claim({**base, "rlslm": (2.5, 1.02)})
    assert not not_comfier.holds and "companion" in not_comfier.reason
    assert not not_comfier.holds_against_shortest
    assert not pareto_claim(base).holds  # no candidate


def _rec(label, scene, disc, ratio, sigma=0.5, experiment="bench", success=True):
    return {"experiment": experiment, "suite": "single", "scenario": scene, "label": label, "sigma": sigma,
            "status": "ok", "metrics": {"discomfort": disc, "path_length_ratio": ratio, "success": success}}


def test_pareto_sweep_compares_sigma_points_on_common_scenes():
    records = [
        _rec("straight", "a", 4.0, 1.0), _rec("straight", "b", 4.0, 1.0),
        _rec("companion", "a", 1.0, 1.2), _rec("companion", "b", 1.2, 1.2),
        _rec("rlslm", "a", 3.0, 1.0), _rec("rlslm", "b", 3.0, 1.0),
        _rec("rlslm (σ=16)", "a", 0.8, 1.08, 16.0, "pareto"), _rec("rlslm (σ=16)", "b", 1.0, 1.3, 16.0, "pareto"),
        _rec("oracle (σ=16)", "a", 0.7, 1.1, 16.0, "pareto"),
        _rec("oracle (σ=16)", "b", 9.0, 3.0, 16.0, "pareto", success=False),  # drops scene b for everyone
        _rec("per-scenario (paper)", "a", 0.1, 1.0, 0.5, "sigma"),  # another experiment: ignored
    ]
    points = pareto_points(records, ["single"])
    assert set(points) == {"straight", "companion", "rlslm (σ=0.5)", "rlslm (σ=16)", "oracle (σ=16)"}
    assert points["companion"] == (1.0, 1.2) and points["rlslm (σ=16)"] == (0.8, 1.08)  # scene a only
    sweep = pareto_sweep(points)
    assert [s for s, _ in sweep] == [0.5, 16.0]
    low, high = (v for _, v in sweep)
    assert not low.holds and "companion" in low.reason
    # 0.8 < 1.0 (companion) and 1.08 / 1.2 - 1 = -10%; against straight, +8%
    assert high.holds and high.best_baseline == "companion" and high.length_ratio_gap == pytest.approx(-0.10)
    assert high.gap_to_shortest == pytest.approx(0.08) and high.holds_against_shortest
    assert sweep_sigma("rlslm (σ=16)") == 16.0 and sweep_sigma("rlslm") is None and sweep_sigma("nbody (σ=2)") is None


# --- the bench policy layer -------------------------------------------------------------------

def test_baselines_run_through_the_bench_layer():
    # As in the paper's suites, the person only causes discomfort: walking through it is allowed.
    discomfort_only = MethodOptions(person_collisions=False)
    records = {name: run_job(Job("t", "s", ONE_PERSON, name, 0.5, options=discomfort_only))
               for name in (*BASELINE_METHODS, "oracle")}
    for name, rec in records.items():
        assert rec["status"] == "ok", rec["note"]
        path = np.asarray(rec["path"])
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert np.allclose(steps, 0.45), f"{name} does not move in lattice steps"
        assert np.allclose(path[0], ONE_PERSON.start) and rec["reason"] == "goal"
    # The oracle maximises the environment's return: no method earns more on the same scene.
    best = records["oracle"]["metrics"]["episode_return"]
    assert all(r["metrics"]["episode_return"] <= best + 1e-6 for r in records.values())
    # Straight walks through the person's spot; every social method keeps more distance.
    assert records["straight"]["metrics"]["min_distance_m"] < 0.2
    assert records["companion"]["metrics"]["min_distance_m"] > records["straight"]["metrics"]["min_distance_m"]
    # Where touching a person ends the episode (the default outside the paper's suites), it does.
    touching = run_job(Job("t", "s", ONE_PERSON, "straight", 0.5))
    assert touching["reason"] == "collision_person" and touching["crowd"]["collision"]


def test_open_space_every_baseline_reaches_the_goal_and_straight_has_mld_0():
    for name in (*BASELINE_METHODS, "oracle"):
        ep = run_method(name, OPEN_SPACE, 0.5)
        assert ep.reason == "goal", name
        assert ep.wall_time_s > 0
    straight = run_job(Job("t", "s", OPEN_SPACE, "straight", 0.5))
    assert straight["metrics"]["mld_m"] == pytest.approx(0.0, abs=1e-9)
    assert straight["metrics"]["min_distance_m"] is None  # inf without persons becomes null in JSON


def test_unknown_method_and_missing_model_are_reported(tmp_path):
    with pytest.raises(ValueError, match="unknown policy 'astar'"):
        run_method("astar", OPEN_SPACE, 0.5)
    rec = run_job(Job("t", "s", OPEN_SPACE, "rlslm", 0.5,
                      options=MethodOptions(generalist_model=str(tmp_path / "no.zip"))))
    assert rec["status"] == "missing" and "does not exist" in rec["note"] and rec["path"] is None


def test_rlslm_and_per_scenario_methods_run(fake_generalist):
    ep = run_method("rlslm", ONE_PERSON, 1.0, options=MethodOptions(generalist_model=str(fake_generalist)))
    assert ep.reason in {"goal", "collision_map", "collision_person", "step_limit"}
    assert np.allclose(ep.path[0], ONE_PERSON.start)
    ep = run_method("rlslm-per-scenario", ONE_PERSON, 0.5, "wo_hrsc", options=MethodOptions(per_scenario_steps=50))
    assert ep.info["total_timesteps"] == 50 and ep.info["preset"] == "paper"
    assert np.allclose(np.linalg.norm(np.diff(ep.path, axis=0), axis=1), 0.45)


def test_rollout_runs_every_baseline_by_name(tmp_path):
    from rlslm_ros.cli.rollout import main as rollout_main

    assert {"straight", "nbody", "companion", "socialforce", "oracle"} <= set(METHODS)
    scen = save_scenarios([ONE_PERSON], tmp_path / "one.yaml")
    out = tmp_path / "traj.json"
    assert rollout_main(["--scenario", str(scen), "--policy", "companion", "--out", str(out)]) == 0
    body = json.loads(out.read_text())
    assert body["reason"] == "goal" and np.allclose(body["path"][0], ONE_PERSON.start)


# --- suites -----------------------------------------------------------------------------------

def test_suite_specs(tmp_path):
    assert [s.name for s in parse_suite("single", limit=2).scenarios] == ["single_00", "single_01"]
    rnd = parse_suite("random:2")
    assert [s.name for s in rnd.scenarios] == [f"random_{EVAL_SEEDS.start}", f"random_{EVAL_SEEDS.start + 1}"]
    folder = tmp_path / "mine"
    folder.mkdir()
    save_scenarios(single_suite(2), folder / "a.yaml")
    save_scenarios([OPEN_SPACE], folder / "b.yaml")
    suites = parse_suites(f"{folder},single,single", limit=1)
    assert [s.name for s in suites] == ["mine", "single", "single_2"]
    assert len(parse_suite(str(folder)).scenarios) == 3 and not suites[0].generated
    for bad, err in (("nowhere", "neither a known suite"), ("random:x", "integer"), ("random:0", "positive")):
        with pytest.raises((ValueError, FileNotFoundError), match=err):
            parse_suite(bad)


# --- dataset export ---------------------------------------------------------------------------

def test_dataset_export_round_trips(tmp_path):
    scenes = [("a", ONE_PERSON), ("b", single_suite(1)[0])]
    discomfort_only = MethodOptions(person_collisions=False)
    records = [run_job(Job("t", suite, sc, name, 0.5, options=discomfort_only))
               for suite, sc in scenes for name in ("straight", "companion")]
    records.append({**records[0], "label": "broken", "status": "error", "path": None, "smoothed": None})
    files = export_dataset(tmp_path / "ds", scenes, records)
    loaded_scenes, paths = load_dataset(files["json"])
    assert loaded_scenes == scenes  # frozen dataclasses compare by value
    assert len(paths) == 4  # the record without a path is left out
    by_key = {(p["suite"], p["scenario"], p["model"]): p for p in paths}
    for r in records[:4]:
        p = by_key[(r["suite"], r["scenario"], r["label"])]
        assert (np.array_equal(p["raw"], np.asarray(r["path"]))
                and np.array_equal(p["smoothed"], np.asarray(r["smoothed"])))
        assert p["success"] is True and p["variant"] == "full"
    from_csv = load_dataset_csv(tmp_path / "ds")
    for p in paths:
        entry = from_csv[(p["suite"], p["scenario"], p["model"], p["sigma"], p["variant"])]
        assert np.array_equal(entry["raw"], p["raw"]) and np.array_equal(entry["smoothed"], p["smoothed"])
    with files["persons"].open() as fh:
        persons = list(csv.DictReader(fh))
    assert [(float(r["x_m"]), float(r["y_m"]), float(r["yaw_rad"])) for r in persons if r["suite"] == "a"] == [
        (7.5, 7.6, math.pi / 2)]
    assert json.loads(files["json"].read_text())["format"] == DATASET_FORMAT
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a rlslm-bench-dataset"):
        load_dataset(bad)


# --- the CLI ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def quick_run(tmp_path_factory, fake_generalist):
    out = tmp_path_factory.mktemp("bench") / "quick"
    t0 = time.perf_counter()
    assert bench_main(["--quick", "--out", str(out), "--model", str(fake_generalist), "--no-progress"]) == 0
    return out, time.perf_counter() - t0


@pytest.mark.perf
def test_quick_mode_takes_minutes(quick_run):
    _out, wall_s = quick_run
    assert wall_s < 300, f"--quick took {wall_s:.0f} s"


@pytest.mark.slow
def test_quick_mode_end_to_end(quick_run):
    out, _wall_s = quick_run
    results = json.loads((out / "results.json").read_text())
    episodes = results["episodes"]
    suites = ["single", "multi", "hrsc", "mld", "random"]
    bench = [e for e in episodes if e["experiment"] == "bench"]
    methods = benchmark_methods()
    # every method on 3 scenes of each paper-style suite; on the buildings all but per-scenario training
    assert sum(e["suite"] in suites and e["label"] in methods for e in bench) == 3 * len(suites) * len(methods)
    assert sum(e["suite"] == "buildings" for e in bench if e["label"] in methods) == 3 * (len(methods) - 1)
    # and rlslm at the default comfort weight beside the main sigma 0.5, on each of the 6 lattice suites
    default = [e for e in bench if e["label"] == "rlslm (σ=2)"]
    assert len(default) == 3 * 6 and all(e["sigma"] == 2.0 for e in default)
    # and on the CrowdNav circle's 3 episodes, in its table after rlslm
    crowd = [e for e in episodes if e["experiment"] == "crowdnav" and e["label"] == "rlslm (σ=2)"]
    assert len(crowd) == 3 and all(e["sigma"] == 2.0 for e in crowd)
    # the Pareto sweep: rlslm and the oracle at sigma 16 on the 4 generated suites' 3 scenes
    sweep = [e for e in episodes if e["experiment"] == "pareto"]
    assert sorted({e["label"] for e in sweep}) == ["oracle (σ=16)", "rlslm (σ=16)"] and len(sweep) == 2 * 4 * 3
    assert all(e["status"] == "ok" for e in episodes), [e["note"] for e in episodes if e["status"] != "ok"]
    report = (out / "report.md").read_text()
    for suite in suites:
        assert f"## Suite `{suite}` (3 scenes)" in report
        table = report.split(f"## Suite `{suite}`")[1].split("## ")[0]
        for method in (*benchmark_methods(), "rlslm (σ=2)"):
            assert f"| {method} | 3 |" in table, (suite, method)
        assert (out / "figures" / f"paths_{suite}.png").stat().st_size > 10_000
    counted = sum(e["experiment"] in ("bench", "crowdnav", "pareto") for e in episodes)
    assert f"; {counted} episodes (0 not run" in report
    circle = report.split("### Suite `crowdnav_circle`")[1]
    assert circle.index("| rlslm | 3 |") < circle.index("| rlslm (σ=2) | 3 |") < circle.index("| rlslm-static | 3 |")
    assert "**The claim**" in report and "**Verdict:" in report and "Quick mode" in report
    assert "| rlslm (σ=16) |" in report and "| oracle (σ=16) |" in report
    from matplotlib.image import imread

    assert imread(out / "figures" / "comfort_vs_efficiency.png").ndim == 3
    assert imread(out / "figures" / "pareto_sweep.png").ndim == 3
    _, paths = load_dataset(out / "dataset" / "dataset.json")
    assert len(paths) == len(episodes)
    assert len(load_dataset_csv(out / "dataset")) == len(episodes)
    # summary.json: the compact record of the run, one row per suite and method, the means of the
    # report's tables (recomputed here from the raw episodes)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == "rlslm-bench-summary/1" and summary["machine"]["cpus"] >= 1
    row = next(g for g in summary["groups"] if g["suite"] == "single" and g["label"] == "straight")
    straight = [e for e in episodes if e["suite"] == "single" and e["label"] == "straight"]
    assert row["episodes"] == row["ran"] == 3
    assert row["mld_m"]["mean"] == pytest.approx(np.mean([e["metrics"]["mld_m"] for e in straight]))
    assert (out / "summary.json").stat().st_size < 0.1 * (out / "results.json").stat().st_size


def test_missing_generalist_is_reported_not_faked(tmp_path):
    out = tmp_path / "b"
    argv = ["--policies", "straight,rlslm", "--suites", "single", "--limit", "1", "--workers", "1", "--out", str(out),
            "--model", str(tmp_path / "absent.zip"), "--no-progress"]
    assert bench_main(argv) == 0
    report = (out / "report.md").read_text()
    assert "| rlslm | 0 |" in report and "absent.zip" in report and "does not exist" in report
    assert "| straight | 1 |" in report


def test_paper_jobs_share_the_common_runs():
    cfg = PaperConfig(presets=("paper",), limit=1)
    jobs = paper_jobs(cfg)
    # MLD scene: 4 sigmas x (per-scenario, generalist, oracle, straight) = 16, plus w/o HISC and
    # w/o CAC x 3 learners = 6 (full at sigma 0.5 is shared); HRSC scene: 2 variants x 3 = 6.
    assert len(jobs) == 28
    assert len({(j.suite, j.scenario.name, j.name, j.sigma, j.variant) for j in jobs}) == 28
    assert {j.variant for j in jobs if j.suite == "paper_hrsc"} == {"full", "wo_hrsc"}


def test_in_front_count():
    rows = [{"metrics": {"n_pass_in_front": n}} for n in (0, 1, 2, None)]
    assert in_front_count(rows) == 2


@pytest.mark.slow
def test_tiny_paper_run(tmp_path, fake_generalist):
    out = tmp_path / "paper"
    argv = ["--paper-only", "--limit", "1", "--per-scenario-steps", "60", "--paper-presets", "paper",
            "--model", str(fake_generalist), "--generalist-models", f"wo_hisc={fake_generalist}",
            "--out", str(out), "--no-progress"]
    assert bench_main(argv) == 0
    report = (out / "report.md").read_text()
    for heading in ("Sigma sensitivity", "HRSC ablation", "HISC and CAC ablation"):
        assert heading in report
    assert "5 of 42 (12%)" in report and "23 of 42 (55%)" in report  # the paper's reference row
    assert "dry run" in report
    # No generalist was given for w/o HRSC and w/o CAC: said so, not faked.
    assert "generalist (wo_hrsc): **not run** — no generalist model was given" in report
    assert "generalist (wo_cac): **not run**" in report and "0 of 0" not in report
    for fig in ("paper_sigma_mld.png", "paper_hrsc_in_front.png", "paper_hisc_cac_mld.png"):
        assert (out / "figures" / fig).stat().st_size > 5_000
    episodes = json.loads((out / "results.json").read_text())["episodes"]
    assert len(episodes) == 28
    straight = [e for e in episodes if e["label"] == "straight"]
    assert len(straight) == 4 and all(e["status"] == "ok" for e in straight)


def test_bad_arguments_give_one_line_errors(tmp_path, capsys):
    cases = [
        (["--policies", "astar"], "unknown policy 'astar'"),
        (["--suites", "nowhere"], "neither a known suite"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--generalist-models", "wo_x=a.zip", "--paper"], "unknown variant 'wo_x'"),
    ]
    for extra, message in cases:
        assert run_cli(bench_main, ["--out", str(tmp_path / "o"), "--no-progress", *extra]) == 1
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err


def test_ray_address_without_ray_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    # The test environment installs Ray; hiding it makes `import ray` fail as on a machine without it.
    monkeypatch.setitem(sys.modules, "ray", None)
    assert run_cli(bench_main, ["--ray-address", "auto", "--out", str(tmp_path / "o"), "--quick"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs Ray" in err and "pip install 'ray[default]==" in err
    with pytest.raises(ValueError, match="needs Ray"):
        run_jobs([Job("t", "s", OPEN_SPACE, "straight", 0.5)], ray_address="auto", progress=False)


def test_ray_backend_with_a_local_cluster():
    pytest.importorskip("ray")
    jobs = [Job("t", "s", sc, "straight", 0.5, options=MethodOptions(person_collisions=False))
            for sc in (OPEN_SPACE, ONE_PERSON)]
    records = run_jobs(jobs, ray_address="local", progress=False)
    assert [r["scenario"] for r in records] == ["open", "one"]
    assert all(r["status"] == "ok" and r["reason"] == "goal" for r in records)


def test_plan_counts_the_full_paper_run_without_running_it(tmp_path, capsys):
    out = tmp_path / "never"
    assert bench_main(["--paper-only", "--paper-presets", "paper", "--plan", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    # 21 MLD scenes x (4 sigmas + 2 ablation variants) + 42 HRSC scenes x 2 variants = 210 trainings.
    assert "210 x per-scenario (paper) [paper, 10000 steps]" in text
    # MLD: 21 x (16 sigma jobs + 6 ablation jobs); HRSC: 42 x 6.
    assert "total 714 jobs" in text
    assert not out.exists()


def test_a_generalist_run_under_another_slm_variant_is_an_error_not_a_result():
    # The bundled model probes the full SLM; asking it to drive a wo_hrsc job (a wrong
    # --generalist-models mapping) must not silently feed it the other field.
    (record,) = run_jobs([Job("hrsc", "s", ONE_PERSON, "rlslm", 0.5, variant="wo_hrsc")], progress=False)
    assert record["status"] == "error" and "another SLM variant" in record["note"], record["note"]
    (ok,) = run_jobs([Job("hrsc", "s", ONE_PERSON, "rlslm", 0.5)], progress=False)
    assert ok["status"] == "ok" and ok["reason"] == "goal"
