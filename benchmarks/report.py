"""docs/benchmarks.md and the closing `bench:` line."""

import math
import os
import platform
import re
import subprocess
from importlib import metadata

NOTES = """\
- **Batch IK, what was changed.** `CableModel.batch` used to evaluate the formulas on
  whole N-long arrays: about 30 N-long temporaries alive at once (~265 B/sample of
  peak against 48 B/sample of output) and three `np.stack` copies at the end.  It now
  runs the same `_evaluate` that `sample()` uses, pass by pass over `BATCH_CHUNK` =
  4096 samples written straight into preallocated outputs: 6.0-6.6 -> 8.5-9.6 M
  samples/s at N = 10^5 when the change was made, and the peak memory is the outputs
  plus a constant (section 1's B/sample column).  Sharing the passes among both cores
  with threads was tried and removed: side by side it never beat one thread (9.1 vs
  8.8 M samples/s at 10^5, 9.8 vs 9.1 at 10^6), because numpy holds the GIL between
  its ~120 short ufunc calls per pass.  Evaluating both cables in one broadcast
  (2, n) pass was tried too: fewer calls, but slower (8.2 vs 8.9 M samples/s) and a
  slower tick.
- **Batch IK, why 10 M/s and 100x are not both reached with numpy.**  One pass of 4096
  samples makes 119 ufunc calls (counted); a call on 4096 doubles costs ~2.5 us here
  (a multiply), `np.sin` and `np.cos` ~24 us each, so the floor of this formulation
  is ~12-14 M samples/s; section 1 measures 60-65 % of it on random phases (~9 M/s
  on a monotone phase ramp, where the range reduction of sin/cos is cheaper).  The
  loop baseline is `sample()` at ~2.3-2.7 us per sample (0.37-0.45 M samples/s), so
  100x needs ~40 M samples/s: only a compiled kernel (numba, a C extension, or numexpr fusing
  the expression into one pass per chunk) would reach it, which is against the
  package's numpy-only design; the ratio also falls whenever `sample()` gets faster,
  which is the better trade for the node.
- **Load.** Compare each figure with the same run's baseline (loop, relay, read
  floor) rather than across runs: the load average before and after is in the
  header.
- **Tick.** `sample()` plus the two limit checks; its floor is the Python call and
  tuple overhead, not the arithmetic (sample alone ~2.2 us, the two `within` calls
  ~0.4 us).  An unrolled scalar `sample()` would give about 2x, at the cost of a
  second copy of the formulas.
- **DDS pipeline, the hot path in bytes (issue 11).** Every node on the hot path
  publishes CDR bytes packed into a fixed layout (`vcable_ros/cdr_layout.py`: one
  `struct.pack`, ~0.5 us, where building a one-point JointTrajectory costs ~25 us and
  rclpy's typed `publish` converts and serialises it) and takes its input raw, read by
  the same layout, with full deserialisation for any other shape.  That alone left
  `ik_node` within noise of the relay (CPU/phase ratio 0.9-1.15 over three full runs):
  both paid one wait of rclpy's SingleThreadedExecutor per message, which rebuilds its
  wait set from every entity (the node's ~20 QoS event waitables included) and waits on
  it, ~90 us for the rmw wait alone whatever the entities (measured in one process:
  one subscription or two timers alike) and 200-290 us a wake with ik_node's.  The
  nodes now spin rclpy's EventsExecutor (`nodes/common.make_executor`, rclpy >= 7.1.4):
  callbacks from the middleware's events, every announced message taken in one go, no
  wait set.  `relay_events` is the relay on that executor, so ik/relay_events is what
  the IK itself adds (about nothing: its three packed writes are cheaper than the
  relay's typed ones, which pays for the model and the stream logic, ~45 us a phase in
  one process).  Tried and not kept: a wait loop of our own (one rcl wait set of every
  subscription, timer and service; callbacks run in place, services handed to the
  executor): 0.97 of the relay on the same loop, as the rmw wait itself is the cost;
  and earlier `spin_once(timeout_sec=...)` (an rclpy
  Timer per wait) and dropping the default QoS event handlers (no measurable gain).
  The harness itself received through a SingleThreadedExecutor (~150-200 us a message,
  the receipt time taken in the callback): at 4 kHz it took most of a core, and it was
  what lost messages first (ik lossless to 3500-4000 Hz through it, to 5000 Hz and more
  with a thread taking the queue dry every 2 ms, the relay 2500 -> 3000 Hz); the receipt
  time is now the middleware's (rmw message info), so latency no longer includes the
  harness's own executor.
  Known limits of the EventsExecutor in rclpy 7.1.5 (measured): `spin_once()` without a
  timeout does not return on a timer callback (spin_until always passes one), a
  subscription callback taking the message info raises SystemError (the recorder keeps
  the default executor), and guard conditions are refused.
- **The phase-plane tables (section 12, issue 24), what was changed.**  Measured here
  before the change: `PhasePlane` + `stop_curve` both ways 36-42 ms quiet (42-56 ms beside
  other work), the jerk stop curve 140-200 ms a direction.  Where it went: the backward
  pass (a Python loop over 2048 stages, swept twice round the cycle, with 4-8 bounds a
  stage kept by a pruning against the whole cycle's largest x̄), the projection and the
  pruning (pairwise work on stages × rows arrays: numpy's inner loop over 8-11 rows, so
  its per-loop overhead, not the arithmetic), and the jerk stop curve's 144 calls of
  `JerkStop.arc` (24 bisection steps x 6 window widenings, each 5 brake fractions x 6
  fixed-point steps of ~25 ufuncs on 2048 phases).  Now: the pairwise work on rows x
  stages; the bounds pruned against the next stage's own x̄ (a set the pass carries
  lies within it); the second sweep ends at the first stage whose set is the first
  sweep's; min and max as comparisons; the brake fractions in one array, the fixed-point
  steps ended once every peak is confirmed or infinite, and a window recomputed only
  where it widened.  Every table equals the former code's bit for bit (both presets x
  orientations, taut or not, both directions, open ends or not, two sets of limits:
  888 arrays compared).  The backward pass stays a Python loop: its recursion is
  sequential, and composing each stage's min/max of affine maps in closed form would
  round differently.
- **ik_node beyond the relay, where it goes (issue 24, item 8).**  Measured in one
  process: the phase callback ~30 us (the stream ~20 us ROS-free, its message adaptation
  ~10: unpack ~1, the node clock ~2, three packed writes ~2 each, the rest counters and
  the state shown), the rest of a phase's CPU the middleware's (receive, three writes),
  the same for the relay.  The tick (one per stream period) costs an idle ik_node ~30 ms
  of CPU a second at rate_hz 100 against ~7 at 10 Hz, ~230 us a tick of which its
  callback is ~5: rclpy's EventsExecutor serving a timer (an empty one costs 30-130 us a
  tick, the more in a process with more entities).  At 250 Hz phases that is ~90 us a
  phase, most of the gap to relay_events.  Tried and not kept: the tick timer on the
  system clock (cheaper for a plain node in one process, no difference in ik_node's
  process, side by side) and a precomputed signature on guarded callbacks (the executor
  inspects a timer callback's signature at each call: 16 -> 2 us, lost in the noise).
- **Bag validation** streams the bag in windows of at most 65 536 messages (receive
  order) with the checks' state carried between windows, so its peak memory does not
  grow with the bag; each validation runs in its own subprocess and reports its own
  peak resident set (VmHWM: `ru_maxrss` would include the parent's peak, inherited
  through the spawn).
- **Recorder (section 7), what was changed and why.**  Measured here under the
  recorder test's load (1 kHz on the seven streaming topics, 10 s) before the change:
  an executor round per message (~36 us with eight subscriptions, against ~2 us for a
  raw `take_message`), the receive time taken in the callback, and a rotation every
  0.5 s costing 60-125 ms (ruamel YAML: ten dumps of ~23 ms per split, the RIHS01
  hashes recomputed): the recorder used 10.3 CPU-s per 10 s run, lost messages from
  2 000 ticks/s (14 k msg/s) on, and its recorded receive times froze at each rotation
  (20 gaps over 30 ms, max 100 ms, while the publisher's never exceeded 16 ms).  Pinned
  to one core with three busy loops (a quarter of a core, the slower machine of issue
  #11) it kept 50 416 of 70 001 messages, and a SIGKILL lost 1.98 s.  Now: receive and
  send times from the rmw message info (rosbag2's choice); a drain every 5 ms that
  takes every queue dry, in receive-time order (unpaced, one round per wake-up, it used
  8.8 CPU-s; paced at 2 ms 2.7, at 5 ms 2.2); MCAP splits through the official `mcap`
  writer (CRCs, ~2 ms to open and close a split) and metadata through libyaml.  Same
  quarter-core run: 70 001 of 70 001 kept, SIGKILL loses 0.49-0.54 s; on the whole
  machine, lossless to 4 000 ticks/s (28 k msg/s; 1 lost of 419 993 at 6 000).  A writer thread
  was tried and dropped: under the GIL it saved no CPU (2.33 vs 2.55 CPU-s), and with
  the receive times from the middleware a rotation no longer shows in the bag.
"""


