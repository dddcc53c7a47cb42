"""vcable_validate streams the bag in windows: any window size gives the report of one
window over the whole bag, and a violation at a window boundary is still found."""

import io

import pytest
from rosbags.rosbag2 import Reader

from support.bags import BAGS, expected_report, rewrite
from vcable_ros.bag import reader
from vcable_ros.bag.config import load_config
from vcable_ros.bag.report import print_report
from vcable_ros.bag.validator import check_bag, validate
from vcable_ros.contract import (
    CABLE_SETPOINTS,
    CONFIG,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    PHASE,
    WINCH_SETPOINTS,
)

WHOLE = 10**9        # one window for the whole bag


def report_text(bag, **kw):
    """The printed report without its first line (path and timing)."""
    stream, config, report, summary = check_bag(bag, **kw)
    out = io.StringIO()
    print_report(report, summary, stream, config, 1.0, out)
    return out.getvalue().split('\n', 1)[1]


def _stream(bag):
    with Reader(bag) as r:
        wanted = [c for c in r.connections if c.msgtype in (JOINT_TRAJECTORY, JOINT_STATE)
                  or c.topic.endswith('/' + CONFIG)]
        return [(c.topic, t) for c, t, _ in r.messages(connections=wanted)]


def matching_window(bag, topic, index, horizon):
    """A window size whose first window ends `horizon` after `topic`[index] was received:
    setpoints are matched up to just before it there (the carry-over of that check)."""
    stream = _stream(bag)
    at = [t for name, t in stream if name.endswith('/' + topic)][index]
    return sum(t < at + int(horizon * 1e9) for _, t in stream)


def stream_position(bag, topic, index):
    """Where the index-th message of `topic` comes in the stream the validator reads
    (receive-time order over the trajectory, state and config topics)."""
    with Reader(bag) as r:
        wanted = [c for c in r.connections if c.msgtype in (JOINT_TRAJECTORY, JOINT_STATE)
                  or c.topic.endswith('/' + CONFIG)]
        seen = 0
        for position, (c, _, _) in enumerate(r.messages(connections=wanted)):
            if c.topic.endswith('/' + topic):
                if seen == index:
                    return position
                seen += 1
    raise AssertionError(f'{topic}[{index}] not in {bag}')


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_tiny_windows_give_the_report_of_one_window(bag):
    whole = report_text(bag, window=WHOLE)
    assert expected_report(bag, whole)[0], whole
    # The in-memory API (read_bag + validate) is the same pass over one window.
    b = reader.read_bag(bag)
    report, summary = validate(b, load_config(b))
    out = io.StringIO()
    print_report(report, summary, b, load_config(b), 1.0, out)
    assert out.getvalue().split('\n', 1)[1] == whole
    for window in (200, 333):
        assert report_text(bag, window=window) == whole, window
    # A short horizon settles phases and drops setpoints every few windows.
    assert report_text(bag, window=97, horizon=0.3) == whole
    # Tracking from the period of the first 200 setpoints: checked window by window,
    # with the setpoints it no longer needs dropped (carry: the last one and its segment).
    whole = report_text(bag, window=WHOLE, period_sample=200)
    assert 'tracking' in whole
    for window, horizon in ((200, 5.0), (97, 0.3), (31, 0.5)):
        assert report_text(bag, window=window, horizon=horizon, period_sample=200) == whole


def test_bags_carry_what_the_windows_must_carry():
    """paper_eq20 has refusals and watchdog_fault a hold: both cross windows of 200."""
    summaries = {}
    for bag in BAGS:
        _, _, _, summaries[bag.name] = check_bag(bag, window=200)
    assert summaries['paper_eq20']['refused'] > 0
    assert summaries['watchdog_fault']['holds expected'] == 1


def _boundary_cases(bag, tmp_path):
    """(doctored copy, window that puts the doctored message first in a window, the
    message expected); the kinds of test/cli/test_validate.py's doctored copies."""
    b = reader.read_bag(bag)
    k = len(b.trajectories[WINCH_SETPOINTS[0]]) // 2

    def nudge(topic, index, msg):
        if topic == WINCH_SETPOINTS[0] and index == k:
            positions = msg.points[0].positions.copy()
            positions[0] += 1e-6
            msg.points[0].positions = positions

    yield (rewrite(bag, tmp_path / 'nudged', nudge), stream_position(bag, WINCH_SETPOINTS[0], k),
           f'values: winch_1/setpoint[{k}]')
    # A dropped message: the one after it opens the window.
    dropped = rewrite(bag, tmp_path / 'dropped', lambda t, i, m: not (
        t == WINCH_SETPOINTS[1] and i == k))
    yield (dropped, stream_position(bag, WINCH_SETPOINTS[1], k),
           'one_per_phase: winch_2/setpoint: no setpoint for accepted phase')
    sp = b.trajectories[CABLE_SETPOINTS].stamp_ns
    swapped = {k: int(sp[k + 1]), k + 1: int(sp[k])}

    def swap(topic, index, msg):
        if topic == CABLE_SETPOINTS and index in swapped:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(swapped[index],
                                                                    1_000_000_000)

    yield (rewrite(bag, tmp_path / 'swapped', swap),
           stream_position(bag, CABLE_SETPOINTS, k + 1), 'stamps: cable_setpoints')
    # A stale phase (the stamp of one five before it) that opens a window: refused only
    # if the newest stamp before it is carried over.
    phases = b.trajectories[PHASE].stamp_ns
    p = len(phases) // 2

    def stale(topic, index, msg):
        if topic == PHASE and index == p:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(phases[p - 5]),
                                                                    1_000_000_000)

    yield (rewrite(bag, tmp_path / 'stale', stale), stream_position(bag, PHASE, p),
           'matches no phase and no watchdog hold')
    if bag.name == 'watchdog_fault':
        holds = [i for i, v in enumerate(b.trajectories[WINCH_SETPOINTS[0]].velocities[:, 0])
                 if v == 0.0 and i > 10]
        last = holds[-1]
        nohold = rewrite(bag, tmp_path / 'nohold', lambda t, i, m: not (
            t == WINCH_SETPOINTS[0] and i == last))
        yield (nohold, stream_position(bag, WINCH_SETPOINTS[0], last),
               'holds: winch_1/setpoint: no hold after phase')


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_violation_at_a_window_boundary_is_found(bag, tmp_path):
    k = len(reader.read_bag(bag).trajectories[WINCH_SETPOINTS[0]]) // 2
    # The message whose match must see the one before it, or the phase's other setpoints.
    target = {'nudged': (WINCH_SETPOINTS[0], k), 'dropped': (WINCH_SETPOINTS[1], k),
              'swapped': (CABLE_SETPOINTS, k + 1), 'nohold': (WINCH_SETPOINTS[0], 1),
              'stale': (WINCH_SETPOINTS[0], k)}
    for doctored, position, expected in _boundary_cases(bag, tmp_path):
        whole = report_text(doctored, window=WHOLE)
        assert expected in whole and 'FAIL: ' in whole, (doctored.name, whole)
        # Windows of `position` messages: the doctored one opens the second window (and
        # every later multiple), once with the default horizon and once with a short one.
        for window in (position, position + 1, position - 1):
            assert report_text(doctored, window=window) == whole, (doctored.name, window)
        assert report_text(doctored, window=position, horizon=0.3) == whole, doctored.name
        for horizon in (0.3, 5.0):
            window = matching_window(doctored, *target[doctored.name], horizon)
            assert report_text(doctored, window=window, horizon=horizon) == whole, (
                doctored.name, horizon)
