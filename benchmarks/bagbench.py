"""Section 5: bag validation throughput and peak memory against bag length.

The bag is what `vcable_record` writes for a 1 kHz run (rosbag2 version 9,
MCAP, zstd chunks; ellipse_phase, winch_1/setpoint, winch_2/setpoint,
cable_setpoints and the latched vcable_config), written here with the rosbags
writer from the core model: the smooth profile's (α, α̇, α̈) and
CableModel.batch's setpoints.  Messages are serialised once by rosbags as a
template per topic; each message's varying fields (stamp, time_from_start,
positions, velocities, accelerations) are then written into a copy at their
byte offsets, so 2.4 M messages take seconds, not minutes.

Validation runs in a fresh subprocess per bag (`python -m benchmarks.bagbench
validate BAG`), which reports its own peak resident set, so the peak memory of a
1-minute and a 10-minute bag can be compared.  That peak is VmHWM of
/proc/self/status, not getrusage's ru_maxrss: Linux carries the parent's
high-water mark into a child across fork/exec (on exec the old mm's hiwater is
folded into the process's maxrss, and with vfork/posix_spawn the old mm is the
parent's), so under `python -m benchmarks`, whose batch-IK section peaks near
750 MiB at N = 10^7, every validator subprocess reported that parent's 745 MiB
whatever the bag.  VmHWM belongs to the address space exec created: the child's own.
"""

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from vcable_ros.contract import (
    CABLE_JOINTS,
    CONFIG,
    JOINT_TRAJECTORY,
    PHASE,
    PHASE_JOINT,
    SETPOINTS,
    STRING,
    resolve,
)

from . import ROOT
from .stats import vm_hwm_kib

TOPICS = dict(zip(('phase', 'winch_1', 'winch_2', 'both'),
                  (resolve(name) for name in (PHASE, *SETPOINTS))))
# Sentinels: values that occur nowhere else in a template's bytes.
_SENTINEL_F = [1.0e-300 * (k + 3) for k in range(6)]
_SENTINEL_SEC, _SENTINEL_NSEC = 0x5A5A0101, 0x1A5A0202
_SENTINEL_FSEC, _SENTINEL_FNSEC = 0x5A5A0303, 0x1A5A0404


def _template(typestore, joints, with_from_start):
    """Serialised JointTrajectory with sentinels, and the byte offset of each field."""
    t = typestore.types
    width = len(joints)
    f = iter(_SENTINEL_F)
    values = [np.array([next(f) for _ in range(width)]) for _ in range(3)]
    msg = t[JOINT_TRAJECTORY](
        header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
            sec=_SENTINEL_SEC, nanosec=_SENTINEL_NSEC), frame_id=''),
        joint_names=list(joints),
        points=[t['trajectory_msgs/msg/JointTrajectoryPoint'](
            positions=values[0], velocities=values[1], accelerations=values[2],
            effort=np.array([], dtype=float),
            time_from_start=t['builtin_interfaces/msg/Duration'](
                sec=_SENTINEL_FSEC if with_from_start else 0,
                nanosec=_SENTINEL_FNSEC if with_from_start else 0))])
    raw = bytes(typestore.serialize_cdr(msg, JOINT_TRAJECTORY))

    def find(packed):
        at = raw.find(packed)
        assert at >= 0 and raw.find(packed, at + 1) < 0, 'sentinel not unique'
        return at

    offsets = {'sec': find(np.uint32(_SENTINEL_SEC).tobytes()),
               'nanosec': find(np.uint32(_SENTINEL_NSEC).tobytes()),
               'values': [[find(np.float64(v).tobytes()) for v in column] for column in values]}
    if with_from_start:
        offsets['fsec'] = find(np.uint32(_SENTINEL_FSEC).tobytes())
        offsets['fnsec'] = find(np.uint32(_SENTINEL_FNSEC).tobytes())
    return np.frombuffer(raw, dtype=np.uint8), offsets