def machine():
    cpu, mhz = 'unknown', 'unknown'
    try:
        with open('/proc/cpuinfo', encoding='ascii', errors='replace') as info:
            fields = dict(line.split(':', 1) for line in info if ':' in line)
        fields = {k.strip(): v.strip() for k, v in fields.items()}   # the last core's
        cpu, mhz = fields.get('model name', cpu), fields.get('cpu MHz', mhz)
    except OSError:
        pass
    versions = {}
    for name in ('numpy', 'rclpy', 'rosbags', 'ros-fastrtps', 'ros-rmw-fastrtps-cpp'):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                                text=True, timeout=5, cwd=os.path.dirname(__file__)).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ''
    mem_kib = 0
    try:
        with open('/proc/meminfo', encoding='ascii') as info:
            mem_kib = int(next(line.split()[1] for line in info if line.startswith('MemTotal')))
    except (OSError, StopIteration):
        pass
    return {'cpu': cpu, 'mhz': mhz, 'cores': len(os.sched_getaffinity(0)),
            'mem_gib': mem_kib / 2**20,
            'python': platform.python_version(), 'kernel': platform.release(),
            'versions': versions, 'commit': commit,
            'rmw': os.environ.get('RMW_IMPLEMENTATION', 'default (rmw_fastrtps_cpp)'),
            'openblas_coretype': os.environ.get('OPENBLAS_CORETYPE', '(unset)')}


def _reference_row(results):
    rows = results['batch']['rows']
    at = [r for r in rows if r['n'] <= 10**5]
    return (at or rows)[-1]


def figures(results):
    """The numbers of the bench line, and a few more for the verdicts, of the sections in
    `results` (a run of some sections has the figures of those)."""
    f = {}
    if 'batch' in results:
        batch = _reference_row(results)
        f.update(batch_msps=batch['rate'].median / 1e6, batch_n=batch['n'],
                 loop_ratio=batch['rate'].median / results['batch']['loop_rate'].median)
    if 'tick' in results:
        f['tick_us'] = results['tick']['tick_us'].median
    if 'pipeline' in results:
        f.update(_pipeline_figures(results['pipeline']))
    if 'engine' in results:
        f['mobility_ms'] = max(v['engine_ms'].median for v in results['engine'].values())
    if 'bag' in results:
        bags = results['bag']['bags']
        longest = list(bags.values())[-1] if bags else {}
        rate = longest.get('validate_rate')
        rss = [b['validate_maxrss'].median for b in bags.values()
               if b.get('validate_maxrss') is not None and len(b['validate_maxrss'])]
        f.update(validate_kmsgs=rate.median / 1e3 if rate is not None and len(rate) else
                 math.nan, rss_growth=(rss[-1] / rss[0]) if len(rss) >= 2 else math.nan)
    if 'recorder' in results:
        f.update(recorder_lost_1khz=next((r.get('lost', -1) for r in results['recorder']['ladder']
                                          if r.get('rate') == 1000), -1),
                 recorder_kill_s=results['recorder']['kill_lost_s'].max)
    if 'long_recording' in results:
        long = results['long_recording']
        f.update(long_minutes=long['hour'] / 60,
                 long_files=tuple(long[p]['splits_before_stop'] for p in ('before', 'now')),
                 long_stop_s=tuple(long[p]['stop_s'] for p in ('before', 'now')))
    if 'tables' in results:
        rows = results['tables']['rows']
        f.update(stream_tables_ms=max(r['stream_ms'].median for r in rows.values()),
                 tables_ms=max(r['tables_ms'].median for r in rows.values()),
                 jerk_tables_ms=max(r['jerk_ms'].median for r in rows.values()))
    return f


