"""vcable_validate on the bags of bags/, on doctored copies of them, and on broken bags."""

import re
import shutil
import subprocess

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin

from support.bags import BAGS, OFF_CURVE, assert_validates, jerk_rows, rewrite, setpoint_arrays
from support.package_files import BIN, ROOT
from vcable_ros import params
from vcable_ros.bag import reader
from vcable_ros.bag.config import load_config
from vcable_ros.bag.replay import replay_ik
from vcable_ros.bag.validator import validate
from vcable_ros.cli import validate as validate_cli
from vcable_ros.contract import (
    CABLE_SETPOINTS,
    CONFIG,
    PHASE,
    SETPOINTS,
    STATES,
    WINCH_SETPOINTS,
    resolve,
)
from vcable_ros.stream import ACCEL_ROUNDING


def run_validate(*args, capsys):
    code = validate_cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_recorded_bags_validate(bag, capsys):
    code, out, err = run_validate(bag, capsys=capsys)
    assert code == (1 if bag.name in OFF_CURVE else 0), out + err
    assert_validates(bag, out)
    # The jerk check judges every setpoint by the run's jerk_max; a run without one (ik_node
    # keeps no jerk limit yet: .inf, null in vcable_config), or a bag recorded before
    # jerk_max existed, says so rather than passing.
    rows = jerk_rows(out)
    assert set(rows) == set(SETPOINTS), out
    recorded = reader.read_bag(bag)
    jerk_max = recorded.config['parameters'].get('jerk_max', 'none')
    if jerk_max is None:
        assert all(rows[t] == (0, 0, '', 'not checked: jerk_max is inf') for t in SETPOINTS), out
    elif jerk_max != 'none':
        assert all(rows[t][:2] == (len(recorded.trajectories[t]), 0) and rows[t][3] == 'ok'
                   for t in SETPOINTS), out
    else:
        assert all(rows[t] == (0, 0, '', 'not checked: the bag has no jerk_max (give '
                                         '--jerk-max)') for t in SETPOINTS), out


def test_bags_are_what_they_claim():
    summaries = {}
    for bag in BAGS:
        b = reader.read_bag(bag)
        _, summary = validate(b, load_config(b))
        summaries[bag.name] = summary
    assert summaries['default']['refused'] == 0 and summaries['default']['phases'] > 2000
    assert summaries['paper_eq20']['refused'] > 0
    # paper_eq20 (rejoin auto): the first refusal stops, the next valid phase rejoins.
    assert summaries['paper_eq20']['stops'] >= 1 and summaries['paper_eq20']['approaches'] >= 1
    assert summaries['watchdog_fault']['stops'] == 1 and \
        summaries['watchdog_fault']['approaches'] == 0


def test_sqlite3_copy_validates(tmp_path, capsys):
    copy = rewrite(ROOT / 'bags' / 'default', tmp_path / 'sqlite', storage=StoragePlugin.SQLITE3)
    assert any(copy.glob('*.db3'))
    code, out, err = run_validate(copy, capsys=capsys)
    assert code == 0, out + err


def _middle(bag, topic):
    return len(reader.read_bag(bag).trajectories[topic]) // 2


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_doctored_copies_fail_with_the_right_message(bag, tmp_path, capsys):
    k = _middle(bag, WINCH_SETPOINTS[0])
    # Pick setpoints of accepted phases (not a hold): the middle of the run is moving.

    def nudge(topic, index, msg):
        if topic == WINCH_SETPOINTS[0] and index == k:
            positions = msg.points[0].positions.copy()
            positions[0] += 1e-6
            msg.points[0].positions = positions

    code, out, _ = run_validate(rewrite(bag, tmp_path / 'nudged', nudge), capsys=capsys)
    assert code == 1
    # 1 µm off: no pose (on_curve, whatever the point was); a tracking point also leaves
    # the model where the model's point could follow (approaches).
    # The residual is the distance to the nearest pose: at most the 1 µm moved.
    line = next(x for x in out.splitlines()
                if x.startswith(f'FAIL on_curve: winch_1/setpoint[{k}] + winch_2/setpoint[{k}]'))
    residual = float(re.search(r'length residual (\S+) >', line).group(1))
    assert 1e-9 < residual <= 1e-6 * (1 + 1e-9), line

    def drop(topic, index, msg):
        return not (topic == WINCH_SETPOINTS[1] and index == k)

    code, out, _ = run_validate(rewrite(bag, tmp_path / 'dropped', drop), capsys=capsys)
    assert code == 1
    assert 'one_per_phase: winch_2/setpoint: no setpoint for accepted phase' in out

    sp = reader.read_bag(bag).trajectories[CABLE_SETPOINTS].stamp_ns
    swapped = {k: int(sp[k + 1]), k + 1: int(sp[k])}

    def swap(topic, index, msg):
        if topic == CABLE_SETPOINTS and index in swapped:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(swapped[index],
                                                                    1_000_000_000)

    code, out, _ = run_validate(rewrite(bag, tmp_path / 'swapped', swap), capsys=capsys)
    assert code == 1
    assert 'stamps: cable_setpoints' in out


