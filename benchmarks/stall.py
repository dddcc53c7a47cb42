"""Issue 18: late deliveries in the first seconds after matching, over fresh processes
(docs/transport.md).

    python -m benchmarks.stall [--runs N] [--rates 1000 100] [--configs default udp ...]
                               [--graph | --late-join | --pause S] [--no-checker]

Each run starts, each in its own process and all in a private domain on loopback:
  relay    an ik_node stand-in: the package's executor (EventsExecutor) takes
           `ellipse_phase` raw and sends `winch_1/setpoint`, `winch_2/setpoint` and
           `cable_setpoints` with the phase's stamp; beside it, in the same participant,
           a second reader of `ellipse_phase` taken dry every TAKE_PERIOD with the rmw
           message info (the middleware's receive time);
  checker  (unless --no-checker) the extra Python process of the issue: an rclpy
           SingleThreadedExecutor spun in its own spin_once loop, as the tests' probe
           is, subscribed to `ellipse_phase` and `cable_setpoints`;
  pub      a trajectory_node stand-in, started once the readers exist: like
           trajectory_node it publishes as soon as its writer has matched every reader,
           a JointTrajectory like `ellipse_phase` at the rate, stamped with the wall
           clock just before publish(), for --seconds.

With --graph the relay and pub are the real ik_node (with a reader of its own beside it
in its participant), two winch_sim_node parked away from the start, and trajectory_node,
with an observer process reading `ellipse_phase` and `cable_setpoints`.  With --late-join
the pub sends from its start, so that every reader joins a running stream; with --pause
the checker is stopped (SIGSTOP) for a while, a reader starved of CPU.

A message is late when it reached a reader more than LATE s after its source time by the
middleware's receive time (`dds`: what the transport did), or, in the relay's and
ik_node's callbacks, after its stamp (what the node's `stamp_age` sees).  A message
received after the one that follows it was lost and resent (`repaired`): Fast DDS stamps
the receive time on arrival.  The configurations (CONFIGS) alternate within each run, so
that the load of the shared machine falls on all alike; the load average and the CPU
pressure are printed with every run.
"""

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

from vcable_ros.contract import NAMESPACE

# A delivery later than this after its stamp counts as late (s): ik_node's default
# max_phase_age.
LATE = 0.1
# How often the relay's middleware-time reader is taken dry (s).
TAKE_PERIOD = 0.001
# Late deliveries in two processes closer than this (s) count as one stall of both.
SIMULTANEOUS = 0.005
# When the checker is stopped in --pause runs, after the start of sending (s).
PAUSE_AT = 0.5
# A message received this much (ns) after the next one in sequence counts as repaired.
REPAIR_SLACK = 1_000_000
# The checker's spin_once timeout, the tests' RosSession.spin_until (s).
CHECKER_SPIN = 0.02
# How long a reader may take to start, and the publisher to match every reader (s).
START_TIMEOUT = 60.0
# After the last message, how long the publisher stays (a reliable writer repairs only
# while it lives) and the readers wait for what is still coming (s).
DRAIN = 1.0
# Above the test sessions' 1..100 (test/conftest.py) and make bench's 73, by pid, so that
# no other graph on the machine shares ours (ports allow domains up to 232).
DEFAULT_DOMAIN = 130 + os.getpid() % 100
# Where the simulated winches start in --graph runs (m): away from the start, so that
# ik_node approaches first (a parked start).
PARKED = 0.3

# Fast DDS profiles (Fast DDS 2.14 reads FASTRTPS_DEFAULT_PROFILES_FILE).
_PROFILES = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
             '{}\n</profiles>\n')
# User data to the participant's UDPv4 loopback locator only, discovery as before:
# readers announce no shared-memory locator, so no writer sends them data through it.
UDP_ONLY = _PROFILES.format(
    '  <participant profile_name="udp_user_data" is_default_profile="true"><rtps>\n'
    '    <defaultUnicastLocatorList><locator><udpv4><address>127.0.0.1</address></udpv4>'
    '</locator></defaultUnicastLocatorList>\n'
    '  </rtps></participant>')