def _pipeline_figures(pipe):
    lat = pipe['latency'].get(1000, {})
    lat250 = pipe['latency'].get(250, {})
    ladder = pipe['ladder']

    def ratio(per, key):
        return per['ik'][key].median / per['relay'][key].median if per else math.nan

    def cpu(per, kind):
        """A node's CPU per phase over all runs at one rate (µs)."""
        return per[kind]['cpu_per_phase_all_us'] if kind in per else math.nan

    def max_rate(kind):
        ok = [s['rate_hz'] for s in ladder[kind] if s['zero_loss']]
        return max(ok) if ok else 0

    first = [s for s in ladder['ik'] if s['rate_hz'] == 1000]
    return {
        'relay_ratio_p50': ratio(lat, 'p50'),
        'relay_ratio_p50_250': ratio(lat250, 'p50'),
        'cpu_ratio': cpu(lat, 'ik') / cpu(lat, 'relay'),
        'cpu_us': cpu(lat, 'ik'),
        'relay_cpu_us': cpu(lat, 'relay'),
        'relay_events_cpu_us': cpu(lat, 'relay_events'),
        'cpu_ratio_250': cpu(lat250, 'ik') / cpu(lat250, 'relay'),
        'cpu_us_250': cpu(lat250, 'ik'),
        'relay_cpu_us_250': cpu(lat250, 'relay'),
        'relay_holds_1khz': bool(lat) and lat['relay']['lost'].max == 0,
        'graph_cpu_1khz': pipe['graph'][1000]['total_cpu'] if 1000 in pipe['graph'] else
        math.nan,
        'p99_us': lat['ik']['p99'].median if lat else math.nan,
        'relay_p99_us': lat['relay']['p99'].median if lat else math.nan,
        'loss_1khz': first[0]['lost'] if first else -1,
        'max_rate_hz': max_rate('ik'),
        'relay_max_rate_hz': max_rate('relay'),
        'rtt_ms': pipe['mobility_rtt_ms'].median,
    }


# The bench line's fields in order, with their formats.
LINE_FIELDS = (('batch_msps', '.2f'), ('loop_ratio', '.1f'), ('tick_us', '.2f'),
               ('relay_ratio_p50', '.2f'), ('relay_ratio_p50_250', '.2f'), ('cpu_ratio', '.2f'),
               ('p99_us', '.0f'), ('loss_1khz', ''), ('max_rate_hz', '.0f'),
               ('relay_max_rate_hz', '.0f'), ('graph_cpu_1khz', '.2f'), ('mobility_ms', '.2f'),
               ('validate_kmsgs', '.1f'))


def bench_line(results, previous=''):
    """`bench: key=value ...`; a field of a section not in `results` keeps its value in the
    `previous` line (nan without one)."""
    f = figures(results)
    kept = dict(field.split('=', 1) for field in previous.split()[1:])
    return 'bench: ' + ' '.join(
        f'{key}={format(f[key], spec) if key in f else kept.get(key, "nan")}'
        for key, spec in LINE_FIELDS)


# The sections a run has, in the order of the summary's rows: what --only names.
SECTIONS = ('batch', 'tick', 'tables', 'pipeline', 'engine', 'bag', 'recorder',
            'long_recording', 'stream', 'parked')
# The page's blocks in order, each named by its section (and a part after the dot).
BLOCKS = ('batch', 'tick', 'pipeline', 'engine', 'pipeline.rtt', 'bag', 'pipeline.graph',
          'pipeline.memory', 'recorder', 'stream', 'long_recording', 'parked', 'tables')
TAG = re.compile(r'<!-- (bench: )?([\w.]+) -->')
ONLY_LINE = '- Re-run alone since: '


