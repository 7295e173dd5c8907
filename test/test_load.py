"""Issue 7 part 1: policy_node and comfort_field_node under a 500 Hz, 50-person /persons load.

One run (test/load_testing.py): an idle reference (the same crowd at 10 Hz) and then 30 s of
load from a separate publisher process, loopback only, while this process plays the robot and
watches the costmap. The figures are printed (pytest -s) and benchmarks/bench_load.py prints
the same ones.
"""

import math

import pytest

from load_testing import LOAD_RATE_HZ, NODES, LoadConfig, format_summary, run_load

# Latency bounds: load p99 <= 2 x idle p99 + an allowance + the growth of the node's own compute
# time (p99, from its debug log). On this 2-core Firecracker VM waking an idle process costs up
# to ~70 ms at p99 (benchmarks/bench_nodes.py: even an echo node), and a p99 over 50-150 samples
# is one or two samples, so a single wake-up can set it. The load itself takes well over a core,
# so the node's decision or update shares the CPUs and takes longer; that is measured inside
# the node and allowed for. Waiting behind stale work is not in it, so it is not allowed for.
LATENCY_RATIO_MAX = 2.0
LATENCY_ALLOWANCE_MS = 70.0
RSS_GROWTH_MAX = 0.10
# The load counts as applied when the publisher kept this share of its rate.
LOAD_RATE_SHARE_MIN = 0.75
# Graceful degradation of the costmap: at least COSTMAP_RATE_SHARE_MIN of rate_hz, no gap longer
# than COSTMAP_GAP_MAX_S, and at most this share of probe switches never shown. Where the machine
# cannot compute that many grids (a slow CI VM: 50 persons on 300x300 cells took 94 ms p50 under
# load, so 10.6 Hz at most), the node must still publish COSTMAP_CAPACITY_SHARE_MIN of the grids
# it can compute, 1 / (p50 update time): time lost to stale work would show as a lower share.
COSTMAP_RATE_SHARE_MIN = 0.4
COSTMAP_CAPACITY_SHARE_MIN = 0.6
COSTMAP_GAP_MAX_S = 1.0
PROBE_MISSED_SHARE_MAX = 0.05
MIN_IDLE_SAMPLES = 20
MIN_LOAD_SAMPLES = 50


@pytest.mark.slow
def test_nodes_under_a_500_hz_persons_load_drop_stale_work_and_keep_memory_flat(tmp_path):
    cfg = LoadConfig()
    result = run_load(tmp_path, cfg)
    summary = format_summary(result)
    print(summary)
    figs, idle, load = result.figures, result.figures["idle"], result.figures["load"]
    context = f"\n{summary}\nlogs in {result.log_dir}"

    # no crash: both nodes still ran when the load ended, without a traceback
    assert all(result.alive_at_end.get(name) for name in NODES), context
    for name in NODES:
        assert "Traceback" not in result.logs[name], result.logs[name][-3000:]
    # the load was applied: 50 persons at (close to) 500 Hz for 30 s
    pub = figs["load_publisher"]
    assert pub["achieved_hz"] >= LOAD_RATE_SHARE_MIN * LOAD_RATE_HZ, context
    assert pub["duration_s"] >= cfg.load_s - 1.0, context

    # memory stays flat over the load window
    for name in NODES:
        assert load["processes"][name]["rss_growth"] < RSS_GROWTH_MAX, context

    # the policy: newest robot_pose -> next step_goal stays within 2x the idle p99
    step_idle, step_load = idle["step_latency"], load["step_latency"]
    assert step_idle["n"] >= MIN_IDLE_SAMPLES and step_load["n"] >= MIN_LOAD_SAMPLES, context
    compute_growth_ms = max(load["step_decision_in_node"]["p99_ms"] - idle["step_decision_in_node"]["p99_ms"], 0.0)
    assert step_load["p99_ms"] <= LATENCY_RATIO_MAX * step_idle["p99_ms"] + LATENCY_ALLOWANCE_MS + compute_growth_ms, context
    # it kept working: every arrival at a step was answered, no stale-input warnings, goals reached
    assert load["unanswered_arrivals"] == 0 and idle["unanswered_arrivals"] == 0, context
    assert load["warnings"]["policy_node"] == 0, result.logs["policy_node"][-3000:]
    assert load["goals_reached"] >= 1, context
    assert figs["nonfinite"] == 0

    # the costmap: the probe person's jump shows within 2x the idle p99; under load an input
    # waits up to one period of rate_hz for the due update (idle, the next tick serves it), hence
    # that period in the bound
    c_idle, c_load = idle["costmap"], load["costmap"]
    period_ms = 1e3 / cfg.costmap_rate_hz
    compute_growth_ms = max(c_load["update_ms"]["p99_ms"] - c_idle["update_ms"]["p99_ms"], 0.0)
    assert c_idle["probe_latency"]["n"] >= MIN_IDLE_SAMPLES and c_load["probe_latency"]["n"] >= MIN_LOAD_SAMPLES, context
    assert c_load["probe_latency"]["p99_ms"] <= (
        LATENCY_RATIO_MAX * c_idle["probe_latency"]["p99_ms"] + LATENCY_ALLOWANCE_MS + period_ms + compute_growth_ms), context
    switches = c_load["probe_latency"]["n"] + c_load["probe_missed"]
    assert c_load["probe_missed"] <= PROBE_MISSED_SHARE_MAX * switches, context
    # ... and its rate holds or degrades gracefully: a bounded share of rate_hz, no long stall
    compute_bound_hz = 1e3 / c_load["update_ms"]["p50_ms"]
    assert c_load["published_hz"] >= min(COSTMAP_RATE_SHARE_MIN * cfg.costmap_rate_hz,
                                         COSTMAP_CAPACITY_SHARE_MIN * compute_bound_hz), (
        f"{context}\ncompute-bound rate under load: {compute_bound_hz:.1f} Hz")
    assert c_load["published_hz"] <= cfg.costmap_rate_hz * 1.05, context  # never above the configured rate
    assert math.isfinite(c_load["max_gap_ms"]) and c_load["max_gap_ms"] <= 1e3 * COSTMAP_GAP_MAX_S, context
