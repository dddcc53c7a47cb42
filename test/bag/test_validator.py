"""vcable_validate streams the bag in windows: any window size gives the report of one
window over the whole bag, and a violation at a window boundary is still found."""

import functools
import io
import math
import re

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from support.bags import BAGS, assert_validates, rewrite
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
from vcable_ros.profiles import WRAP_TURNS
from vcable_ros.stream import phase_at

WHOLE = 10**9        # one window for the whole bag


def report_text(bag, **kw):
    """The printed report without its first line (path and timing)."""
    stream, config, report, summary = check_bag(bag, **kw)
    out = io.StringIO()
    print_report(report, summary, stream, config, 1.0, out)
    return out.getvalue().split('\n', 1)[1]


@functools.cache
def _stream(bag):
    """(topic, receive time) of the messages the validator reads, in its order (receive
    time over the trajectory, state and config topics).  Cached: a bag, committed or a
    doctored copy at its own path, is not written again once read."""
    with Reader(bag) as r:
        wanted = [c for c in r.connections if c.msgtype in (JOINT_TRAJECTORY, JOINT_STATE)
                  or c.topic.endswith('/' + CONFIG)]
        return tuple((c.topic, t) for c, t, _ in r.messages(connections=wanted))


def matching_window(bag, topic, index, horizon):
    """A window size whose first window ends `horizon` after `topic`[index] was received:
    setpoints are matched up to just before it there (the carry-over of that check)."""
    stream = _stream(bag)
    at = [t for name, t in stream if name.endswith('/' + topic)][index]
    return sum(t < at + int(horizon * 1e9) for _, t in stream)


def stream_position(bag, topic, index):
    """Where the index-th message of `topic` comes in the stream the validator reads."""
    positions = [k for k, (name, _) in enumerate(_stream(bag)) if name.endswith('/' + topic)]
    if index >= len(positions):
        raise AssertionError(f'{topic}[{index}] not in {bag}')
    return positions[index]


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_tiny_windows_give_the_report_of_one_window(bag):
    whole = report_text(bag, window=WHOLE)
    assert_validates(bag, whole)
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
    """paper_eq20 has refusals, stops and approaches, watchdog_fault a stop: they cross
    windows of 200."""
    summaries = {}
    for bag in BAGS:
        _, _, _, summaries[bag.name] = check_bag(bag, window=200)
    assert summaries['paper_eq20']['refused'] > 0
    assert summaries['paper_eq20']['stops'] >= 1 and summaries['paper_eq20']['approaches'] >= 1
    assert summaries['watchdog_fault']['stops'] == 1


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
           f'on_curve: winch_1/setpoint[{k}] + winch_2/setpoint[{k}]')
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
           'matches no phase and is no stop the node makes')
    if bag.name == 'watchdog_fault':
        # The stop: the setpoints after the last phase point.
        served = set(phases.tolist())
        stop = [i for i, stamp in enumerate(b.trajectories[WINCH_SETPOINTS[0]].stamp_ns)
                if int(stamp) not in served]
        nostop = rewrite(bag, tmp_path / 'nostop', lambda t, i, m: not (
            t == WINCH_SETPOINTS[0] and i in stop))
        yield (nostop, stream_position(bag, WINCH_SETPOINTS[0], stop[0]),
               'stops: winch_1/setpoint: missing stop after phase')


# The default bag's cases (a point nudged, dropped, swapped, a stale phase, all while
# tracking) are in paper_eq20's tracking stretches as well; each bag costs ~35 s here.
BOUNDARY_BAGS = [b for b in BAGS if b.name != 'default']