def summary_rows(results, f):
    """(section, figure, measured, target, met or None) of the sections in `results`."""
    p = results['plan']
    rows = []
    if 'batch' in results:
        rows.append(('batch', f'batch IK at N = {f["batch_n"]:g}',
                     f'{f["batch_msps"]:.2f} M samples/s', '≥ 10 M/s', f['batch_msps'] >= 10))
    if 'tick' in results:
        rows.append(('tick', 'one tick (sample + limit check)', f'{f["tick_us"]:.2f} µs',
                     '≤ 3 µs', f['tick_us'] <= 3))
    if 'tables' in results:
        rows += [('tables', "the stream's tables on the default grid (CurveBounds: planning "
                  'limits, planning plane, stop tables), slowest preset and orientation',
                  f'{f["stream_tables_ms"]:.1f} ms', '≤ 50 ms', f['stream_tables_ms'] <= 50),
                 ('tables', '(reported) a bare PhasePlane + stop_curve both ways, slowest '
                  'preset and orientation', f'{f["tables_ms"]:.1f} ms', '—', None),
                 ('tables', '(reported) jerk stop curve both ways, slowest preset and '
                  'orientation', f'{f["jerk_tables_ms"]:.0f} ms', '—', None)]
    if 'pipeline' in results:
        rows += [
            ('pipeline', 'IK CPU per phase / relay\'s at 1 kHz', f'{f["cpu_ratio"]:.2f} '
             f'({f["cpu_us"]:.0f} vs {f["relay_cpu_us"]:.0f} µs)', '≤ 0.5',
             f['cpu_ratio'] <= 0.5),
            ('pipeline', 'IK CPU per phase / relay\'s at 250 Hz', f'{f["cpu_ratio_250"]:.2f} '
             f'({f["cpu_us_250"]:.0f} vs {f["relay_cpu_us_250"]:.0f} µs)', '≤ 0.6',
             f['cpu_ratio_250'] <= 0.6),
            ('pipeline', 'IK CPU per phase / the same relay\'s on the EventsExecutor',
             f'{f["cpu_us"] / f["relay_events_cpu_us"]:.2f} ({f["cpu_us"]:.0f} vs '
             f'{f["relay_events_cpu_us"]:.0f} µs)', '—', None),
            ('pipeline', 'IK p50 / relay p50 at 250 Hz', f'{f["relay_ratio_p50_250"]:.2f}',
             '≤ 1.0', f['relay_ratio_p50_250'] <= 1.0),
            ('pipeline', 'IK p50 / relay p50 at 1 kHz' + (
                '' if f['relay_holds_1khz'] else ' (the relay lost phases: no target)'),
             f'{f["relay_ratio_p50"]:.2f}', '≤ 1.0',
             f['relay_ratio_p50'] <= 1.0 or not f['relay_holds_1khz']),
            ('pipeline', 'IK p99 at 1 kHz', f'{f["p99_us"]:.0f} µs (relay '
             f'{f["relay_p99_us"]:.0f} µs)', '< 1000 µs', f['p99_us'] < 1000),
            ('pipeline', 'IK lost at 1 kHz over the ladder run', f'{f["loss_1khz"]}', '0',
             f['loss_1khz'] == 0),
            ('pipeline', 'IK highest zero-loss rate', f'{f["max_rate_hz"]:.0f} Hz'
             + (' (the ladder\'s top)' if f['max_rate_hz'] == p['ladder'][-1] else '') +
             f' (relay {f["relay_max_rate_hz"]:.0f} Hz)', '≥ 1.5 × the relay\'s',
             f['max_rate_hz'] >= 1.5 * f['relay_max_rate_hz']),
            ('pipeline', 'check_mobility round trip', f'{f["rtt_ms"]:.2f} ms', '< 20 ms',
             f['rtt_ms'] < 20)]
    if 'engine' in results:
        rows.append(('engine', 'mobility engine (slower of hybrid, 6-UPS)',
                     f'{f["mobility_ms"]:.2f} ms', '< 5 ms', f['mobility_ms'] < 5))
    if 'bag' in results:
        rows += [('bag', 'bag validation, 10-minute bag', f'{f["validate_kmsgs"]:.1f} k msg/s',
                  '≥ 50 k msg/s', f['validate_kmsgs'] >= 50),
                 ('bag', 'validator peak RSS, 10-min / 1-min bag', f'{f["rss_growth"]:.2f}',
                  'flat (≤ 1.25)', f['rss_growth'] <= 1.25)]
    if 'recorder' in results:
        rows += [('recorder', 'vcable_record lossless at 1 kHz on every contract topic',
                  f'{f["recorder_lost_1khz"]} lost', '0', f['recorder_lost_1khz'] == 0),
                 ('recorder', 'vcable_record SIGKILL loss at 1 kHz (worst run)',
                  f'{f["recorder_kill_s"]:.2f} s', '≤ 1 s', f['recorder_kill_s'] <= 1.0)]
    if 'long_recording' in results:
        rows.append(('long_recording', f'(reported) a {f["long_minutes"]:g}-minute 100 Hz '
                     'recording: split files, seconds to stop, before (extrapolated) → now',
                     f'{f["long_files"][0]:.0f} → {f["long_files"][1]} files, '
                     f'{f["long_stop_s"][0]:.1f} → {f["long_stop_s"][1]:.2f} s', '—', None))
    if 'stream' in results:
        s = results['stream']
        rows.append(('stream', f'stream fuzz ({s["phases"]:,} phases): violations, largest '
                     'distance from the curve', f'{s["violations"]}, '
                     f'{s["curve_residual"]:.2g} m', '0, ≤ 1e-9 m',
                     s['violations'] == 0 and s['curve_residual'] <= 1e-9))
    if 'parked' in results:
        runs = results['parked']
        rows.append(('parked', 'parked starts 2 rad from the start, complete and valid',
                     f'{sum(r["complete"] for r in runs)} of {len(runs)}', 'all',
                     all(r['complete'] for r in runs) if runs else None))
    return rows


def summary(results, f):
    """The summary table's lines, each row tagged with its section (merge reads the tags)."""
    return ['| figure | measured | target | verdict |', '|---|---|---|---|',
            *(f'| {name} <!-- {section} --> | {value} | {target} | {_met(ok)} |'
              for section, name, value, target, ok in summary_rows(results, f))]


def block_lines(block, results):
    """The lines of one block of the page (BLOCKS), its tag first."""
    render = {'batch': _section_batch, 'tick': _section_tick, 'pipeline': _section_pipeline,
              'engine': _section_mobility, 'pipeline.rtt': _section_mobility_rtt,
              'bag': _section_bag, 'pipeline.graph': _section_graph,
              'pipeline.memory': _section_memory, 'recorder': _section_recorder,
              'stream': lambda r: section_stream(r['stream']),
              'long_recording': _section_long_recording,
              'parked': lambda r: section_parked(r['parked']), 'tables': _section_tables}
    return [f'<!-- bench: {block} -->', *render[block](results)]


def check_mergeable(page):
    """ValueError unless `page` is one markdown() or merge() wrote (its summary and tags)."""
    lines = page.splitlines()
    if '## Summary: targets' not in lines or not any(TAG.fullmatch(x) for x in lines):
        raise ValueError('it has no summary and tagged sections to merge into')


def merge(page, results, command):
    """The page of a run of some sections (`results`): `page`, as markdown() or merge() wrote
    it, with those sections' summary rows, blocks and bench-line fields replaced, and a line
    in its head saying what was re-run by `command` (the lines of earlier runs whose sections
    have all been re-run since are dropped).  ValueError when `page` has no tags to merge by."""
    check_mergeable(page)
    lines = page.splitlines()
    run = [s for s in SECTIONS if s in results]
    top = lines.index('## Summary: targets')
    head, covered = [], set(run)
    for text in lines[:top]:
        if text.startswith('bench: '):
            text = bench_line(results, text)
        if text.startswith(ONLY_LINE):     # newest first: dropped once later runs cover it
            sections = set(text.split('`')[1].split()[-1].split(','))
            if sections <= covered:
                continue
            covered |= sections
        head.append(text)
    m = results['machine']
    at = next(i for i, text in enumerate(head) if text.startswith('- Whole run'))
    head.insert(at + 1, f'{ONLY_LINE}`{command}` on commit {m["commit"]}, load before '
                f'{_load(results["load_before"])}, after {_load(results["load_after"])}, '
                f'{results["elapsed_s"]:.0f} s.')
    rows, blocks, current = {}, {}, None
    end = lines.index('## Findings and changes') if '## Findings and changes' in lines \
        else len(lines)
    for text in lines[top + 1:end]:
        tag = TAG.search(text)
        if text.startswith('| ') and tag and not tag.group(1):
            rows.setdefault(tag.group(2), []).append(text)
        elif tag and tag.group(1) and TAG.fullmatch(text):
            current = tag.group(2)
            blocks[current] = [text]
        elif current is not None:
            blocks[current].append(text)
    fresh = summary(results, figures(results))
    table = fresh[:2]
    for section in SECTIONS:
        table += ([r for r in fresh[2:] if f'<!-- {section} -->' in r] if section in run
                  else rows.get(section, []))
    out = [*head, '## Summary: targets', '', *table, '']
    for block in BLOCKS:
        if block.split('.')[0] in run:
            out.extend(block_lines(block, results))
        else:
            out.extend(blocks.get(block, []))
    notes = results.get('notes')
    tail = ['## Findings and changes\n', notes] if notes else lines[end:]
    return '\n'.join(out + tail) + '\n'


