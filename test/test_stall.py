"""benchmarks.stall: how a reader's rows are classified (late, repaired, missing), on rows
built here with known delays, and its --help.  No DDS: the harness itself is a benchmark."""

import subprocess
import sys

import pytest

from benchmarks.stall import LATE, REPAIR_SLACK, lateness
from support.package_files import ROOT

MS = 1_000_000
T0 = 1_700_000_000 * 1_000_000_000      # any wall-clock time (ns)


def stream(n, delay_of=lambda k: MS // 2, period=MS):
    """(stamp, source, received, taken, seq) of n messages `period` apart, message k received
    delay_of(k) ns after it was written and taken 1 ms after that."""
    rows = []
    for k in range(n):
        stamp = T0 + k * period
        source = stamp + 10_000
        received = source + delay_of(k)
        rows.append((stamp, source, received, received + MS, k + 1))
    return rows


def seen(rows, matched_at=T0 - 50 * MS, writers=1):
    return {'dds': rows, 'matched_at': matched_at, 'writers': writers}


def test_on_time_stream_has_nothing_late():
    result = lateness(seen(stream(100)), T0, LATE * 1e9)
    assert result['n'] == 100 and result['late'] == result['repaired'] == 0
    assert result['missing'] == result['out_of_order'] == 0
    assert result['max'] == pytest.approx(0.5e-3) and result['first_late_at'] is None
    assert result['matched_at'] == pytest.approx(-0.05)


def test_a_receive_stall_is_late_in_order_not_repaired():
    # The receiving side did not run from 20 ms to 350 ms: every message written meanwhile is
    # received at 350 ms, in order.
    def delay(k):
        return 350 * MS - (k * MS + 10_000) if 20 <= k < 350 else MS // 2
    result = lateness(seen(stream(400, delay)), T0, LATE * 1e9)
    # Late: written more than 0.1 s before 350 ms.
    assert result['late'] == sum(1 for k in range(400) if delay(k) > LATE * 1e9) == 230
    assert result['max'] == pytest.approx(delay(20) * 1e-9)
    assert result['first_late_at'] == pytest.approx(0.35)
    assert result['repaired'] == 0 and result['missing'] == 0


def test_a_repaired_message_is_received_after_its_successor():
    # Message 30 lost and resent 0.2 s later; the others on time.
    def delay(k):
        return 200 * MS if k == 30 else MS // 2
    result = lateness(seen(stream(100, delay)), T0, LATE * 1e9)
    assert result['late'] == 1 and result['repaired'] == 1
    assert result['max'] == pytest.approx(0.2)
    # A successor received within REPAIR_SLACK of it is not a repair.
    near = stream(3, lambda k: REPAIR_SLACK // 2 if k == 0 else 0, period=0)
    assert lateness(seen(near), T0, LATE * 1e9)['repaired'] == 0


def test_missing_and_out_of_order_sequence_numbers():
    rows = stream(10)
    rows = rows[:3] + rows[5:]                     # 4 and 5 never arrived
    rows[4], rows[5] = rows[5], rows[4]
    result = lateness(seen(rows), T0, LATE * 1e9)
    assert result['missing'] == 2 and result['out_of_order'] == 1


def test_a_second_writer_in_the_domain_is_an_error():
    with pytest.raises(RuntimeError, match='2 writers'):
        lateness(seen(stream(3), writers=2), T0, LATE * 1e9)


def test_help():
    done = subprocess.run([sys.executable, '-m', 'benchmarks.stall', '--help'], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and '--graph' in done.stdout and '--configs' in done.stdout


@pytest.mark.parametrize('args, reason', [(['--runs', '0'], 'must be positive'),
                                          (['--pause', '-1'], 'must not be negative'),
                                          (['--graph', '--late-join'], 'for the stand-ins')])
def test_bad_arguments_are_refused_with_a_reason(args, reason):
    done = subprocess.run([sys.executable, '-m', 'benchmarks.stall', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and reason in done.stderr and 'Traceback' not in done.stderr
