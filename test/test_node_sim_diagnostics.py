"""The sim's health on /diagnostics: its full name, the documented keys, counted bad inputs.

In process: the probe sends one clamped throttle and one refused gear; the next reports count
them and say WARN; every key of docs/interfaces.md#diagnostics is present.
"""

from __future__ import annotations

import os
import re

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from std_msgs.msg import Float64, Int8

from conftest import REPO
from test_node_sim_inprocess import make_sim


def documented_keys():
    text = open(os.path.join(REPO, 'docs/interfaces.md')).read()
    section = text[text.index('### Diagnostics'):text.index('## The coastdown node')]
    return set(re.findall(r'^\| `(\w+)` \|', section, re.M))


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


def test_diagnostics_name_the_node_and_count_bad_inputs(ros):
    make_sim(ros, input_timeout_s=0.0)
    diag = ros.record(DiagnosticArray, '/diagnostics', 100)
    ours = [lambda: [s for m in diag.messages for s in m.status if s.name == '/sim']]
    assert ros.spin_until(lambda: len(ours[0]()) >= 1, 30.0)
    first = ours[0]()[-1]
    assert set(values_of(first)) == documented_keys()
    assert first.hardware_id == 'vehicle_longdyn'
    throttle = ros.publisher(Float64, '/throttle')
    gear = ros.publisher(Int8, '/gear')
    ros.publish_until_matched(throttle, Float64(data=1.7))
    ros.publish_until_matched(gear, Int8(data=9))
    count = len(ours[0]())

    def counted():
        got = ours[0]()[count:]
        return any(values_of(s)['inputs_clamped'] == '1' and values_of(s)['inputs_refused'] == '1'
                   for s in got)
    assert ros.spin_until(counted, 30.0)
    reports = ours[0]()[count:]
    report = next(s for s in reports if values_of(s)['inputs_clamped'] == '1'
                  and values_of(s)['inputs_refused'] == '1')
    assert report.level == DiagnosticStatus.WARN
    # a report's message names its own period's counts, and its warnings are those of the
    # last 2 s: the two inputs may have been taken on either side of a period's end, and the
    # clamp may be older than 2 s by the time the refusal is counted (a loaded machine), even
    # reported before `count`; so each is looked for in the reports up to this one
    upto = ours[0]()
    upto = upto[:next(i for i, s in enumerate(upto) if s is report) + 1]
    named = ' '.join(s.message for s in upto)
    assert '1 clamped' in named and '1 refused' in named, named
    warned = ' '.join(values_of(s)['warnings'] for s in upto)
    assert 'throttle = 1.7 is out of range' in warned, warned
    assert values_of(report)['lockstep'] == 'false' and int(values_of(report)['ticks']) > 0
