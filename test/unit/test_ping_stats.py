"""The pure statistics of tps_ping (no ROS needed)."""

import math

import pytest

from tps_sim_bridge.nodes.ping import (format_summary, parse_summary, percentile,
                                      summarize, topic_names)


def test_percentile_nearest_rank():
    data = [5.0, 1.0, 4.0, 2.0, 3.0]
    assert percentile(data, 50) == 3.0
    assert percentile(data, 0) == 1.0
    assert percentile(data, 100) == 5.0
    assert percentile(data, 99) == 5.0          # fewer than 100 samples: the maximum
    assert percentile(list(range(1, 201)), 99) == 198
    assert math.isnan(percentile([], 50))
    with pytest.raises(ValueError):
        percentile(data, 101)


def test_summarize_counts_and_ms():
    s = summarize(4, [0.001, 0.002, 0.003], corrupt=1, unexpected=2)
    assert (s.sent, s.received, s.lost, s.corrupt, s.unexpected) == (4, 3, 1, 1, 2)
    assert s.rtt_median_ms == pytest.approx(2.0)
    assert s.rtt_p99_ms == pytest.approx(3.0) and s.rtt_max_ms == pytest.approx(3.0)
    assert not s.ok
    assert summarize(3, [0.001] * 3).ok
    assert not summarize(0, []).ok              # nothing sent is not a success
    with pytest.raises(ValueError):
        summarize(1, [0.1, 0.2])


def test_summary_line_round_trip():
    s = summarize(10, [0.0005 * (i + 1) for i in range(10)])
    d = parse_summary('[INFO] [node]: ' + format_summary(s))
    assert d['sent'] == 10 and d['received'] == 10 and d['lost'] == 0
    assert d['rtt_median_ms'] == pytest.approx(s.rtt_median_ms, abs=1e-3)
    assert d['rtt_p99_ms'] == pytest.approx(5.0, abs=1e-3)
    assert math.isnan(parse_summary(format_summary(summarize(0, [])))['rtt_median_ms'])


def test_topic_names():
    assert topic_names('') == ('ping', 'pong')
    assert topic_names('diag/') == ('diag/ping', 'diag/pong')
    assert topic_names('/lab') == ('/lab/ping', '/lab/pong')