def _met(ok):
    return '—' if ok is None else 'met' if ok else '**missed**'


def markdown(results, line):
    f = figures(results)
    m = results['machine']
    p = results['plan']
    out = []
    w = out.append
    w('# Benchmarks (issue 6)\n')
    w('Written by `make bench` (`python -m benchmarks`); do not edit by hand, re-run it. '
      'Benchmarks are not tests: nothing here is asserted in `make test`.\n')
    w('```\n' + line + '\n```\n')
    w('## Machine and versions\n')
    w(f'- CPU: {m["cpu"]} at {m["mhz"]} MHz (/proc/cpuinfo), {m["cores"]} cores usable, '
      f'{m["mem_gib"]:.1f} GiB; kernel {m["kernel"]}; Python {m["python"]}')
    w('- ' + ', '.join(f'{k} {v}' for k, v in m['versions'].items()) + f'; RMW {m["rmw"]}; '
      f'OPENBLAS_CORETYPE {m["openblas_coretype"]}; commit {m["commit"]}')
    w(f'- Load average (1/5/15 min) before: {_load(results["load_before"])}, after: '
      f'{_load(results["load_after"])}. Other work on the machine shares its 2 cores: a '
      'load above ~0.5 before the run means the DDS figures below were taken on a busy machine.')
    w(f'- Whole run: {results["elapsed_s"]:.0f} s.\n')
    w('## Method\n')
    w(f'Each figure is the median of {p["runs"]} runs with the min–max in brackets and the '
      'number of runs after ×, unless a row says otherwise. A run of a throughput figure '
      f'repeats the call for at least {p["min_time"]} s. Every DDS process runs with '
      '`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` and a private `ROS_DOMAIN_ID`.\n')

    w('## Summary: targets\n')
    out.extend(summary(results, f))
    w('')
    for block in BLOCKS:
        if block.split('.')[0] in results:
            out.extend(block_lines(block, results))
    notes = results.get('notes')
    if notes:
        w('## Findings and changes\n')
        w(notes)
    return '\n'.join(out) + '\n'


def section_stream(r):
    """The seeded stream fuzz (benchmarks/stream.py): what a stream of mixed phases made
    the IK node's SetpointStream send, all of it checked against the stream rules."""
    return ['## 9. Setpoint stream under a fuzz (issue 9)\n',
            f'`benchmarks.stream`: {r["phases"]:,} phases (seed {r["seed"]}) of a running '
            'trajectory mixed with random finite phases (10 %), stale stamps (5 %), stalls '
            '(2 %) and jumps (3 %), a tick after each, fed to SetpointStream (ROS-free, the '
            'IK node\'s stream logic, automatic rejoin); then 8 s of clean phases.\n',
            '| figure | value |', '|---|---|',
            f'| points sent | {r["points"]:,} |',
            f'| refusals | {", ".join(f"{k} {v:,}" for k, v in r["refusals"].items())} |',
            f'| stops (holds) | {r["holds"]:,} |',
            f'| stream-rule violations (pointwise and between points) | {r["violations"]} |',
            f'| worst step / (speed_max·Δt) | {r["worst_speed"]:.4f} |',
            f'| worst implied acceleration / accel_max | {r["worst_accel"]:.12f} |',
            f'| clean tail | {r["tail_points"]} points, ends {r["tail_state"]} |',
            f'| largest distance of a point from the curve (every point a pose: ≤ 1e-9 m) | '
            f'{r["curve_residual"]:.3g} m (l̇ off l′α̇: {r["speed_residual"]:.2g} m/s, l̈: '
            f'{r["accel_residual"]:.2g} m/s²) |',
            f'| fuzz time | {r["seconds"]:.1f} s ({r["phases"] / r["seconds"]:,.0f} phases/s) '
            '|', '',
            'The brittle sources of issue 18, each fed alone (ROS-free, the IK node\'s '
            'defaults): the phases whose point is the model at its due time, the time from '
            'the first phase to the last point off the model (the catch-up), and how much of '
            'what follows is on it.\n',
            '| source | phases | on the model | caught up after | on the model after | holds '
            '| refusals | violations | off the curve | ends |',
            '|---|---|---|---|---|---|---|---|---|---|',
            *(f'| {name} | {c["phases"]} | {c["served_on_model"]} | {c["catch_up_s"]:.2f} s | '
              f'{c["on_model_after_catch_up"]:.2%} | {c["holds"]} | '
              f'{", ".join(f"{k} {v}" for k, v in c["refusals"].items()) or "none"} | '
              f'{len(c["violations"])} | {c["curve_residual"]:.2g} m | {c["state"]} |'
              for name, c in r['scenarios'].items()), '']