def test_missing_stop_and_refusal_broken(tmp_path, capsys):
    fault = ROOT / 'bags' / 'watchdog_fault'
    b = reader.read_bag(fault)
    served = set(b.trajectories[PHASE].stamp_ns.tolist())
    stop = [i for i, stamp in enumerate(b.trajectories[WINCH_SETPOINTS[0]].stamp_ns)
            if int(stamp) not in served]
    code, out, _ = run_validate(rewrite(fault, tmp_path / 'nostop', lambda t, i, m: not (
        t == WINCH_SETPOINTS[0] and i in stop)), capsys=capsys)
    assert code == 1 and 'stops: winch_1/setpoint: missing stop after phase' in out

    eq20 = ROOT / 'bags' / 'paper_eq20'
    b = reader.read_bag(eq20)
    config = load_config(b)
    reasons = replay_ik(b.trajectories[PHASE], config).reasons
    refused = sorted(reasons)[len(reasons) // 2]
    stamp = b.trajectories[PHASE].stamp_ns[refused]
    k = _middle(eq20, WINCH_SETPOINTS[0])

    def restamp(topic, index, msg):
        if topic == WINCH_SETPOINTS[0] and index == k:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)

    code, out, _ = run_validate(rewrite(eq20, tmp_path / 'refused', restamp), capsys=capsys)
    assert code == 1 and f'refusals: winch_1/setpoint[{k}]' in out and 'limit' in out


def _storage_file(bag):
    return next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))


def _cli(*args):
    """The console script as a user runs it: one line on stderr, no traceback."""
    result = subprocess.run([str(BIN / 'vcable_validate'), *map(str, args)],
                            capture_output=True, text=True, timeout=60)
    return result.returncode, result.stdout, result.stderr


@pytest.mark.parametrize('damage', ['corrupt', 'truncated', 'no_metadata', 'missing',
                                    'not_a_bag', 'missing_topics'])
