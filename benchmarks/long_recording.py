"""Section 10: an hour-long recording at 100 Hz, offline: how the bag scales with the run.

An hour of the recorder's load at the graph's default rate (benchmarks/recorder.py's
messages: one per tick on each of the seven streaming contract topics, 100 ticks/s, so
2.52 M messages, plus the latched vcable_config) is fed to SplitBag (bag/writer.py) in
this process with fake receive times (the tick's time, 1 µs apart within a tick), as
vcable_record feeds it: no DDS, no waiting, so the hour takes what writing it costs.
Two policies side by side, each as vcable_record drives the writer:

- before: a split closed every 0.5 s (the former --split-seconds timer: `rotate()` every
  0.5 s of the fake time), each listed in a metadata.yaml that lists every split and is
  rewritten and fsynced at each, and the splits merged into one file at the clean stop;
- now: --max-bag-duration 60 s (rosbag2's rule, in the writer), the open split written
  out and fsynced every 0.5 s (`flush()`, the --chunk-seconds timer), no merge.

Both run on the current writer, so they differ by the policy alone (the former writer
did not fsync a closed split before listing it; the current one does, in both columns).
The bag is written in /dev/shm where there is one: an fsync is free there, where on a
shared disk each one waited 0.1-0.3 s (measured: the former policy needed 0.9 s of wall
time per 0.5 s split on this machine's disk under load, so an hour could not be
simulated in less than two).  The fsyncs are counted instead: each costs the disk's
latency on a real one, from the recorder's single thread.
"""

import math
import os
import struct
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from vcable_ros.contract import CONFIG, CONTRACT, resolve

from .recorder import STREAMS, templates

RATE = 100                    # ticks/s: the graph's default rate_hz
PERIOD_NS = 1_000_000_000 // RATE
CHUNK_NS = 500_000_000        # the former --split-seconds and the --chunk-seconds default
SPLIT_NS = 60_000_000_000     # the --max-bag-duration default
START_NS = 1_700_000_000_000_000_000

POLICIES = {
    # name: (SplitBag max_duration_ns, every CHUNK_NS of fake time, merge at the stop)
    'before': (0, 'rotate', True),
    'now': (SPLIT_NS, 'flush', False),
}


