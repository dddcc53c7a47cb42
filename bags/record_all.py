"""Re-record the bags of bags/ from the real running graph: `make bags`, or
`python -m bags.record_all [NAME ...]` from the repository root.

For each bag: vcable_record starts first, then ik_node, markers_node and the two
winch_sim_node, each its own process with the bag's params file.  A probe node waits
until the graph shows every recorder subscription and the node connections, then
trajectory_node starts (it waits for its two ellipse_phase subscribers, ik_node
and the recorder, so the bag holds every phase).  After the motion (or, for
watchdog_fault, after trajectory_node is killed mid-cycle and the stop is out)
the recorder stops with SIGINT and closes the bag, then the nodes stop.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
FAULT_AFTER = 7.0      # s into the motion, trajectory_node is SIGKILLed (watchdog_fault)
AFTER_FAULT = 1.0      # s of recording after the kill: the stop comes 0.1..0.125 s in

BAGS = {
    # name: (params file, kill trajectory_node mid-cycle)
    'default': ('default.yaml', False),
    'paper_eq20': ('paper_eq20.yaml', False),
    'watchdog_fault': ('watchdog_fault.yaml', True),
    'optimal': ('optimal.yaml', False),
}


def _use_private_domain():
    """Loopback only, and one domain for this process's probe and every node it starts."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', '57')


def _env():
    return {**os.environ, 'PYTHONUNBUFFERED': '1'}


def _start(args, log):
    try:
        return subprocess.Popen(args, env=_env(), stdout=log, stderr=subprocess.STDOUT)
    except OSError as error:
        raise RuntimeError(f'cannot start {args[0]}: {error.strerror}') from None


def _stop(process, sig=signal.SIGINT, timeout=15.0):
    """Signal, wait up to `timeout`, then kill; whatever interrupts the wait (a second
    Ctrl-C), the process is killed and reaped before it goes on."""
    try:
        if process.poll() is None:
            process.send_signal(sig)
        return process.wait(timeout)
    except subprocess.TimeoutExpired:
        pass
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return process.returncode


def _stop_all(processes):
    """Stop each in turn (_stop); if stopping one is interrupted, the rest are killed and
    reaped before the interruption goes on.  Their exit codes."""
    try:
        return [_stop(process) for process in processes]
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait()


def _wait_for_graph(timeout=20.0):
    """Until the recorder subscribes to every contract topic and ik_node is connected."""
    import rclpy
    from rclpy.node import Node

    from vcable_ros.contract import (
        CONFIG,
        CONTRACT,
        PHASE,
        SETPOINTS,
        WINCH_SETPOINTS,
        resolve,
    )

    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node('record_all_probe', context=context)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            def subscribers(topic):
                return {i.node_name for i in node.get_subscriptions_info_by_topic(resolve(topic))}

            def publishers(topic):
                return {i.node_name for i in node.get_publishers_info_by_topic(resolve(topic))}

            recorder = all('vcable_recorder' in subscribers(t) for t in CONTRACT)
            ik = 'ik_node' in subscribers(PHASE) and all(
                'ik_node' in publishers(t) for t in (*SETPOINTS, CONFIG))
            # A winch_sim without initial_length publishes its state once it has a length
            # (its first setpoint): its subscription is what says it is up.
            winches = all(f'winch_sim_{i}' in subscribers(setpoint)
                          for i, setpoint in zip((1, 2), WINCH_SETPOINTS))
            if recorder and ik and winches:
                # Endpoint discovery is done in the probe; give the others a moment to match.
                time.sleep(1.0)
                return True
            time.sleep(0.1)
        print(f'graph not ready: recorder {recorder}, ik_node {ik}, winches {winches}',
              file=sys.stderr)
        return False
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def _wait_for_line(log_path, text, timeout):
    """Until a node logs `text` (the nodes' output goes to the bag's log file)."""
    deadline = time.monotonic() + timeout
    while text not in log_path.read_text(encoding='utf-8'):
        if time.monotonic() > deadline:
            raise RuntimeError(f'no "{text}" within {timeout:.0f} s; see {log_path}')
        time.sleep(0.1)


def record_graph(params_path, recording, log_path, fault=False):
    """Record the running graph with `params_path` into the bag directory `recording`
    (module doc), the nodes' output in `log_path`; `fault`: trajectory_node is killed
    mid-cycle.  Raises RuntimeError, every process stopped, if the graph fails."""
    from vcable_ros import params
    from vcable_ros.contract import NAMESPACE

    motion = params.profile_from(params.load_params_file(params_path, 'trajectory_node'))
    # In /vcable, as the launch file and vcable_bringup put the nodes.
    ros = ['--ros-args', '-r', f'__ns:=/{NAMESPACE}', '--params-file', str(params_path)]
    started = []     # every process started, stopped whatever happens
    with open(log_path, 'w', encoding='utf-8') as log:
        try:
            started.append(_start([str(BIN / 'vcable_record'), '-o', str(recording), '--quiet'],
                                  log))
            for args in ([str(BIN / 'ik_node'), *ros], [str(BIN / 'markers_node'), *ros],
                         *([str(BIN / 'winch_sim_node'), *ros, '-r', f'__node:=winch_sim_{i}']
                           for i in (1, 2))):
                started.append(_start(args, log))
            if not _wait_for_graph():
                raise RuntimeError(f'the graph did not come up; see {log_path}')
            trajectory = _start([str(BIN / 'trajectory_node'), *ros], log)
            started.append(trajectory)
            _wait_for_line(log_path, 'motion started', timeout=20.0)
            if fault:
                time.sleep(FAULT_AFTER)
                trajectory.kill()
                trajectory.wait()
                time.sleep(AFTER_FAULT)
            else:
                _wait_for_line(log_path, 'motion complete', timeout=motion.duration + 20.0)
                time.sleep(0.5)   # the last setpoints and states on their way to the recorder
                _stop(trajectory)
        finally:
            # The recorder first (it closes the bag), then the nodes, last started first.
            codes = _stop_all(started[:1] + started[:0:-1])
    if codes[0] != 0:
        raise RuntimeError(f'vcable_record exited with {codes[0]}; see {log_path}')


def record(name):
    params_file, fault = BAGS[name]
    output = HERE / name
    # Recorded beside the committed bag, which is replaced only by a complete recording.
    recording = HERE / '.recording' / name
    if recording.exists():
        shutil.rmtree(recording)
    recording.parent.mkdir(exist_ok=True)
    log_path = HERE / f'.{name}.log'
    try:
        record_graph(HERE / params_file, recording, log_path, fault)
    except RuntimeError as error:
        raise RuntimeError(f'{name}: {error}') from None
    if output.exists():
        shutil.rmtree(output)
    recording.rename(output)
    size = sum(f.stat().st_size for f in output.iterdir())
    print(f'{name}: {output.relative_to(HERE.parent)} ({size / 1e6:.2f} MB); log {log_path.name}')


def main(names=None):
    _use_private_domain()
    unknown = set(names or ()) - set(BAGS)
    if unknown:
        print(f'record_all: no bag named {", ".join(sorted(unknown))} (bags: {", ".join(BAGS)})',
              file=sys.stderr)
        return 2
    try:
        for name in names or list(BAGS):
            record(name)
    except RuntimeError as error:
        print(f'record_all: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('record_all: interrupted; every process it started is stopped', file=sys.stderr)
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