# Every writer's periodic heartbeat at 50 ms instead of Fast DDS's 3 s.
FAST_HEARTBEAT = _PROFILES.format(
    '  <data_writer profile_name="fast_heartbeat" is_default_profile="true"><times>\n'
    '    <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>\n'
    '  </times></data_writer>')

# name: (environment, profiles XML or None)
CONFIGS = {
    'default': ({}, None),
    'async': ({'RMW_FASTRTPS_PUBLICATION_MODE': 'ASYNCHRONOUS'}, None),
    'udp': ({}, UDP_ONLY),
    'heartbeat': ({}, FAST_HEARTBEAT),
}


def _init():
    """rclpy, with SIGINT/SIGTERM as the stop request (vcable_ros.stop)."""
    from vcable_ros.nodes.common import init_with_stop_signals

    return init_with_stop_signals()


def _write(path, result):
    Path(path).write_text(json.dumps(result))


def _ready(path):
    Path(path + '.ready').touch()


def role_pub(args):
    import rclpy
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory

    from vcable_ros.contract import PHASE
    from vcable_ros.nodes.common import STREAM_QOS
    from vcable_ros.nodes.wire import PHASE_LAYOUT

    stop = _init()
    node = Node('stall_pub', namespace=NAMESPACE)
    pub = node.create_publisher(JointTrajectory, PHASE, STREAM_QOS)
    created = time.time_ns()
    deadline = time.monotonic() + START_TIMEOUT
    while pub.get_subscription_count() < args.readers and time.monotonic() < deadline:
        if stop.is_set():
            break
        time.sleep(0.001)
    matched = pub.get_subscription_count()
    matched_at = time.time_ns()
    _ready(args.out)
    n = int(round(args.rate * args.seconds)) if matched >= args.readers else 0
    period = 1.0 / args.rate
    slow = []      # (index, publish() duration in ns) of every publish() over LATE / 10
    start = time.perf_counter()
    cpu0 = time.process_time()
    for k in range(n):
        if stop.is_set():
            break
        delay = start + k * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        stamp = time.time_ns()
        pub.publish(PHASE_LAYOUT.pack(*divmod(stamp, 1_000_000_000), (k * period,), (0.0,),
                                      (0.0,)))
        took = time.time_ns() - stamp
        if took > LATE * 1e8:
            slow.append((k, took))
    cpu = time.process_time() - cpu0
    stop.wait(DRAIN)
    _write(args.out, {'created': created, 'matched': matched, 'matched_at': matched_at,
                      'sent': n, 'slow_publish': slow, 'cpu_s': cpu})
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class Taker:
    """Raw readers of `topics` in no executor, taken dry with their rmw message info, as the
    recorder takes them: (stamp, source time, receive time, time taken, publication
    sequence number) per message, in ns, and when each reader matched its first writer."""

    def __init__(self, node, topics):
        from trajectory_msgs.msg import JointTrajectory

        from vcable_ros.nodes.common import STREAM_QOS

        self._subs = {t: node.create_subscription(JointTrajectory, t, lambda data: None,
                                                  STREAM_QOS, raw=True) for t in topics}
        self.rows = {t: [] for t in topics}
        self.matched_at = dict.fromkeys(topics)
        self.writers = dict.fromkeys(topics, 0)     # the most matched at once

    def take(self):
        from vcable_ros.cdr_layout import stamp_of
        from vcable_ros.nodes.wire import take_queue

        for topic, sub in self._subs.items():
            writers = sub.get_publisher_count()
            if self.matched_at[topic] is None and writers > 0:
                self.matched_at[topic] = time.time_ns()
            self.writers[topic] = max(self.writers[topic], writers)
            for data, info in take_queue(sub):
                sec, nanosec = stamp_of(data)
                self.rows[topic].append((sec * 1_000_000_000 + nanosec,
                                         info['source_timestamp'], info['received_timestamp'],
                                         time.time_ns(), info['publication_sequence_number']))

    def run(self, stop):
        """Take every TAKE_PERIOD until `stop`."""
        while not stop.wait(TAKE_PERIOD):
            self.take()

    def in_thread(self, stop):
        import threading

        thread = threading.Thread(target=self.run, args=(stop,), daemon=True)
        thread.start()
        return thread

    def result(self):
        return {t: {'dds': rows, 'matched_at': self.matched_at[t], 'writers': self.writers[t]}
                for t, rows in self.rows.items()}