def test_broken_bags_exit_2_with_one_line(damage, tmp_path):
    bag = tmp_path / 'bag'
    if damage == 'missing_topics':
        rewrite(ROOT / 'bags' / 'default', bag,
                keep=(resolve(STATES[0]), resolve(CONFIG)))
    elif damage == 'missing':
        bag = tmp_path / 'nowhere'
    elif damage == 'not_a_bag':
        bag.mkdir()
        (bag / 'notes.txt').write_text('hello')
    else:
        shutil.copytree(ROOT / 'bags' / 'default', bag)
        data = _storage_file(bag)
        raw = bytearray(data.read_bytes())
        if damage == 'corrupt':
            # Garbage over the middle half: chunks, indexes and all.
            quarter = len(raw) // 4
            raw[quarter:3 * quarter] = bytes(range(256)) * (2 * quarter // 256) + bytes(
                2 * quarter % 256)
            data.write_bytes(bytes(raw))
        elif damage == 'truncated':
            data.write_bytes(bytes(raw[:len(raw) // 2]))
        else:
            (bag / 'metadata.yaml').unlink()
    code, out, err = _cli(bag)
    assert code == 2, out + err
    assert 'Traceback' not in err and err.count('\n') == 1, err
    assert err.startswith('vcable_validate: error: ')
    if damage == 'missing_topics':
        assert 'lacks the topics' in err and PHASE in err


def test_usage_errors_exit_2(tmp_path):
    assert _cli()[0] == 2
    code, _, err = _cli(ROOT / 'bags' / 'default', '--params-file', tmp_path / 'none.yaml')
    assert code == 2 and 'Traceback' not in err and err.count('\n') == 1


def _rows(out):
    """The check table of a printed report, without the jerk rows."""
    return [line for line in out.splitlines()
            if line.endswith((' ok', ' FAIL')) and not line.startswith('jerk ')]


def test_params_file_instead_of_recorded_config(capsys):
    eq20 = ROOT / 'bags' / 'paper_eq20'
    code, out, err = run_validate(eq20, '--params-file', ROOT / 'bags' / 'paper_eq20.yaml',
                                  capsys=capsys)
    assert 'configuration: params file' in out and 'paper_eq20 geometry' in out
    # The run's params file gives the same configuration as the recorded vcable_config,
    # and a jerk_max (the default where it gives none), which the jerk check judges by: a
    # bag recorded before jerk_max has none of its own.
    _, recorded, _ = run_validate(eq20, capsys=capsys)
    assert _rows(out) == _rows(recorded), out + recorded
    jerk_max = params.load_params_file(ROOT / 'bags' / 'paper_eq20.yaml', 'ik_node')['jerk_max']
    assert f'jerk {jerk_max} m/s^3' in out
    _, judged, _ = run_validate(eq20, '--jerk-max', str(jerk_max), capsys=capsys)
    assert jerk_rows(out) == jerk_rows(judged) and all(
        row[3] in ('ok', 'FAIL', 'not checked: jerk_max is inf')
        for row in jerk_rows(out).values()), out
    assert code == int(any(row[3] == 'FAIL' for row in jerk_rows(out).values())), out + err
    # The wrong configuration is caught: the default geometry explains none of the setpoints.
    code, out, _ = run_validate(ROOT / 'bags' / 'paper_eq20', '--params-file',
                                ROOT / 'bags' / 'default.yaml', capsys=capsys)
    assert code == 1


def test_a_malformed_first_phase_is_that_one_message(tmp_path, capsys):
    """The contract's joint names are the reference, not the first message's: a first
    phase with wrong joint names is refused (shape) and every later one checked as usual."""
    def rename(topic, index, msg):
        if topic == PHASE and index == 0:
            msg.joint_names = ['wrong']

    copy = rewrite(ROOT / 'bags' / 'default', tmp_path / 'renamed', rename)
    b = reader.read_bag(copy)
    phases = b.trajectories[PHASE]
    assert phases.names == (PHASE,)
    assert list(phases.problems) == [0] and not phases.well_formed[0]
    assert phases.well_formed[1:].all()
    _, summary = validate(b, load_config(b))
    assert summary['refused'] == 1
    code, out, err = run_validate(copy, capsys=capsys)
    # The IK node accepted the original phase 0: its setpoints now carry a refused
    # phase's stamp, on each setpoint topic; nothing else is wrong.
    assert code == 1, out + err
    fails = [line for line in out.splitlines() if line.startswith('FAIL ')]
    assert len(fails) == 3, out
    # (the first setpoint of phase 0: the recording may begin with setpoints of earlier
    # phases, in flight when it started)
    first = next(j for j, stamp in enumerate(b.trajectories[CABLE_SETPOINTS].stamp_ns)
                 if stamp == phases.stamp_ns[0])
    assert all(line.startswith('FAIL refusals: ') and f'[{first}] carries the stamp' in line and
               "of phase 0, which the configuration refuses (shape: joint_names ['wrong'])"
               in line for line in fails), out
    assert 'FAIL: 3 violation(s)' in out and 'refused 1' in out


def test_a_state_with_wrong_joint_names_is_reported(tmp_path, capsys):
    def rename(topic, index, msg):
        if topic == STATES[0] and index == 0:
            msg.name = ['wrong']

    copy = rewrite(ROOT / 'bags' / 'default', tmp_path / 'renamed', rename)
    states = reader.read_bag(copy).states[STATES[0]]
    assert states.names == ('cable_1',) and list(states.problems) == [0]
    code, out, _ = run_validate(copy, capsys=capsys)
    assert code == 1
    assert "tracking: winch_1/state[0]: joint_names ['wrong'], expected ['cable_1']" in out
    assert 'FAIL: 1 violation(s)' in out


@pytest.mark.parametrize('args', [
    ('--tolerance', 'nan'), ('--tolerance', '-0.001'), ('--tolerance', 'inf'),
    ('--state-tolerance', 'nan'), ('--state-tolerance', '-0.1'),
    ('--timing-slack', 'nan'), ('--timing-slack', '-0.01'),
    ('--window', '0'), ('--window', '-5')])
def test_bad_numeric_options_are_usage_errors(args, capsys):
    """With NaN every `diff > tol` is false: the checks would silently pass."""
    code, out, err = run_validate(ROOT / 'bags' / 'default', *args, capsys=capsys)
    assert code == 2 and not out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'vcable_validate: error: {args[0]} '), err


# -- --tensions (issue 13) --------------------------------------------------------------

def _slack_phases(bag_path, **dynamics):
    """The recorded phases without a taut pair of tensions, from the core directly: each at
    its due time, a lookahead after its stamp (stream.phase_at), as the IK node sends it."""
    from vcable_ros.dynamics import Dynamics, TensionModel
    from vcable_ros.kinematics import Geometry
    from vcable_ros.stream import phase_at
    bag = reader.read_bag(bag_path)
    phases = bag.trajectories[PHASE]
    due = phase_at(phases.positions[:, 0], phases.velocities[:, 0], phases.accelerations[:, 0],
                   bag.config['parameters']['lookahead'])
    out = TensionModel(Geometry(), Dynamics(**dynamics)).batch(*due)
    return int((~out.feasible).sum()), int(out.feasible.size)


@pytest.mark.parametrize('options, dynamics', [
    ((), {}),
    (('--gravity=0,-9.81',), {'gravity': (0.0, -9.81)}),
    (('--tension-min', '0.2', '--mass', '3'), {'tension_min': 0.2, 'mass': 3.0}),
])
def test_tensions_counts_every_slack_phase_sent(options, dynamics, capsys):
    default = ROOT / 'bags' / 'default'
    slack, phases = _slack_phases(default, **dynamics)
    code, out, err = run_validate(default, '--tensions', *options, capsys=capsys)
    assert code == 1, err
    row = next(line.split() for line in out.splitlines() if line.startswith('tensions '))
    assert row[1:4] == [PHASE, str(phases), str(slack)] and row[-1] == 'FAIL'
    assert 'is sent to the winches but has no taut cable tensions' in out
    assert f'FAIL: {slack} violation(s)' in out


def test_without_tensions_there_is_no_tension_row(capsys):
    code, out, _ = run_validate(ROOT / 'bags' / 'default', capsys=capsys)
    assert code == 0 and not any(line.startswith('tensions ') for line in out.splitlines())


@pytest.mark.parametrize('args, words', [
    (('--tensions', '--mass', '-1'), 'mass must be in'),
    (('--tensions', '--tension-min', '200'), 'tension_min (200.0) must not exceed'),
    (('--tensions', '--gravity=nan,0'), 'gravity must hold finite numbers'),
    (('--inertia', '0.1'), '--inertia need --tensions'),
])
def test_bad_tension_options_are_one_usage_error(args, words, capsys):
    code, out, err = run_validate(ROOT / 'bags' / 'default', *args, capsys=capsys)
    assert code == 2 and out == ''
    assert err.count('\n') == 1 and err.startswith('vcable_validate: error:') and words in err


# -- jerk (issue 24, item 3) -------------------------------------------------------------

def _jerk_figures(bag, topic, jerk_max):
    """Independent of the validator: per setpoint of `topic` (but the first) whether its
    acceleration changes by more than jerk_max·Δt (+ the contract's rounding) on some
    cable, and |Δl̈|/(jerk_max·Δt) per cable."""
    due, accels = setpoint_arrays(bag, topic)
    dt = np.diff(due)[:, None] * 1e-9
    change = np.abs(np.diff(accels, axis=0))
    return (change > jerk_max * dt + 2 * ACCEL_ROUNDING).any(axis=1), change / (jerk_max * dt)


def test_the_jerk_check_counts_what_the_bags_arrays_count(capsys):
    """paper_eq20 with --jerk-max 5: on each topic the jerk check fails exactly the points
    the bag's own arrays break it at.  Recorded by a stream that keeps a finite jerk_max,
    it passes; recorded without one (ik_node keeps none yet: jerk_max null), its stops and
    approaches step the acceleration, and the check says where."""
    eq20 = ROOT / 'bags' / 'paper_eq20'
    code, out, _ = run_validate(eq20, '--jerk-max', '5', capsys=capsys)
    assert 'jerk 5.0 m/s^3' in out
    rows = jerk_rows(out)
    for topic in SETPOINTS:
        beyond, ratio = _jerk_figures(eq20, topic, 5.0)
        checked, violations, worst, result = rows[topic]
        assert (checked, violations) == (len(ratio) + 1, int(beyond.sum())), out
        assert result == ('FAIL' if beyond.any() else 'ok'), out
        assert float(worst) == pytest.approx(ratio.max(), rel=5e-3), out
        if beyond.any():
            first = int(np.flatnonzero(beyond)[0]) + 1
            assert f'FAIL jerk: {topic}[{first}] (due ' in out, out
    if reader.read_bag(eq20).config['parameters'].get('jerk_max') is not None:
        assert code == 0 and 'FAIL jerk' not in out, out
        return
    assert code == 1 and rows[WINCH_SETPOINTS[1]][1] > 0
    assert 'acceleration changes by ' in out and 'beyond jerk_max 5.0 m/s^3' in out


def _stepped(bag, tmp_path, k, scale, jerk_max=5.0):
    """A copy of `bag` whose cable_2 acceleration on cable_setpoints changes by
    scale·jerk_max·Δt into point k (in the direction it changes) and is shifted as much from
    there on: one step, the steps after it as recorded."""
    due, accels = setpoint_arrays(bag, CABLE_SETPOINTS)
    change = accels[k, 1] - accels[k - 1, 1]
    shift = np.copysign(scale * jerk_max * (due[k] - due[k - 1]) * 1e-9, change) - change

    def step(topic, index, msg):
        if topic == CABLE_SETPOINTS and index >= k:
            point = msg.points[0]
            accelerations = point.accelerations.copy()
            accelerations[1] += shift
            point.accelerations = accelerations

    return rewrite(bag, tmp_path / f'step_{scale}', step)


@pytest.mark.parametrize('scale', [1.01, 0.99])
def test_one_acceleration_step_beyond_jerk_max_fails_there(scale, tmp_path, capsys):
    """The default bag keeps jerk_max 5 m/s^3 with room (its worst step, as its arrays give
    it); one step of 1.01·jerk_max·Δt fails the jerk check there and nowhere else, one of
    0.99 passes it (the other checks see a doctored acceleration, theirs to report)."""
    default = ROOT / 'bags' / 'default'
    code, out, _ = run_validate(default, '--jerk-max', '5', capsys=capsys)
    assert code == 0, out
    for topic, (checked, violations, worst, result) in jerk_rows(out).items():
        _, ratio = _jerk_figures(default, topic, 5.0)
        assert (checked, violations, result) == (len(ratio) + 1, 0, 'ok')
        assert float(worst) == pytest.approx(ratio.max(), rel=5e-3) and ratio.max() < 0.2
    k = _middle(default, CABLE_SETPOINTS)
    code, out, _ = run_validate(_stepped(default, tmp_path, k, scale), '--jerk-max', '5',
                                capsys=capsys)
    assert code == 1
    rows = jerk_rows(out)
    assert all(rows[t][1] == 0 and rows[t][3] == 'ok' for t in WINCH_SETPOINTS), out
    if scale > 1:
        assert rows[CABLE_SETPOINTS][1] == 1 and rows[CABLE_SETPOINTS][3] == 'FAIL', out
        (line,) = [x for x in out.splitlines() if x.startswith('FAIL jerk: ')]
        assert line.startswith(f'FAIL jerk: {CABLE_SETPOINTS}[{k}] (due '), line
        assert 'cable_2: acceleration changes by ' in line and ' m/s^3 beyond jerk_max 5.0' in line
        assert float(rows[CABLE_SETPOINTS][2]) == pytest.approx(1.01, abs=5e-3)
    else:
        assert rows[CABLE_SETPOINTS][1] == 0 and rows[CABLE_SETPOINTS][3] == 'ok', out
        assert float(rows[CABLE_SETPOINTS][2]) == pytest.approx(0.99, abs=5e-3)


def test_jerk_max_inf_is_no_check_and_bad_values_are_usage_errors(capsys):
    code, out, _ = run_validate(ROOT / 'bags' / 'paper_eq20', '--jerk-max', 'inf',
                                capsys=capsys)
    assert code == 0 and 'jerk inf m/s^3' in out
    assert {row[3] for row in jerk_rows(out).values()} == {'not checked: jerk_max is inf'}
    for value, words in (('nan', 'jerk_max must be a finite number or .inf, got nan'),
                         ('-1', 'jerk_max must be in [0.001, inf], got -1.0'),
                         ('0', 'jerk_max must be in [0.001, inf], got 0.0')):
        code, out, err = run_validate(ROOT / 'bags' / 'default', '--jerk-max', value,
                                      capsys=capsys)
        assert code == 2 and out == '' and err == f'vcable_validate: error: {words}\n', err