def section_parked(runs):
    """Parked starts over the graph (benchmarks/parked.py)."""
    from .parked import PARKED_PHASE, PERIOD, RAMP

    complete = sum(r['complete'] for r in runs)
    done = [r for r in runs if 'setpoints' in r]
    out = ['## 11. Parked starts over the graph (issue 18)\n',
           f'`benchmarks.parked`: the graph of `bags/record_all` (each node its own process) '
           f'started {len(runs)} times with the winches parked at the pose of phase '
           f'{PARKED_PHASE:g} rad (2 rad from the start), one smooth cycle of {PERIOD:g} s '
           f'(ramp {RAMP:g} s); each run recorded and put through `vcable_validate`\'s '
           'checks (`on_curve`: every setpoint a pose).\n',
           '| figure | value |', '|---|---|',
           f'| runs complete and valid (motion complete, 0 violations) | {complete} of '
           f'{len(runs)} |' if runs else '| runs | none (`--quick`) |']
    if done:
        out += [f'| setpoints per run | {min(r["setpoints"] for r in done)}–'
                f'{max(r["setpoints"] for r in done)} |',
                f'| setpoints off the curve, all runs | '
                f'{sum(r["on_curve_off"] for r in done)} of '
                f'{sum(r["on_curve_checked"] for r in done)} |',
                f'| first point from the parked lengths, worst | '
                f'{max(r["first_at_parked"] for r in done):.2g} m |',
                f'| stops, refusals (all runs) | {sum(r["stops"] for r in done)}, '
                f'{sum(r["refused"] for r in done)} |',
                f'| seconds per run (start, approach, cycle, validation) | '
                f'{min(r["seconds"] for r in runs):.1f}–{max(r["seconds"] for r in runs):.1f} |']
    failed = [r['error'] for r in runs if 'error' in r]
    if failed:
        out.append(f'| failures | {"; ".join(failed[:3])} |')
    return out + ['']


def _load(load):
    return '/'.join(f'{v:.2f}' for v in load)


def _section_batch(results):
    b = results['batch']
    out = ['## 1. Batch IK\n',
           '`CableModel.batch(α, α̇, α̈)`: l, l̇, l̈ of both cables for N samples (uniform random '
           'phases, rates up to the cruise rate). Baseline: a plain Python loop calling '
           f'`CableModel.sample` once per sample on floats ({b["loop_n"]} samples per call), '
           'the same formulas on `math`. *Peak/sample* is tracemalloc\'s peak during one call '
           'divided by N; the outputs are 48 B/sample (3 arrays N×2 float64), so what is above '
           'that is temporaries. Linear in N means the bytes per sample stay put as N grows.\n',
           '| N | samples/s | peak B/sample | of which outputs |', '|---|---|---|---|']
    for r in b['rows']:
        out.append(f'| {r["n"]:.0e} | {r["rate"].fmt(".3g")} | {r["peak_per_sample"]:.1f} | '
                   f'{r["output_per_sample"]:.0f} |')
    out.append(f'| loop | {b["loop_rate"].fmt(".3g")} | | |')
    out.append(f'\nLargest difference batch vs loop over 1000 samples: {b["agree"]:.1e} '
               '(same numbers).\n')
    return out


def _section_tick(results):
    t = results['tick']
    return ['## 2. Per-sample tick\n',
            'What `ik_node` computes for one phase: `CableModel.sample(α, α̇, α̈)` for both '
            'cables, then `Limits.within` on each cable, timed over '
            f'{t["ticks"]} ticks in a Python loop and divided by the count (the loop\'s own '
            'cost included).\n',
            '| path | µs per tick |', '|---|---|',
            f'| sample + limit check (the tick) | {t["tick_us"].fmt(".3g")} |',
            f'| sample alone | {t["sample_us"].fmt(".3g")} |',
            f'| the empty loop (indexing the inputs) | {t["loop_us"].fmt(".3g")} |', '']


def _section_pipeline(results):
    pipe = results['pipeline']
    out = ['## 3. Node pipeline over DDS\n',
           'Two processes: this one publishes `ellipse_phase` (a thread on a fixed schedule, '
           'wall-clock stamp taken just before `publish()`) and receives `winch_1/setpoint` '
           '(a thread takes the queue dry every 2 ms; the receipt time is the middleware\'s, '
           'from the rmw message info, on the system clock); the node under test runs in its '
           'own process and echoes the stamp. Latency = receipt − stamp on one clock: one hop '
           'each way through DDS plus the node\'s executor. This process deals in CDR '
           'bytes at both ends (phases packed by `vcable_ros.cdr_layout`, setpoints taken '
           'raw, only their stamp read), so that it is not the bottleneck. The real `ik_node` and '
           '`benchmarks/relay.py` (`relay`, the naive relay: same message types and QoS, '
           '`rclpy.spin` on the default SingleThreadedExecutor; it deserialises each phase and '
           'builds and publishes the three setpoint messages without computing) run side by '
           'side in their own namespaces, runs alternating; `relay_events` is the same relay '
           'spun as this package spins its nodes (`spin_node`, the EventsExecutor), for what '
           'the IK itself costs. '
           '*CPU/phase*: the node process\'s utime + stime (all threads, /proc/<pid>/stat, '
           '10 ms ticks) over a run divided by the phases it served; the figure per run, and '
           'in the *all runs* column the sum over all runs divided by all their phases.\n',
           '| rate | node | p50 µs | p99 µs | max µs | lost | CPU/phase µs | all runs µs |',
           '|---|---|---|---|---|---|---|---|']
    for rate, per in pipe['latency'].items():
        for kind in per:
            r = per[kind]
            out.append(f'| {rate} Hz ({per[kind]["seconds"]} s runs) | {kind} | '
                       f'{r["p50"].fmt(".0f")} | {r["p99"].fmt(".0f")} | {r["max"].fmt(".0f")} | '
                       f'{r["lost"].fmt(".0f")} | {r["cpu_per_phase_us"].fmt(".0f")} | '
                       f'{r["cpu_per_phase_all_us"]:.0f} |')
    out += ['', f'Zero-loss ladder: one run of {results["plan"]["ladder_seconds"]} s per rate, '
            'rates rising until a node loses a message or the publisher cannot hold the rate '
            '(achieved < 97 % of it).\n',
            '| rate Hz | node | sent | lost | achieved Hz | p50 µs | p99 µs | CPU/phase µs | '
            'zero loss |', '|---|---|---|---|---|---|---|---|---|']
    for kind in pipe['ladder']:
        for s in pipe['ladder'][kind]:
            out.append(f'| {s["rate_hz"]} | {kind} | {s["sent"]} | {s["lost"]} | '
                       f'{s["achieved_hz"]:.0f} | {s["p50"]:.0f} | {s["p99"]:.0f} | '
                       f'{s["cpu_per_phase_us"]:.0f} | {"yes" if s["zero_loss"] else "no"} |')
    out.append('')
    return out