def _spin_beside(make_node, args, on_phase=None):
    """`make_node()` spun on the package's executor until SIGINT, with a Taker of
    `ellipse_phase` in the same participant (its own node, in no executor); returns the
    node, the Taker's result and the process's CPU time over the spin (s)."""
    import rclpy
    from rclpy.node import Node

    from vcable_ros.contract import PHASE
    from vcable_ros.nodes.common import make_executor, spin_until

    stop = _init()
    executor = make_executor()
    node = make_node()
    executor.add_node(node)
    observer = Node('stall_dds', namespace=NAMESPACE)
    taker = Taker(observer, [PHASE])
    thread = taker.in_thread(stop)
    _ready(args.out)
    cpu0 = time.process_time()
    spin_until(executor, stop)
    cpu = time.process_time() - cpu0
    thread.join(5.0)
    executor.shutdown()
    observer.destroy_node()
    node.destroy_node()
    rclpy.try_shutdown()
    return node, taker.result(), cpu


def role_relay(args):
    """ik_node's shape without its model: a raw phase subscription on the package's
    executor, three setpoint topics; the callback's clock at each phase."""
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory

    from vcable_ros.cdr_layout import stamp_of
    from vcable_ros.contract import CABLE_SETPOINTS, PHASE, WINCH_SETPOINTS
    from vcable_ros.nodes.common import STREAM_QOS
    from vcable_ros.nodes.wire import CABLE_SETPOINTS_LAYOUT, WINCH_SETPOINT_LAYOUTS, subscribe_raw

    callback = []      # (stamp, callback time) in ns

    def make_node():
        node = Node('stall_relay', namespace=NAMESPACE)
        winch = [node.create_publisher(JointTrajectory, t, STREAM_QOS) for t in WINCH_SETPOINTS]
        both = node.create_publisher(JointTrajectory, CABLE_SETPOINTS, STREAM_QOS)

        def on_phase(data):
            now = time.time_ns()
            sec, nanosec = stamp_of(data)
            callback.append((sec * 1_000_000_000 + nanosec, now))
            for layout, pub in zip(WINCH_SETPOINT_LAYOUTS, winch):
                pub.publish(layout.pack(sec, nanosec, (1.0,), (0.0,), (0.0,)))
            both.publish(CABLE_SETPOINTS_LAYOUT.pack(sec, nanosec, (1.0, 1.0), (0.0, 0.0),
                                                     (0.0, 0.0)))
        subscribe_raw(node, JointTrajectory, PHASE, on_phase)
        return node

    _, seen, cpu = _spin_beside(make_node, args)
    _write(args.out, {'topics': seen, 'callback': callback, 'cpu_s': cpu})
    return 0


def role_ik(args):
    """The real ik_node (its parameters from --ros-args), with a Taker beside it: its
    participant's receive times next to its own refusals."""
    from vcable_ros.nodes.ik import IkNode

    node, seen, cpu = _spin_beside(IkNode, args)
    _write(args.out, {'topics': seen, 'counts': node.counts,
                      'last_refusal': node.last_refusal, 'cpu_s': cpu})
    return 0