@pytest.mark.parametrize('bag', BOUNDARY_BAGS, ids=[b.name for b in BOUNDARY_BAGS])
def test_violation_at_a_window_boundary_is_found(bag, tmp_path):
    k = len(reader.read_bag(bag).trajectories[WINCH_SETPOINTS[0]]) // 2
    # The message whose match must see the one before it, or the phase's other setpoints.
    target = {'nudged': (WINCH_SETPOINTS[0], k), 'dropped': (WINCH_SETPOINTS[1], k),
              'swapped': (CABLE_SETPOINTS, k + 1), 'nostop': (WINCH_SETPOINTS[0], 1),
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


def _stream_rule_cases(tmp_path):
    """Doctored copies breaking one rule of the stops, held and approaches checks on
    cable_setpoints: (copy, expected).  watchdog_fault's stop decelerates from the motion;
    paper_eq20's faults come at rest (its limits stop it on length_min), then a hold and
    rejoins by approach."""
    def stop_points(name):
        bag = next(b for b in BAGS if b.name == name)
        b = reader.read_bag(bag)
        setpoints = b.trajectories[CABLE_SETPOINTS]
        served = set(b.trajectories[PHASE].stamp_ns.tolist())
        return bag, setpoints, [i for i, stamp in enumerate(setpoints.stamp_ns)
                                if int(stamp) not in served]

    fault, setpoints, stop = stop_points('watchdog_fault')
    moving = next(i for i in stop if np.abs(setpoints.velocities[i]).max() > 0.02)
    bag, setpoints, stop = stop_points('paper_eq20')
    # The last stop at rest right after a served point (a fault at rest: one point), the
    # hold (the first may come before the bag's first phase, with no refusal to see).
    rest = max(i for i in stop if i > 0 and i - 1 not in stop
               and not np.abs(setpoints.velocities[i]).any())
    rejoin = rest + 1      # the first point of the approach after the hold

    def edit(index, change):
        def doctor(topic, i, msg):
            if topic == CABLE_SETPOINTS and i == index:
                point = msg.points[0]
                point.positions, point.velocities = change(point.positions.copy(),
                                                           point.velocities.copy())
        return doctor

    def to_rest(positions, velocities):
        return positions, velocities * 0.0

    def nudge_first(positions, velocities):
        positions[0] += 1e-3
        return positions, velocities

    def nudge_second(positions, velocities):
        positions[1] += 1e-5
        return positions, velocities

    # The stop's point set to zero speed (its l̈ kept: no motion along the curve) makes the
    # next one speed up again: no deceleration to rest.
    yield (rewrite(fault, tmp_path / 'step_stop', edit(moving, to_rest)),
           f'stops: cable_setpoints[{moving + 1}]')
    yield (rewrite(bag, tmp_path / 'served_held', edit(rejoin, nudge_first)),
           f'held: cable_setpoints[{rejoin}] serves phase')
    yield (rewrite(bag, tmp_path / 'unsynchronised', edit(rejoin + 5, nudge_second)),
           f'on_curve: cable_setpoints[{rejoin + 5}]')


def test_stream_rule_breaks_are_found(tmp_path):
    """A stop that steps to zero speed, a phase served while held (not from the held
    lengths), an approach point that leaves the curve: each fails its check, whatever the
    window."""
    for doctored, expected in _stream_rule_cases(tmp_path):
        whole = report_text(doctored, window=WHOLE)
        assert expected in whole and 'FAIL: ' in whole, (doctored.name, whole)
        assert report_text(doctored, window=97, horizon=0.3) == whole, doctored.name


# -- on_curve on doctored copies of the default bag ------------------------------------

def _pose_at(bag, index):
    """The phase of cable_setpoints[index] of `bag` (that of its stamp, at the lookahead,
    as the IK node serves it), the model there and the unit normal to the curve (m)."""
    b = reader.read_bag(bag)
    config = load_config(b)
    phases, setpoints = b.trajectories[PHASE], b.trajectories[CABLE_SETPOINTS]
    row = int(np.flatnonzero(phases.stamp_ns == setpoints.stamp_ns[index])[0])
    alpha = phase_at(*(float(x[row, 0]) for x in (
        phases.positions, phases.velocities, phases.accelerations)), config.lookahead)
    tangent = config.model.batch(alpha[0], 1.0, 0.0)[1]
    normal = np.array([-tangent[1], tangent[0]]) / np.linalg.norm(tangent)
    return config.model, alpha, normal


def _replace(bag, path, points):
    """A copy of `bag` with points {(topic, index): (l, l̇, l̈)} put in."""
    def doctor(topic, index, msg):
        if (topic, index) in points:
            point = msg.points[0]
            point.positions, point.velocities, point.accelerations = (
                np.array(x, dtype=float) for x in points[topic, index])
    return rewrite(bag, path, doctor)


def _row(text, check, topic):
    """(checked, violations) of a row of the printed table."""
    row = next(line.split() for line in text.splitlines() if line.split()[:2] == [check, topic])
    return int(row[2]), int(row[3])


DEFAULT = next(b for b in BAGS if b.name == 'default')


def test_on_curve_names_a_point_off_the_curve(tmp_path):
    """A tracking point of cable_setpoints moved 1e-6 m across the curve, and a pair of
    winch setpoints likewise: each is that one on_curve violation, found in any window."""
    k = len(reader.read_bag(DEFAULT).trajectories[CABLE_SETPOINTS]) // 2
    points = {}
    for topics, index in (((CABLE_SETPOINTS,), k), (WINCH_SETPOINTS, k + 7)):
        model, alpha, normal = _pose_at(DEFAULT, index)
        lengths, speeds, accels = model.batch(*alpha)
        lengths = lengths + 1e-6 * normal
        if len(topics) == 1:
            points[topics[0], index] = (lengths, speeds, accels)
        else:
            for c, topic in enumerate(topics):
                points[topic, index] = (lengths[c:c + 1], speeds[c:c + 1], accels[c:c + 1])
    doctored = _replace(DEFAULT, tmp_path / 'off_curve', points)
    whole = report_text(doctored, window=WHOLE)
    fails = [line for line in whole.splitlines() if line.startswith('FAIL on_curve')]
    assert len(fails) == 2, whole
    pair = f'{WINCH_SETPOINTS[0]}[{k + 7}] + {WINCH_SETPOINTS[1]}[{k + 7}]'
    for line, where in zip(fails, (pair, f'{CABLE_SETPOINTS}[{k}]')):
        # Off its phase's model, a point is judged as the stream leaving the model (an
        # approach, which the approaches check refuses where the model could follow).
        assert line.startswith(f'FAIL on_curve: {where} (due ') and ', approach)' in line, line
        # The distance to the curve is the offset: 1e-6 m (to the curve's curvature,
        # 1e-6² · |l″|/|l′|² ≈ 1e-11, and the 3 digits printed).
        assert 'length residual 1e-06 > 1e-09 m' in line, line
    assert _row(whole, 'on_curve', CABLE_SETPOINTS)[1] == 1
    assert _row(whole, 'on_curve', 'winch_1+2/setpoint')[1] == 1
    assert report_text(doctored, window=97, horizon=0.3) == whole


def test_a_point_moved_along_the_curve_is_on_it(tmp_path):
    """cable_setpoints[k] replaced by another motion along the curve (α + 1e-3 rad, other
    α̇, α̈): no longer its phase's model where the model could follow (approaches fails),
    yet a pose moving along the curve."""
    k = len(reader.read_bag(DEFAULT).trajectories[CABLE_SETPOINTS]) // 2
    model, (alpha, alpha_dot, alpha_ddot), _ = _pose_at(DEFAULT, k)
    moved = model.batch(alpha + 1e-3, 1.2 * alpha_dot, alpha_ddot + 0.1)
    whole = report_text(_replace(DEFAULT, tmp_path / 'along', {(CABLE_SETPOINTS, k): moved}),
                        window=WHOLE)
    assert f'approaches: {CABLE_SETPOINTS}[{k}] (phase ' in whole, whole
    checked, violations = _row(whole, 'on_curve', CABLE_SETPOINTS)
    assert checked == len(reader.read_bag(DEFAULT).trajectories[CABLE_SETPOINTS])
    assert violations == 0 and 'FAIL on_curve' not in whole, whole


def test_a_speed_across_the_curve_is_off_it(tmp_path):
    """cable_setpoints[k] at its pose but with l̇ turned off l′ by 1e-6 m/s: no α̇ makes
    l̇ = l′α̇, so on_curve fails there, on the speed."""
    k = len(reader.read_bag(DEFAULT).trajectories[CABLE_SETPOINTS]) // 2
    model, alpha, normal = _pose_at(DEFAULT, k)
    lengths, speeds, accels = model.batch(*alpha)
    whole = report_text(_replace(DEFAULT, tmp_path / 'across', {
        (CABLE_SETPOINTS, k): (lengths, speeds + 1e-6 * normal, accels)}), window=WHOLE)
    (line,) = [line for line in whole.splitlines() if line.startswith('FAIL on_curve')]
    assert line.startswith(f'FAIL on_curve: {CABLE_SETPOINTS}[{k}] (due '), line
    assert 'speed residual 1e-06 > ' in line and 'length residual' not in line, line


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_phases_wrapped_by_whole_turns_validate_as_recorded(bag, tmp_path):
    """Issue 25: an endless trajectory wraps its α by 64 turns (profiles.WRAP_TURNS), a
    jump of the phase to the same pose.  Each bag with its phases shifted by −64 turns in
    every other block of 97 (half the phases of each stretch, tracking, stopping, held or
    refused, 64 turns off, and a wrap each way at every block's edge, wherever it falls)
    gives the report of the bag as recorded, to the rounding of its worst values."""
    turns = 2 * math.pi * WRAP_TURNS

    def wrap(topic, index, msg):
        if topic == PHASE and (index // 97) % 2:
            msg.points[0].positions = msg.points[0].positions - turns

    def counts(text):
        # The worst values are rounding apart: α near 402 rad is rounded to 6e-14 rad.
        return re.sub(r'\d\.\d+e-1[3-7]', 'rounding', text)

    wrapped = report_text(rewrite(bag, tmp_path / 'wrapped', wrap), window=WHOLE)
    assert counts(wrapped) == counts(report_text(bag, window=WHOLE))
    assert_validates(bag, wrapped)


def test_a_jerk_step_at_a_window_boundary_is_found(tmp_path):
    """The jerk check carries the last point across windows: a step into the point that
    opens a window is found there, as in one window over the whole bag."""
    k = len(reader.read_bag(DEFAULT).trajectories[CABLE_SETPOINTS]) // 2

    def doctor(topic, index, msg):
        if topic == CABLE_SETPOINTS and index >= k:
            point = msg.points[0]
            accelerations = point.accelerations.copy()
            accelerations[0] += 0.1      # a step of 0.1 m/s^2: ~10 m/s^3 over a period
            point.accelerations = accelerations

    doctored = rewrite(DEFAULT, tmp_path / 'jerk_step', doctor)
    jerk = {'overrides': {'jerk_max': 5.0}}
    whole = report_text(doctored, window=WHOLE, **jerk)
    (line,) = [x for x in whole.splitlines() if x.startswith('FAIL jerk: ')]
    assert line.startswith(f'FAIL jerk: {CABLE_SETPOINTS}[{k}] (due '), whole
    position = stream_position(DEFAULT, CABLE_SETPOINTS, k)
    for window in (position, position + 1):
        assert report_text(doctored, window=window, **jerk) == whole, window