def _section_graph(results):
    graph = results['pipeline']['graph']
    names = list(next(iter(graph.values()))['cpu_share']) if graph else []
    out = ['## 6. The node graph\n',
           '`trajectory_node` at the rate → `ik_node` (stream period 1/rate) → `winch_sim_node` '
           '1 and 2 (states at the same rate), each in its own process as deployed (both '
           'winches: the IK node is ready only once it knows both lengths), measured once '
           'trajectory_node reports the motion running. CPU is each process\'s utime + stime '
           'over the window as a share of one core (the machine has '
           f'{results["machine"]["cores"]}). *Phases per CPU-second*: '
           'trajectory_node\'s `published` count on /diagnostics between two reports, over '
           'its CPU time read as each report arrived.\n',
           '| rate | window s | ' + ' | '.join(f'{n} CPU' for n in names) +
           ' | total CPU | trajectory_node phases/CPU-s | phases/s |',
           '|---|---|' + '---|' * len(names) + '---|---|---|']
    for rate, g in graph.items():
        out.append(f'| {rate} Hz | {g["seconds"]:.1f} | ' +
                   ' | '.join(f'{g["cpu_share"][n]:.1%}' for n in names) +
                   f' | {g["total_cpu"]:.1%} | {g["phases_per_cpu_s"]:.0f} | '
                   f'{g["published_hz"]:.0f} |')
    out.append('')
    return out


def _section_mobility(results):
    out = ['## 4. Mobility\n',
           '`analyse()` on a loaded mechanism (the engine), and loading it (`load_mechanism`: '
           'YAML file or the dict `paper_mechanisms.hybrid` builds); `check_mobility` round trip '
           'from a client in this process to `mobility_node` in its own process (build + load + '
           'analyse + JSON + DDS both ways), one call at a time.\n',
           '| mechanism | DoF | engine ms | load ms |', '|---|---|---|---|']
    for name, r in results['engine'].items():
        out.append(f'| {name} | {r["dof"]} ({r["motion"]}) | {r["engine_ms"].fmt(".3g")} | '
                   f'{r["load_ms"].fmt(".3g")} |')
    out.append('')
    return out


def _section_mobility_rtt(results):
    pipe = results['pipeline']
    return [f'check_mobility round trip: {pipe["mobility_rtt_ms"].fmt(".3g", "ms")} '
            f'(each value one call), success {pipe["mobility_success"]}.\n']


def _section_bag(results):
    bag = results['bag']
    out = ['## 5. Bag validation\n',
           'Bags of a 1 kHz run written for the benchmark in a temporary directory '
           '(`benchmarks/bagbench.py`: rosbags writer, MCAP with zstd chunks as `vcable_record` '
           'writes, the smooth profile and `CableModel.batch` setpoints, plus the latched '
           '`vcable_config`). Each validation runs in a fresh subprocess that reports its own '
           'peak resident set (VmHWM); msg/s counts every message in the bag. *Read floor*: '
           'rosbags '
           '`AnyReader` reading and deserialising every message and doing nothing else, the '
           'fastest any validator built on per-message deserialisation can be.\n']
    available, why = bag['validator']
    if not available:
        out.append(f'The validator (`vcable_ros.bag.validator`) is not there yet ({why}): '
                   'only the read floor is measured.\n')
    out += ['| bag | messages | MB | write s | validate msg/s | validate peak RSS MiB | '
            'read floor msg/s |', '|---|---|---|---|---|---|---|']
    for label, b in bag['bags'].items():
        rate = b.get('validate_rate')
        rss = b.get('validate_maxrss')
        read = b.get('read_rate')
        errors = [r['error'] for r in b.get('validate', []) if 'error' in r]
        validated = ('error: ' + errors[0]) if errors else 'n/a'
        out.append(f'| {label} | {b["messages"]} | {b["bytes"] / 1e6:.1f} | {b["write_s"]:.1f} | '
                   f'{rate.fmt(".3g") if rate is not None and len(rate) else validated} | '
                   f'{(rss.median / 1024):.0f} | ' if rss is not None and len(rss) else
                   f'| {label} | {b["messages"]} | {b["bytes"] / 1e6:.1f} | {b["write_s"]:.1f} | '
                   f'{validated} | n/a | ')
        out[-1] += (f'{read.fmt(".3g")} |' if read is not None and len(read) else '— |')
    out.append('')
    return out


def _section_memory(results):
    mem = results['pipeline']['memory_kib']
    out = ['## 7. Peak memory of each node process\n',
           'VmHWM (the peak resident set, what getrusage\'s maxrss reports at exit) of each node '
           'process read just before it is stopped: `ik_node` and the relay after the whole '
           'pipeline section, `mobility_node` after its round trips, and the graph\'s processes '
           'at its last rate (section 6). Exit codes after SIGINT: '
           + ', '.join(f'{k} {v}' for k, v in results['pipeline']['exit'].items()) + '.\n',
           '| process | peak RSS MiB |', '|---|---|']
    for name, kib in mem.items():
        out.append(f'| {name} | {kib / 1024:.1f} |' if kib else f'| {name} | n/a |')
    out.append('')
    return out