def role_checker(args):
    """The tests' probe: a SingleThreadedExecutor spun in a loop of its own (as
    test/support/ros.py RosSession.spin_until), callbacks taking the message info."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory

    from vcable_ros.contract import CABLE_SETPOINTS, PHASE
    from vcable_ros.nodes.common import STREAM_QOS, stamp_ns

    stop = _init()
    executor = SingleThreadedExecutor()
    node = Node('stall_checker', namespace=NAMESPACE)
    rows, subs, matched_at, writers = {}, {}, {}, {}
    for topic in (PHASE, CABLE_SETPOINTS):
        rows[topic], matched_at[topic], writers[topic] = [], None, 0

        def on_message(msg, info, seen=rows[topic]):
            seen.append((stamp_ns(msg.header.stamp), info['source_timestamp'],
                         info['received_timestamp'], time.time_ns(),
                         info['publication_sequence_number']))
        subs[topic] = node.create_subscription(JointTrajectory, topic, on_message, STREAM_QOS)
    executor.add_node(node)
    _ready(args.out)
    cpu0 = time.process_time()
    while not stop.is_set():
        executor.spin_once(timeout_sec=CHECKER_SPIN)
        for topic, sub in subs.items():
            count = sub.get_publisher_count()
            if matched_at[topic] is None and count > 0:
                matched_at[topic] = time.time_ns()
            writers[topic] = max(writers[topic], count)
    _write(args.out, {'topics': {t: {'dds': rows[t], 'matched_at': matched_at[t],
                                     'writers': writers[t]}
                                 for t in rows}, 'cpu_s': time.process_time() - cpu0})
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def role_observer(args):
    """A reader of `ellipse_phase` and `cable_setpoints` in a process of its own (a
    Taker); touches <out>.first at its first phase."""
    import rclpy
    from rclpy.node import Node

    from vcable_ros.contract import CABLE_SETPOINTS, PHASE

    stop = _init()
    node = Node('stall_observer', namespace=NAMESPACE)
    taker = Taker(node, [PHASE, CABLE_SETPOINTS])
    _ready(args.out)
    while not stop.wait(TAKE_PERIOD):
        taker.take()
        if taker.rows[PHASE] and not os.path.exists(args.out + '.first'):
            Path(args.out + '.first').touch()
    _write(args.out, {'topics': taker.result()})
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


ROLES = {'pub': role_pub, 'relay': role_relay, 'ik': role_ik, 'checker': role_checker,
         'observer': role_observer}


def lateness(seen, since, late_ns):
    """Of a reader's rows (Taker) and match time: how many messages reached it later than
    late_ns after their source time (the middleware's receive time) and after their stamp
    (the time the process took them), the worst of each (s), the worst wait between stamp
    and write() (s), when the first late one was received and when the reader matched,
    both after `since` (s), how many were received after their successor (repairs),
    sequence numbers out of order and missing."""
    if seen['writers'] > 1:
        raise RuntimeError(f'{seen["writers"]} writers on a topic of ours: another graph in '
                           f'the domain')
    rows, matched_at = seen['dds'], seen['matched_at']
    dds = [(r[2] - r[1], r) for r in rows]
    late = [r for d, r in dds if d > late_ns]
    taken = [r[3] - r[0] for r in rows]
    seqs = [r[4] for r in rows]
    return {'n': len(rows), 'late': len(late), 'late_taken': sum(t > late_ns for t in taken),
            'max': max((d for d, _ in dds), default=0) * 1e-9,
            'max_taken': max(taken, default=0) * 1e-9,
            'max_before_write': max((r[1] - r[0] for r in rows), default=0) * 1e-9,
            'first_late_at': (min(r[2] for r in late) - since) * 1e-9 if late else None,
            'matched_at': None if matched_at is None else (matched_at - since) * 1e-9,
            # Received after the next one in sequence order: lost, then repaired.
            'repaired': sum(a[2] > b[2] + REPAIR_SLACK for a, b in zip(rows, rows[1:])),
            'out_of_order': sum(b < a for a, b in zip(seqs, seqs[1:])),
            'missing': max(seqs) - min(seqs) + 1 - len(set(seqs)) if seqs else 0}


def callback_lateness(pairs, late_ns):
    ages = [now - stamp for stamp, now in pairs]
    return {'n': len(ages), 'late': sum(a > late_ns for a in ages),
            'max': max(ages, default=0) * 1e-9}


def _readers(results, since, late_ns):
    """{'<role> <topic>': lateness} of every Taker or checker reader in a run."""
    return {f'{role} {topic}': lateness(seen, since, late_ns)
            for role, result in results.items() for topic, seen in
            result.get('topics', {}).items()}


class Run:
    """The processes of one run, stopped and read back together."""

    def __init__(self, config, domain, workdir, profiles):
        from .pipeline import bench_env

        self.env = bench_env(domain)
        extra, xml = CONFIGS[config]
        self.env.update(extra)
        if xml is not None:
            self.env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profiles[config])
        self._base = f'{workdir}/{config}-{time.monotonic_ns()}'
        self.procs, self.out = {}, {}

    def role(self, role, *extra_args):
        from .pipeline import spawn

        self.out[role] = f'{self._base}.{role}.json'
        self.procs[role] = spawn([sys.executable, '-m', 'benchmarks.stall', '--role', role,
                                  '--out', self.out[role], *extra_args], self.env)

    def node(self, name, kind, *ros_args):
        from .pipeline import start_node

        self.procs[name] = start_node(kind, f'/{NAMESPACE}', self.env, ros_args)

    def wait_for(self, roles, suffix, timeout=START_TIMEOUT):
        """Until every role has touched its out file + suffix; raises naming the ones that
        died or did not."""
        from .pipeline import stderr_tail

        deadline = time.monotonic() + timeout
        while not all(os.path.exists(self.out[r] + suffix) for r in roles):
            dead = [name for name, p in self.procs.items() if p.poll() is not None]
            if dead or time.monotonic() > deadline:
                culprit = (dead or roles)[0]
                raise RuntimeError(f'{culprit} {"exited" if dead else "timed out"} waiting '
                                   f'for {suffix}: {stderr_tail(self.procs[culprit])}')
            time.sleep(0.05)

    def stop(self, names=None):
        """SIGINT to `names` first, then to the rest; what each role wrote."""
        from .pipeline import stop_node

        for name in [n for n in names or [] if n in self.procs] + list(self.procs):
            if not self.procs[name].log.closed:
                stop_node(self.procs[name])
        results = {}
        for role, path in self.out.items():
            if os.path.exists(path):
                results[role] = json.loads(Path(path).read_text())
            for extra in ('', '.ready', '.first'):
                if os.path.exists(path + extra):
                    os.unlink(path + extra)
        return results


def stand_in_run(config, rate, seconds, checker, domain, workdir, profiles, late_join=False,
                 pause=0.0):
    """One run of the stand-ins (relay, checker, pub) with fresh processes; with
    `late_join` the publisher sends from its start, so that every reader matches a running
    stream; with `pause` > 0 the checker is stopped (SIGSTOP) for that long from PAUSE_AT
    after the start of sending, a reader starved of CPU.  Times are counted from the
    publisher's start of sending."""
    from .pipeline import stderr_tail

    run = Run(config, domain, workdir, profiles)
    readers = ['relay', 'checker'] if checker else ['relay']
    try:
        for role in readers:
            run.role(role)
        run.wait_for(readers, '.ready')
        # The relay has two readers of ellipse_phase, the checker one.
        run.role('pub', '--rate', str(rate), '--seconds', str(seconds), '--readers',
                 '0' if late_join else str(1 + len(readers)))
        if pause > 0 and checker:
            run.wait_for(['pub'], '.ready')
            time.sleep(PAUSE_AT)
            run.procs['checker'].send_signal(signal.SIGSTOP)
            time.sleep(pause)
            run.procs['checker'].send_signal(signal.SIGCONT)
        try:
            run.procs['pub'].wait(START_TIMEOUT + seconds + DRAIN + 10.0)
        except Exception:
            raise RuntimeError(f'pub did not finish: {stderr_tail(run.procs["pub"])}') from None
    finally:
        results = run.stop()
    pub = results['pub']
    if pub['sent'] == 0:
        raise RuntimeError(f'pub matched {pub["matched"]} of its readers')
    late_ns = LATE * 1e9
    return {'pub': {k: pub[k] for k in ('sent', 'slow_publish', 'cpu_s')},
            'match_s': (pub['matched_at'] - pub['created']) * 1e-9,
            'callback': callback_lateness(results['relay']['callback'], late_ns),
            'relay_cpu_s': results['relay']['cpu_s'],
            'checker_cpu_s': results['checker']['cpu_s'] if checker else None,
            'readers': _readers(results, pub['matched_at'], late_ns)}


def graph_run(config, rate, seconds, checker, domain, workdir, profiles):
    """One run of the real graph with fresh processes: ik_node (in a process with a Taker
    beside it), two winch_sim_node parked at PARKED m, trajectory_node, the observer and
    the checker; `seconds` counted from the first phase the observer takes, and times from
    the first phase any of our readers received."""
    run = Run(config, domain, workdir, profiles)
    readers = ['ik', 'observer', 'checker'] if checker else ['ik', 'observer']
    rate_arg = ('-p', f'rate_hz:={float(rate)}')
    try:
        for role in readers:
            run.role(role, *(('--ros-args', *rate_arg) if role == 'ik' else ()))
        for i in (1, 2):
            run.node(f'winch_sim {i}', 'winch_sim', '-p', f'winch:={i}', '-p',
                     f'initial_length:={PARKED}', *rate_arg)
        run.wait_for(readers, '.ready')
        # Every reader of ellipse_phase matched before the motion (ours and ik_node's).
        run.node('trajectory_node', 'trajectory', *rate_arg, '-p', 'cycles:=0', '-p',
                 f'wait_for_subscribers:={len(readers) + 1}')
        run.wait_for(['observer'], '.first')
        time.sleep(seconds)
    finally:
        results = run.stop(['trajectory_node'])
    from vcable_ros.contract import PHASE

    phases = [r for result in results.values() for r in result['topics'].get(PHASE, {}).get(
        'dds', [])]
    since = min(r[2] for r in phases)
    ik = results['ik']
    return {'ik_node': {**{k: ik['counts'][k] for k in ('phases', 'stamp_age', 'holds')},
                        'last_refusal': ik['last_refusal']},
            'readers': _readers(results, since, LATE * 1e9)}


def late_line(summary):
    """The run's late counts per reader, one line."""
    parts = []
    if 'ik_node' in summary:
        ik = summary['ik_node']
        parts.append(f'ik_node stamp_age {ik["stamp_age"]} of {ik["phases"]}'
                     + (f' ({ik["last_refusal"]})' if ik['stamp_age'] else ''))
    if 'callback' in summary:
        parts.append(f'relay callback late {summary["callback"]["late"]} '
                     f'(max {summary["callback"]["max"]:.3f} s)')
    for key, v in summary['readers'].items():
        parts.append(f'{key} {v["late"]}/{v["n"]} (max {v["max"]:.3f} s'
                     + (f', first at {v["first_late_at"]:.2f} s' if v['late'] else '')
                     + (f', matched {v["matched_at"]:+.3f} s' if v['matched_at'] is not None
                        else '')
                     + (f', {v["repaired"]} repaired' if v['repaired'] else '')
                     + (f', {v["missing"]} missing' if v['missing'] else '') + ')')
    slow = summary.get('pub', {}).get('slow_publish')
    if slow:
        parts.append(f'slow publish() {len(slow)} (max {max(t for _, t in slow) * 1e-9:.3f} s)')
    return '; '.join(parts)


def _late_run(summary):
    return (summary.get('ik_node', {}).get('stamp_age', 0) > 0
            or summary.get('callback', {}).get('late', 0) > 0
            or any(v['late'] for v in summary['readers'].values()))


def _together(summary):
    """Some message was late in two processes at once (first late ones within SIMULTANEOUS
    s): the writer, or the machine, stalled, not one reader."""
    firsts = sorted((v['first_late_at'], key.split()[0]) for key, v in summary['readers'].items()
                    if v['late'])
    return any(b[0] - a[0] < SIMULTANEOUS and a[1] != b[1] for a, b in zip(firsts, firsts[1:]))


def _per_message(cpu_seconds, counts):
    """µs of CPU per message over runs, formatted; n/a without messages."""
    return f'{sum(cpu_seconds) / sum(counts) * 1e6:.0f}' if sum(counts) else 'n/a'


def table(results, configs, rates):
    """Markdown: per configuration and rate, over its runs: runs with anything late, late
    messages by the middleware's receive time (all readers), runs where two processes were
    late at once, repaired and missing messages, the worst delivery, what the node saw late
    (ik_node's stamp_age, or the relay's callback), CPU per message (stand-ins), CPU wait."""
    graph = any('ik_node' in r for r in results)
    head = ['config', 'rate (Hz)', 'runs late / runs', 'late msgs (dds)',
            'runs late in 2 processes at once', 'repaired', 'missing', 'worst dds (s)',
            'ik_node stamp_age' if graph else 'relay callback late',
            *([] if graph else ['pub CPU/msg (µs)', 'relay CPU/msg (µs)',
                                'checker CPU/msg (µs)']),
            'CPU wait (PSI some)']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for rate in rates:
        for config in configs:
            rs = [r for r in results if r['config'] == config and r['rate'] == rate]
            if not rs:
                continue
            readers = [v for r in rs for v in r['readers'].values()]
            cells = [config, f'{rate:g}', f'{sum(map(_late_run, rs))} / {len(rs)}',
                     str(sum(v['late'] for v in readers)), str(sum(map(_together, rs))),
                     str(sum(v['repaired'] for v in readers)),
                     str(sum(v['missing'] for v in readers)),
                     f'{max(v["max"] for v in readers):.3f}',
                     str(sum(r['ik_node']['stamp_age'] if graph else r['callback']['late']
                             for r in rs))]
            if not graph:
                checked = [r for r in rs if r.get('checker_cpu_s') is not None]
                cells += [_per_message([r['pub']['cpu_s'] for r in rs],
                                       [r['pub']['sent'] for r in rs]),
                          _per_message([r['relay_cpu_s'] for r in rs],
                                       [r['callback']['n'] for r in rs]),
                          _per_message([r['checker_cpu_s'] for r in checked],
                                       [v['n'] for r in checked
                                        for k, v in r['readers'].items()
                                        if k.startswith('checker')])]
            waits = [r['cpu_wait'] for r in rs if r['cpu_wait'] is not None]
            cells.append(f'{min(waits):.0%}–{max(waits):.0%}' if waits else 'n/a')
            lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def cpu_pressure():
    """(time some task waited for a CPU, from /proc/pressure/cpu, in s; steal time in s)
    since boot; None for what this kernel does not report."""
    some = steal = None
    try:
        some = int(Path('/proc/pressure/cpu').read_text().split()[4].split('=')[1]) * 1e-6
    except (OSError, IndexError, ValueError):
        pass
    try:
        steal = int(Path('/proc/stat').read_text().split()[8]) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        pass
    return some, steal


def _share(before, after, wall):
    return None if None in (before, after) else (after - before) / wall


def run(args):
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

    def one(*run_args):
        if args.graph:
            return graph_run(*run_args)
        return stand_in_run(*run_args, late_join=args.late_join, pause=args.pause)
    results = []
    with tempfile.TemporaryDirectory(prefix='stall-') as workdir:
        profiles = {}
        for name, (_, xml) in CONFIGS.items():
            if xml is not None:
                profiles[name] = Path(workdir) / f'{name}.xml'
                profiles[name].write_text(xml)
        for i in range(args.runs):
            for rate in args.rates:
                for config in (args.configs if i % 2 == 0 else args.configs[::-1]):
                    load = os.getloadavg()[0]
                    wall, (some0, steal0) = time.monotonic(), cpu_pressure()
                    try:
                        s = one(config, rate, args.seconds, not args.no_checker, args.domain,
                                workdir, profiles)
                    except RuntimeError as error:
                        # A process that did not start or match in time: reported, not
                        # counted, the next run goes on.
                        print(f'run {i} {rate:g} Hz {config}: failed: {error}', flush=True)
                        continue
                    wall, (some1, steal1) = time.monotonic() - wall, cpu_pressure()
                    s.update(config=config, rate=rate, run=i, load=load,
                             cpu_wait=_share(some0, some1, wall),
                             steal=_share(steal0, steal1, wall))
                    results.append(s)
                    print(f'run {i} {rate:g} Hz {config:9} load {load:.2f} cpu wait '
                          f'{s["cpu_wait"] or math.nan:.0%} steal {s["steal"] or math.nan:.0%}'
                          + (f' match {s["match_s"]:.2f} s' if 'match_s' in s else '')
                          + f': {late_line(s)}', flush=True)
                    if args.json:
                        Path(args.json).write_text(json.dumps(results, indent=1))
    print(table(results, args.configs, args.rates))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m benchmarks.stall', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', type=int, default=10,
                        help='runs per configuration and rate, fresh processes each (10)')
    parser.add_argument('--rates', type=float, nargs='+', default=[1000.0, 100.0],
                        help='publication rates (Hz; 1000 100)')
    parser.add_argument('--seconds', type=float, default=3.0,
                        help='how long the publisher sends after matching (s; 3)')
    parser.add_argument('--configs', nargs='+', default=['default', 'udp'],
                        choices=sorted(CONFIGS), help='transport configurations to alternate '
                        '(default udp)')
    parser.add_argument('--graph', action='store_true',
                        help='the real ik_node, winch_sim_node x2 (parked) and trajectory_node '
                             'with an observer, instead of the stand-ins')
    parser.add_argument('--late-join', action='store_true',
                        help='stand-ins: the publisher sends from its start, every reader '
                             'joins a running stream')
    parser.add_argument('--pause', type=float, default=0.0,
                        help=f'stand-ins: stop the checker (SIGSTOP) for this long (s), '
                             f'{PAUSE_AT} s into the stream: a reader starved of CPU')
    parser.add_argument('--no-checker', action='store_true',
                        help='without the extra spin-loop process')
    parser.add_argument('--domain', type=int, default=DEFAULT_DOMAIN,
                        help=f'private ROS_DOMAIN_ID ({DEFAULT_DOMAIN})')
    parser.add_argument('--json', help='also write every run\'s figures to this file')
    # One process of a run (internal: the harness starts them).
    parser.add_argument('--role', choices=sorted(ROLES), help=argparse.SUPPRESS)
    parser.add_argument('--out', help=argparse.SUPPRESS)
    parser.add_argument('--rate', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--readers', type=int, help=argparse.SUPPRESS)
    argv = sys.argv[1:] if argv is None else argv
    # An ik role's ROS arguments are rclpy's (from sys.argv), not ours.
    args = parser.parse_args(argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv)
    if args.role:
        return ROLES[args.role](args)
    if args.runs < 1 or args.seconds <= 0 or any(r <= 0 for r in args.rates):
        parser.error('--runs, --seconds and --rates must be positive')
    if not 0 <= args.domain <= 232:
        parser.error('--domain must be in 0..232')
    if args.pause < 0:
        parser.error('--pause must not be negative')
    if args.graph and (args.late_join or args.pause):
        parser.error('--late-join and --pause are for the stand-ins, not --graph')
    return run(args)


if __name__ == '__main__':
    sys.exit(main())
