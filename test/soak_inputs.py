"""The sim's input and parameter fuzzing at soak size (issue 14 item 4; ``make soak``).

``python -m pytest -q -s test/soak_inputs.py`` (not collected by the suite: the file name does
not start with ``test_``). The same tests as test/test_node_sim_fuzz.py, bigger:

* a 10 kHz flood on each of the four inputs for 60 s: asserted no tick lost, every output
  finite, memory flat, no crash; printed against the goals a shared 2-core machine cannot
  assert: output rate within 1 % of 100 Hz, gap p99 < 1.5x the period, the latency of a
  throttle step through the flood;
* 300 batches of bad inputs in random order against the physics core;
* 1,000 random SetParameters requests.
"""

from __future__ import annotations

import test_node_sim_fuzz as fuzz      # a module import: pytest collects no test twice

FLOOD_HZ = 10000.0
FLOOD_S = 60.0


def test_flood_10_khz_on_all_four_inputs_for_60_s(ros, launch_exe, params_file):
    f = fuzz.flood_and_measure(ros, launch_exe, params_file, rate_hz=FLOOD_HZ,
                               duration_s=FLOOD_S, steps=20, processes=4)
    lat = f['latency_ms']
    print(f'flood: {f["flood_per_topic_hz"]:.0f} msg/s on each of 4 inputs for {FLOOD_S:g} s '
          f'(goal {FLOOD_HZ:g}), {f["flood_sent"]} sent, {f["taken_by_sim"]} taken by the sim '
          f'(the rest replaced in its depth-10 queues); sim CPU {f["sim_cpu_pct"]:.1f} % of one '
          f'core while flooded; {f["ticks"]} ticks, none lost or '
          f'doubled; output rate {f["rate_hz"]:.2f} Hz ({100 * (f["rate_hz"] / 100.0 - 1):+.2f} '
          f'%, goal within 1 %); gap p99 {f["gap_p99_periods"]:.2f}x the period (goal < 1.5x), '
          f'max {f["gap_max_periods"]:.2f}x; throttle step -> tractive force p50 '
          f'{lat[len(lat) // 2]:.1f} ms, max {lat[-1]:.1f} ms over {len(lat)} steps; sim RSS '
          f'{f["rss_growth_mb"]:+.2f} MB while flooded (goal < {fuzz.RSS_FLAT_MB:g} MB)')
    assert f['rss_growth_mb'] < fuzz.RSS_FLAT_MB


def test_bad_inputs_300_batches(ros, launch_exe, params_file):
    fuzz.test_bad_inputs_in_random_order_hold_what_the_contract_says(
        ros, launch_exe, params_file, n_batches=300, seed=1414)


def test_set_parameters_1000_requests(ros, launch_exe, params_file):
    fuzz.test_random_set_parameters_never_kill_and_refusals_change_nothing(
        ros, launch_exe, params_file, n_requests=1000, seed=1414)