def _section_recorder(results):
    rec = results['recorder']
    floor = rec['floor']
    out = ['## 8. vcable_record: highest lossless rate and the rosbags write floor\n',
           'The recorder test\'s load (`benchmarks/recorder.py`): one message per tick on each '
           'of the seven streaming contract topics plus the latched `vcable_config`, published '
           'from this process as pre-serialised CDR with the stamp written in; `vcable_record` '
           'in its own process, stopped with SIGINT; a rate is lossless when the bag holds every '
           'message sent. The ladder stops at the first rate that loses. *Write floor*: the '
           'same messages written by `rosbags.rosbag2.Writer.write` into a zstd MCAP bag in '
           'this process, no DDS: no recorder that writes with rosbags can be faster.\n',
           f'- rosbags write floor: {floor.fmt(".0f", "msg/s")}',
           f'- highest lossless rate: **{rec["lossless_msg_s"]:.0f} msg/s** '
           f'({rec["lossless_msg_s"] / floor.median:.2f} of the floor)',
           f'- SIGKILL after {results["plan"]["kill_seconds"]} s at 1 kHz: '
           f'{rec["kill_lost_s"].fmt(".2f", "s")} of phases lost once the bag is recovered '
           '(`vcable_record --recover`; the open split written out every 0.5 s)\n',
           '| ticks/s asked | ticks/s sent | msg/s | sent | kept | lost | receive gaps p50 / p99 '
           '/ max ms | stamp gaps p50 / p99 / max ms |', '|---|---|---|---|---|---|---|---|']
    for r in rec['ladder'] + rec['kills']:
        if 'error' in r:
            out.append(f'| {r.get("rate", "?")} | error: {r["error"]} |||||||')
            continue
        gaps, stamps = r['receive_gaps_ms'], r['stamp_gaps_ms']
        kill = ' (SIGKILL)' if 'lost_s' in r else ''
        out.append(f'| {r["rate"]:.0f}{kill} | {r["achieved_hz"]:.0f} | '
                   f'{r["achieved_hz"] * r["streams"]:.0f} | {r["sent"]} | {r["kept"]} | '
                   f'{r["lost"]} | '
                   f'{gaps["p50"]:.2f} / {gaps["p99"]:.2f} / {gaps["max"]:.1f} | '
                   f'{stamps["p50"]:.2f} / {stamps["p99"]:.2f} / {stamps["max"]:.1f} |')
    out += ['', 'Receive gaps are those of the recorded receive times of `ellipse_phase` (the '
            'bag\'s timestamps, the middleware\'s `received_timestamp`), stamp gaps those of '
            'the same messages\' header stamps (the publisher\'s schedule): the first should '
            'follow the second, with no freeze at the 0.5 s chunk flushes.\n']
    return out


def _section_long_recording(results):
    long = results['long_recording']
    before, now = long['before'], long['now']
    minutes = long['hour'] / 60
    fitted = ', '.join(f'{d / 60:.3g}' for d in long['durations'])

    def row(label, key, spec):
        ratio = before[key] / now[key] if now[key] else math.inf
        return f'| {label} | {before[key]:{spec}} | {now[key]:{spec}} | {ratio:.3g} |'
    out = [f'## 10. A {minutes:g}-minute recording at {long["rate"]} Hz, offline: how the bag '
           'scales\n',
           f'`benchmarks/long_recording.py`: the recorder\'s load at {long["rate"]} ticks/s (the '
           'seven streaming contract topics and `vcable_config`, '
           f'{now["messages"]:,} messages in {minutes:g} minutes) fed to `SplitBag` in this '
           'process with fake receive times, as `vcable_record` drives it; no DDS, so a run '
           'takes what writing it costs. *before*: the former policy (a split closed every 0.5 s, '
           'a `metadata.yaml` listing every split rewritten and fsynced at each, the splits '
           'merged at the stop); *now*: `--max-bag-duration 60` (rosbag2\'s rule), the open '
           'split written out and fsynced every 0.5 s, no merge. Both on the current writer '
           '(which fsyncs a split before listing it, as the former did not), so they differ by '
           f'the policy alone; one run each, written in {long["directory"]} (in /dev/shm an '
           'fsync costs nothing: they are counted; each costs the disk\'s latency on a real '
           f'one). *now* is measured over the {minutes:g} minutes; *before* over {fitted} '
           'minutes and extrapolated (least squares in t and t² for the writing and the '
           f'metadata, in t for the rest): its hour would take {before["write_cpu_s"] / 60:.0f} '
           'CPU-minutes to simulate, the quadratic metadata. The bag is larger *now*: chunks '
           'of 0.5 s compress less than the 1 MB ones of a merged file.\n',
           f'| figure, {minutes:g} minutes | before (extrapolated) | now (measured) | '
           'before / now |', '|---|---|---|---|',
           row('split files when the stop begins', 'splits_before_stop', '.0f'),
           row('bag MB after the stop', 'mb', '.1f'),
           row('metadata.yaml written over the run, MB', 'metadata_mb', '.1f'),
           row('fsyncs over the run', 'fsyncs', '.0f'),
           row('CPU seconds writing the run (splits and flushes included)', 'write_cpu_s',
               '.1f'),
           row('seconds writing the run', 'write_s', '.1f'),
           row('seconds to stop (close the bag: what a Ctrl-C waits for)', 'stop_s', '.2f'),
           row('CPU seconds to stop', 'stop_cpu_s', '.2f'),
           '', f'From minute {long["before_full_core_s"] / 60:.0f} of a recording on, *before* '
           'needs more than a whole core of this machine to write what a second brings (the '
           'derivative of its fit): from there the recorder falls behind for good. *now* '
           f'takes {now["write_cpu_s"] / long["hour"] * 100:.1f} % of a core, the same at any '
           'minute.\n', 'The runs:\n',
           '| policy | minutes | splits at the stop | MB | metadata MB | fsyncs | CPU-s writing '
           '| s writing | s to stop |', '|---|---|---|---|---|---|---|---|---|']
    for policy, runs in long['runs'].items():
        for seconds, r in sorted(runs.items()):
            out.append(f'| {policy} | {seconds / 60:.3g} | {r["splits_before_stop"]} | '
                       f'{r["mb"]:.1f} | {r["metadata_mb"]:.2f} | {r["fsyncs"]} | '
                       f'{r["write_cpu_s"]:.1f} | {r["write_s"]:.1f} | {r["stop_s"]:.2f} |')
    return out + ['']


def _section_tables(results):
    t = results['tables']
    out = ['## 12. The phase-plane tables (issue 24)\n',
           '`benchmarks/tables.py`: what a stream builds per geometry, limits and period '
           '(`CurveBounds`: the planning limits, the planning plane and its stop tables, '
           f'nothing cached; the default grid, {t["grid"]} phases; jerk_max '
           f'{t["jerk_max"]:g} m/s³, period {t["period"]:g} s); a bare '
           '`PhasePlane(model, limits, jerk_max, period)` with `stop_curve` both ways, each run '
           'on a fresh plane; and the jerk stop curve both ways (cruising) on a plane whose '
           'second-order tables are built. Wall time in this process, the default limits.\n',
           '| preset | orientation | stream tables ms | plane + stop curves ms | '
           'jerk stop curve ms |', '|---|---|---|---|---|']
    for (preset, orientation), r in t['rows'].items():
        out.append(f'| {preset} | {orientation} | {r["stream_ms"].fmt(".3g")} | '
                   f'{r["tables_ms"].fmt(".3g")} | {r["jerk_ms"].fmt(".3g")} |')
    return out + ['']