def _record(path, seconds, policy):
    from vcable_ros.bag.writer import SplitBag

    max_duration_ns, periodic, merge = POLICIES[policy]
    messages, config = templates()
    bag = SplitBag(path, 'mcap', max_duration_ns=max_duration_ns)
    rows = [(resolve(name), messages[name]) for name in STREAMS]
    for name in (*STREAMS, CONFIG):
        bag.add_topic(resolve(name), CONTRACT[name], [])
    metadata = path / 'metadata.yaml'
    written = {'bytes': 0, 'splits': 0}

    def count_metadata():
        # A metadata.yaml is written at each split closed: add up what each weighs.
        if len(bag.files) != written['splits']:
            written['splits'] = len(bag.files)
            written['bytes'] += metadata.stat().st_size

    pack = struct.Struct('<iI').pack_into
    started = time.perf_counter()
    cpu = time.process_time()
    bag.write(resolve(CONFIG), START_NS, START_NS, config)
    next_periodic = START_NS + CHUNK_NS
    for tick in range(seconds * RATE):
        now = START_NS + tick * PERIOD_NS
        if now >= next_periodic:
            getattr(bag, periodic)()
            next_periodic += CHUNK_NS
        for k, (topic, data) in enumerate(rows):
            pack(data, 4, now // 1_000_000_000, now % 1_000_000_000)
            bag.write(topic, now + 1000 * k, now, bytes(data))
        count_metadata()
    splits_before_stop = len(bag.files) + 1            # the closed ones and the open one
    write_s, write_cpu_s = time.perf_counter() - started, time.process_time() - cpu
    started, cpu = time.perf_counter(), time.process_time()
    bag.close(merge=merge)
    stop_s, stop_cpu_s = time.perf_counter() - started, time.process_time() - cpu
    count_metadata()
    return {'messages': seconds * RATE * len(rows) + 1, 'write_s': write_s,
            'write_cpu_s': write_cpu_s, 'stop_s': stop_s, 'stop_cpu_s': stop_cpu_s,
            'splits_before_stop': splits_before_stop, 'splits_after': len(bag.files),
            'mb': sum(f.stat().st_size for f in path.iterdir() if f.is_file()) / 1e6,
            'metadata_mb': written['bytes'] / 1e6,
            'metadata_last_kb': metadata.stat().st_size / 1e3}


@contextmanager
def counting_fsyncs():
    """os.fsync counted while the block runs: {'count': n}."""
    fsync, counted = os.fsync, {'count': 0}

    def counting(descriptor):
        counted['count'] += 1
        fsync(descriptor)
    os.fsync = counting
    try:
        yield counted
    finally:
        os.fsync = fsync


def _run(seconds, policy):
    ram = '/dev/shm' if os.path.isdir('/dev/shm') else None
    with tempfile.TemporaryDirectory(prefix='vcable_hour_', dir=ram) as tmp, \
            counting_fsyncs() as fsyncs:
        result = _record(Path(tmp) / 'bag', seconds, policy)
    return {**result, 'fsyncs': fsyncs['count'], 'directory': ram or tempfile.gettempdir()}


# How each figure grows with the length of the run: what is paid per message or per split
# is linear; the metadata.yaml of every split, rewritten at each, is quadratic.
QUADRATIC = ('write_s', 'write_cpu_s', 'metadata_mb')


def extrapolate(runs, seconds):
    """Each figure of `runs` ({seconds: result}) at `seconds`: least squares in (t, t²)
    for the QUADRATIC ones, in t for the others (no constant: nothing recorded, nothing
    paid)."""
    import numpy as np

    t = np.array(sorted(runs), float)
    out = {}
    for key in runs[min(runs)]:
        if key in ('splits_after', 'directory'):
            continue
        y = np.array([runs[s][key] for s in sorted(runs)], float)
        basis = np.stack([t, t * t] if key in QUADRATIC else [t], axis=1)
        coefficients = np.linalg.lstsq(basis, y, rcond=None)[0]
        out[key] = float(coefficients @ ([seconds, seconds ** 2] if key in QUADRATIC
                                         else [seconds]))
    out['splits_after'] = runs[min(runs)]['splits_after']
    return out


def full_core_at(runs):
    """The second of recording from which writing it needs more than a whole core (CPU-s
    per second of recording, the derivative a + 2bt of the fit a·t + b·t², above 1), or
    inf: from then on the recorder cannot keep up."""
    import numpy as np

    t = np.array(sorted(runs), float)
    y = np.array([runs[s]['write_cpu_s'] for s in sorted(runs)], float)
    a, b = np.linalg.lstsq(np.stack([t, t * t], axis=1), y, rcond=None)[0]
    return float((1 - a) / (2 * b)) if b > 0 and a < 1 else (0.0 if a >= 1 else math.inf)


def bench_long(durations, hour, log):
    """Both policies over each of `durations` (s of recording); `now` over `hour` too, and
    `before` at `hour` extrapolated from its runs (an hour of it costs about an hour of
    CPU here: the quadratic metadata)."""
    out = {'rate': RATE, 'hour': hour, 'durations': list(durations),
           'runs': {policy: {} for policy in POLICIES}}
    for seconds in durations:
        for policy in POLICIES:
            r = out['runs'][policy][seconds] = _run(seconds, policy)
            log(f'long recording, {policy}, {seconds} s: {r["splits_before_stop"]} splits at '
                f'the stop, {r["mb"]:.1f} MB, {r["write_cpu_s"]:.1f} CPU-s to write, stop '
                f'{r["stop_s"]:.2f} s')
    out['now'] = out['runs']['now'].get(hour) or _run(hour, 'now')
    out['before'] = extrapolate(out['runs']['before'], hour)
    out['before_full_core_s'] = full_core_at(out['runs']['before'])
    out['directory'] = out['now']['directory']
    log(f'long recording, {hour} s: now {out["now"]["stop_s"]:.2f} s to stop, before '
        f'{out["before"]["stop_s"]:.1f} s (extrapolated)')
    return out