def _fill(template, offsets, stamps_ns, columns, from_start_ns=None):
    """(n, len(template)) bytes: the template with each message's fields written in."""
    n = len(stamps_ns)
    rows = np.tile(template, (n, 1))

    def put(at, values, dtype):
        rows[:, at:at + np.dtype(dtype).itemsize] = \
            np.ascontiguousarray(values, dtype=dtype).view(np.uint8).reshape(n, -1)

    put(offsets['sec'], stamps_ns // 1_000_000_000, '<u4')
    put(offsets['nanosec'], stamps_ns % 1_000_000_000, '<u4')
    for field, column_values in zip(offsets['values'], columns):
        for at, values in zip(field, column_values):
            put(at, values, '<f8')
    if from_start_ns is not None:
        put(offsets['fsec'], from_start_ns // 1_000_000_000, '<u4')
        put(offsets['fnsec'], from_start_ns % 1_000_000_000, '<u4')
    return rows


def ik_config():
    """The vcable_config message ik_node latches: parameters and resolved geometry."""
    from vcable_ros import params
    values = params.validate('ik_node', params.defaults('ik_node'))
    g = params.geometry_from(values)
    return values, g, {'node': resolve('ik_node'), 'parameters': values,
                       'geometry': g.as_dict()}


def write_bag(path, seconds, rate_hz=1000.0, block=60_000):
    """A bag of a `seconds`-long run at rate_hz; returns the message count."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore

    from vcable_ros.kinematics import CableModel
    from vcable_ros.profiles import PhaseProfile

    typestore = get_typestore(Stores.ROS2_JAZZY)
    _, geometry, config = ik_config()
    model = CableModel(geometry)
    period = 20.0
    profile = PhaseProfile(period=period, cycles=max(1, int(round(seconds / period))),
                           profile='smooth', ramp_time=2.0)
    templates = {'phase': _template(typestore, [PHASE_JOINT], True),
                 'winch_1': _template(typestore, [CABLE_JOINTS[0]], False),
                 'winch_2': _template(typestore, [CABLE_JOINTS[1]], False),
                 'both': _template(typestore, list(CABLE_JOINTS), False)}
    total = int(round(seconds * rate_hz))
    start_ns = 1_700_000_000_000_000_000
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    count = 0
    with writer:
        config_conn = writer.add_connection(resolve(CONFIG), STRING,
                                            typestore=typestore)
        conns = {k: writer.add_connection(topic, JOINT_TRAJECTORY, typestore=typestore)
                 for k, topic in TOPICS.items()}
        config_msg = typestore.types['std_msgs/msg/String'](data=json.dumps(config))
        writer.write(config_conn, start_ns - 1_000_000,
                     typestore.serialize_cdr(config_msg, 'std_msgs/msg/String'))
        count += 1
        for first in range(0, total, block):
            k = np.arange(first, min(first + block, total))
            from_start = np.round(k * (1e9 / rate_hz)).astype(np.int64)
            stamps = start_ns + from_start
            alpha, alpha_dot, alpha_ddot = profile.batch(from_start * 1e-9)
            lengths, speeds, accels = model.batch(alpha, alpha_dot, alpha_ddot)
            rows = {
                'phase': _fill(*templates['phase'], stamps, [[alpha], [alpha_dot], [alpha_ddot]],
                               from_start),
                'winch_1': _fill(*templates['winch_1'], stamps,
                                 [[lengths[:, 0]], [speeds[:, 0]], [accels[:, 0]]]),
                'winch_2': _fill(*templates['winch_2'], stamps,
                                 [[lengths[:, 1]], [speeds[:, 1]], [accels[:, 1]]]),
                'both': _fill(*templates['both'], stamps,
                              [lengths.T, speeds.T, accels.T]),
            }
            # Receipt times as a recorder sees them: phase, then the setpoints ~0.5 ms later.
            order = [('phase', 0), ('winch_1', 400_000), ('winch_2', 450_000),
                     ('both', 500_000)]
            for i in range(len(k)):
                for key, delay in order:
                    writer.write(conns[key], int(stamps[i]) + delay, rows[key][i].tobytes())
            count += 4 * len(k)
    return count


def _validate(path):
    """What `vcable_validate BAG` does, without printing (vcable_ros.bag.validator.check_bag):
    stream the bag, take the run's configuration from its vcable_config, recompute and
    check everything."""
    from vcable_ros.bag.validator import check_bag
    _, _, report, summary = check_bag(path)
    return {'ok': report.violations == 0, 'violations': report.violations,
            'summary': {k: v for k, v in summary.items() if isinstance(v, (int, float, str))}}


def _read_only(path):
    """The floor of any rosbags-based validator: read and deserialise every message."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    count = 0
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            count += 1
    return count, None


def peak_rss_kib():
    """This process's own peak resident set (VmHWM, KiB); ru_maxrss where there is no /proc.

    Not ru_maxrss first: it includes the high-water mark of the parent this process was
    spawned from (see the module doc)."""
    peak = vm_hwm_kib('self')
    return peak if peak is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def measure(path, mode):
    """In this (fresh) process: seconds, messages and peak memory of one validation."""
    start = time.perf_counter()
    if mode == 'validate':
        result = _validate(path)
        messages = None
        verdict = result
    else:
        messages, verdict = _read_only(path)
    seconds = time.perf_counter() - start
    # maxrss_kib: this process's own peak (VmHWM); ru_maxrss_kib, for reference, is what
    # getrusage says, which includes the peak of the process that spawned this one.
    return {'seconds': seconds, 'messages': messages, 'verdict': verdict,
            'maxrss_kib': peak_rss_kib(),
            'ru_maxrss_kib': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}


def run_measure(path, mode, env, timeout=600):
    """measure() in a subprocess; its JSON, or {'error': ...}."""
    done = subprocess.run([sys.executable, '-m', 'benchmarks.bagbench', mode, str(path)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or [f'exit {done.returncode}']
        return {'error': lines[-1]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def validator_available():
    try:
        from vcable_ros.bag.validator import check_bag  # noqa: F401
    except ImportError as error:
        return False, str(error)
    return True, ''


def main(argv):
    mode, path = argv
    print(json.dumps(measure(path, mode)))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
