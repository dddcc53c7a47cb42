"""The parameters of docs/design/interfaces.md, ROS-free: names, defaults, ranges, validation.

Nodes declare their parameters from `SPECS` (the ROS adapter turns each spec
into a descriptor) and validate a proposed change by building the objects the
core needs from the merged values; the offline tools read the same values from
a ROS 2 params file.  One place for each default: `config/vcable.yaml` is
checked against `SPECS` by the tests.
"""

import array
import math
from dataclasses import dataclass

import yaml

from . import rcl_params
from .contract import NAMESPACE
from .dynamics import Dynamics, DynamicsError
from .kinematics import DEFAULT_PRESET, ORIENTATIONS, PRESETS, Geometry, GeometryError
from .profiles import PROFILES, PhaseProfile, ProfileError

CUSTOM_PRESET = 'custom'
ROS_BUILTIN_PARAMETERS = ('use_sim_time',)


@dataclass(frozen=True)
class Spec:
    default: object
    description: str
    range: tuple = None        # (min, max) for numbers
    choices: tuple = None      # allowed strings or ints
    read_only: bool = False    # fixed at start-up (e.g. it names the node's topics)
    infinite: bool = False     # a float that may be inf (the limit off)


def _flat(points):
    return [float(v) for p in points for v in p]


GEOMETRY = {
    'preset': Spec(DEFAULT_PRESET, 'anchors and attachments preset; "custom" uses the anchors '
                   'and attachments parameters', choices=(*PRESETS, CUSTOM_PRESET)),
    'm': Spec(0.25, 'trammel rod length from slider 1 to slider 2 (m)', (1e-3, 10.0)),
    'n': Spec(0.25, 'trammel rod length from slider 2 to the platform centre (m)', (1e-3, 10.0)),
    'center': Spec([0.0, 0.0], 'ellipse centre [x, y] in the base frame (m)'),
    'anchors': Spec(_flat(PRESETS[DEFAULT_PRESET][0]),
                    'cable anchors [x1, y1, x2, y2] in the base frame (m), used when preset '
                    'is custom'),
    'attachments': Spec(_flat(PRESETS[DEFAULT_PRESET][1]),
                        'cable attachments [x1, y1, x2, y2] in the platform frame (m), used when '
                        'preset is custom'),
    'orientation': Spec('tangent', 'platform orientation model: tangent (V-type cable unit) or '
                        'rod (rigid with the trammel rod)', choices=ORIENTATIONS),
}
MOTION = {
    'period': Spec(20.0, 'seconds per ellipse cycle at cruise rate', (0.01, 3600.0)),
    'cycles': Spec(1, 'cycles to run, then rest; 0 runs until stopped', (0, 1000000)),
    'rate_hz': Spec(100.0, 'phase samples per second', (1.0, 10000.0)),
    'profile': Spec('smooth', 'phase rate profile: constant, smooth (ramps in and out), or '
                    'optimal (the fastest rest-to-rest cycle the winch limits allow)',
                    choices=PROFILES),
    'time_scale': Spec(1.0, 'optimal profile: slows the fastest law uniformly, alpha(t/k)',
                       (1.0, 1000.0)),
    'taut': Spec(False, 'optimal profile: the law keeps both cables taut (the tension box of '
                 'the dynamics parameters), or the profile is refused'),
    'ramp_time': Spec(2.0, 'smooth profile: seconds to ramp the rate in and out', (1e-3, 3600.0)),
    'start_phase': Spec(0.0, 'ellipse phase at the start (rad)', (-100.0, 100.0)),
    'direction': Spec(1, 'direction of travel: 1 or -1', choices=(1, -1)),
    'wait_for_subscribers': Spec(1, 'ellipse_phase subscribers to wait for before the motion '
                                 'starts, so that none misses its beginning (0: none; '
                                 'start_delay still applies)', (0, 1000)),
    'start_delay': Spec(1.0, 'seconds after start-up before the motion may start, so that '
                        'subscribers still being discovered (a recorder started first) '
                        'match in time', (0.0, 3600.0)),
    'wait_for_ready': Spec(True, 'publish the start phase at rest and start the motion only once '
                           'the IK node says ready (latched ik_ready), i.e. it tracks that phase '
                           'after its approach from where the winches are'),
}
LIMITS = {
    'length_min': Spec(0.05, 'shortest cable length a winch may be sent (m)', (0.0, 100.0)),
    'length_max': Spec(1.5, 'longest cable length a winch may be sent (m)', (0.0, 100.0)),
    'speed_max': Spec(0.5, 'largest cable speed a winch may be sent (m/s)', (0.0, 100.0)),
    'accel_max': Spec(1.0, 'largest cable acceleration a winch may be sent (m/s^2)',
                      (0.0, 1000.0)),
    # .inf: ik_node's stream keeps no jerk limit yet (issue 24 item 3) and refuses a finite
    # one; the offline tools and trajectory_node's optimal law take one (5 m/s^3 is over ten
    # times the default cycle's largest, 0.43 m/s^3).
    'jerk_max': Spec(math.inf, 'largest change of cable acceleration per second between '
                     'setpoints (m/s^3); .inf: no limit. ik_node keeps none yet and refuses a '
                     'finite value; trajectory_node\'s optimal profile and the offline tools '
                     'take one', (1e-3, math.inf), infinite=True),
    'input_timeout': Spec(0.1, 'seconds without a valid phase, while moving, before the IK node '
                          'holds (ten phase periods at 100 Hz)', (1e-3, 3600.0)),
}
# The setpoint stream (interfaces.md, "The setpoint stream", "Timing for controllers").
STREAM = {
    'lookahead': Spec(0.2, 'time_from_start of every setpoint (s): each point is the model at '
                      'header.stamp + lookahead, so it is still ahead when it arrives; longer '
                      'than max_phase_age and than input_timeout plus a stream period, so a '
                      'stop begins before the points run out', (1e-3, 10.0)),
    'max_phase_age': Spec(0.1, 'a phase stamped further than this from the node clock (s), in '
                          'the past or the future, is refused: a backlog is dropped, not '
                          'replayed', (1e-3, 10.0)),
    # A fault (a phase outside the limits, tension_check refuse, a jump beyond catchup_max,
    # measured lengths that are no pose) needs resume unless fault_rejoin says auto; a stall
    # of the input rejoins by itself unless stall_rejoin says manual.
    'fault_rejoin': Spec('manual', 'after a stop for a fault: manual (stay held until the resume '
                         'service) or auto (rejoin at the next valid phase)',
                         choices=('manual', 'auto')),
    'stall_rejoin': Spec('auto', 'after a stop for a stall of the input (input_timeout): auto '
                         '(rejoin when fresh phases return) or manual (stay held until resume)',
                         choices=('auto', 'manual')),
    'catchup_max': Spec(math.pi / 2, 'largest phase error (rad) the stream catches up with '
                        'while moving; a jump beyond it is a fault (an approach from rest may '
                        'start up to pi away)', (1e-6, math.pi)),
    'pose_tolerance': Spec(1e-3, 'largest distance (m) of the measured winch lengths from every '
                           'pose for the stream to start there; further is a fault (a slack cable '
                           'or a wrong calibration)', (1e-9, 0.1)),
    'require_measured': Spec(True, 'send nothing until both winch lengths are measured '
                             '(winch_i/state or joint_states); false: without them the first '
                             'point is the model, wherever the cables are'),
    'rate_hz': Spec(100.0, 'stream period of stops (points per second), the phase rate',
                    (1.0, 10000.0)),
}
TENSION_CHECKS = ('off', 'warn', 'refuse')
DYNAMICS = {
    'mass': Spec(1.0, 'platform mass at its centre (kg), for the cable tensions', (0.0, 1e4)),
    'inertia': Spec(0.02, 'platform moment of inertia about its centre (kg m^2)', (0.0, 1e4)),
    'gravity': Spec([0.0, 0.0], 'gravity [gx, gy] in the base frame (m/s^2): [0, 0] for a '
                    'horizontal mechanism plane, [0, -9.81] for a vertical one with +Y up'),
    'tension_min': Spec(1.0, 'least tension that keeps a cable taut (N)', (0.0, 1e6)),
    'tension_max': Spec(100.0, 'largest tension a winch may pull with (N)', (0.0, 1e6)),
    'tension_check': Spec('warn', 'phases with no taut pair of cable tensions: off (ignore), '
                          'warn (log and count, still send), refuse (send nothing, as for a '
                          'limit)', choices=TENSION_CHECKS),
}
MOBILITY = {
    'expected_dof': Spec(1, 'DoF that check_mobility reports as success', (0, 6)),
}
WINCH = {
    'winch': Spec(1, 'which winch this driver follows: 1 or 2', choices=(1, 2), read_only=True),
    'speed_max': Spec(0.5, 'the simulated winch speed limit (m/s)', (1e-6, 100.0)),
    'accel_max': Spec(1.0, 'the simulated winch acceleration limit (m/s^2)', (1e-6, 1000.0)),
    'rate_hz': Spec(100.0, 'state messages per second', (1.0, 10000.0)),
    'initial_length': Spec(-1.0, 'cable length (m) the winch is at on start-up, published on '
                           'winch_i/state before any setpoint; negative: parked at the pose of '
                           'start_phase in the geometry the IK node publishes (vcable_config), '
                           'or, before that, where its first setpoint is', (-1.0, 100.0)),
}

MARKERS = {
    'marker_rate_hz': Spec(20.0, 'markers messages per second (the view, not the phase rate)',
                           (0.1, 100.0)),
    'frame_id': Spec('vcable_base', 'frame of the markers: the base frame O-XY'),
}
# A managed node's own (nodes.common.ManagedVcableNode, docs/lifecycle.md).
LIFECYCLE = {
    'autostart': Spec(True, 'drive configure then activate at start-up; false leaves the node '
                      'unconfigured for a lifecycle manager or `ros2 lifecycle set`',
                      read_only=True),
}

# The nodes of the graph (launch/vcable.launch.py, all in /vcable) and the schema each runs.
GRAPH_NODES = {'trajectory_node': 'trajectory_node', 'ik_node': 'ik_node',
               'mobility_node': 'mobility_node', 'winch_sim_1': 'winch_sim_node',
               'winch_sim_2': 'winch_sim_node', 'markers_node': 'markers_node'}

# The parameters each node declares.
# What trajectory_node's optimal profile is planned in, from the same parameters as ik_node's
# (config/vcable.yaml gives them in /**).
PLANNING = {**GEOMETRY, **{k: LIMITS[k] for k in ('length_min', 'length_max', 'speed_max',
                                                 'accel_max', 'jerk_max')},
            'lookahead': STREAM['lookahead'],
            **{k: DYNAMICS[k] for k in ('mass', 'inertia', 'gravity', 'tension_min',
                                        'tension_max')}}
NODE_SPECS = {
    'trajectory_node': {**MOTION, **PLANNING},
    'ik_node': {**GEOMETRY, **LIMITS, **STREAM, **DYNAMICS, **LIFECYCLE},
    'mobility_node': {**GEOMETRY, 'start_phase': MOTION['start_phase'], **MOBILITY},
    'winch_sim_node': {**WINCH, 'start_phase': MOTION['start_phase']},
    'markers_node': MARKERS,
}


class ParameterError(ValueError):
    """An invalid parameter value; the message names the parameter and says why."""


def check_value(name, spec, value):
    """Type, range and choices of one value; raises ParameterError with the reason."""
    default = spec.default
    if isinstance(default, list):
        # rclpy hands a double_array parameter over as an array.array('d').
        if not isinstance(value, (list, tuple, array.array)) or len(value) != len(default):
            raise ParameterError(f'{name} must be a list of {len(default)} numbers, got {value!r}')
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value):
            raise ParameterError(f'{name} must hold finite numbers, got {value!r}')
        return [float(v) for v in value]
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParameterError(f'{name} must be a string, got {value!r}')
    elif isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f'{name} must be true or false, got {value!r}')
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'{name} must be an integer, got {value!r}')
    elif isinstance(default, float):
        if (isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value)
                or math.isinf(value) and not (spec.infinite and value > 0)):
            either = ' or .inf' if spec.infinite else ''
            raise ParameterError(f'{name} must be a finite number{either}, got {value!r}')
        value = float(value)
    if spec.choices is not None and value not in spec.choices:
        raise ParameterError(
            f'{name} must be one of {", ".join(map(str, spec.choices))}, got {value!r}')
    if spec.range is not None and not spec.range[0] <= value <= spec.range[1]:
        raise ParameterError(f'{name} must be in [{spec.range[0]}, {spec.range[1]}], '
                             f'got {value!r}')
    return value


def geometry_from(values):
    """The Geometry that parameter values describe."""
    preset = values['preset']
    try:
        kwargs = dict(m=values['m'], n=values['n'], center=tuple(values['center']),
                      orientation=values['orientation'])
        if preset == CUSTOM_PRESET:
            a, b = values['anchors'], values['attachments']
            return Geometry(anchors=(a[0:2], a[2:4]), attachments=(b[0:2], b[2:4]), **kwargs)
        return Geometry.from_preset(preset, **kwargs)
    except GeometryError as error:
        raise ParameterError(str(error)) from None


def profile_from(values, progress=None):
    """The PhaseProfile, or for `optimal` the OptimalProfile, that parameter values describe
    (`progress(message)`: of a long computation, optimal.py)."""
    try:
        if values['profile'] != 'optimal':
            return PhaseProfile(**{k: values[k] for k in
                                   ('period', 'cycles', 'profile', 'ramp_time', 'start_phase',
                                    'direction')})
        # (imported here: optimal.py builds on this module's Limits)
        from .optimal import OptimalProfile
        return OptimalProfile(
            geometry_from(values), limits_from(values), 1.0 / values['rate_hz'],
            values['lookahead'], **{k: values[k] for k in ('cycles', 'start_phase',
                                                           'direction', 'time_scale', 'taut')},
            # (the dynamics only with taut: without, they change nothing of the law)
            dynamics=dynamics_from(values) if values['taut'] else None, progress=progress)
    except ProfileError as error:
        raise ParameterError(str(error)) from None


@dataclass(frozen=True)
class Limits:
    """Winch limits: a setpoint outside them is never sent."""

    length_min: float = LIMITS['length_min'].default
    length_max: float = LIMITS['length_max'].default
    speed_max: float = LIMITS['speed_max'].default
    accel_max: float = LIMITS['accel_max'].default
    jerk_max: float = LIMITS['jerk_max'].default

    def __post_init__(self):
        if not self.length_min < self.length_max:
            raise ParameterError(f'length_min ({self.length_min}) must be below length_max '
                                 f'({self.length_max})')

    def within(self, length, speed, accel):
        """True where a setpoint is inside every limit; floats or arrays.

        Written as inside-tests so that NaN, which fails every comparison, is outside.
        """
        return ((self.length_min <= length) & (length <= self.length_max)
                & (abs(speed) <= self.speed_max) & (abs(accel) <= self.accel_max))

    def violation(self, cable, length, speed, accel):
        """Why one cable's setpoint is outside the limits (None when it is inside)."""
        if not (math.isfinite(length) and math.isfinite(speed) and math.isfinite(accel)):
            return f'cable_{cable}: non-finite setpoint ({length}, {speed}, {accel})'
        if length < self.length_min:
            return f'cable_{cable}: length {length:.6f} m below length_min {self.length_min} m'
        if length > self.length_max:
            return f'cable_{cable}: length {length:.6f} m above length_max {self.length_max} m'
        if abs(speed) > self.speed_max:
            return f'cable_{cable}: speed {speed:.6f} m/s beyond speed_max {self.speed_max} m/s'
        if abs(accel) > self.accel_max:
            return (f'cable_{cable}: acceleration {accel:.6f} m/s^2 beyond accel_max '
                    f'{self.accel_max} m/s^2')
        return None


def json_values(values):
    """Parameter values for JSON, which has no infinity: a limit that is off (inf) is null."""
    return {name: None if isinstance(value, float) and math.isinf(value) else value
            for name, value in values.items()}


def values_from_json(values):
    """json_values read back: null is inf where a limit may be off."""
    infinite = {name for specs in NODE_SPECS.values() for name, spec in specs.items()
                if spec.infinite}
    return {name: math.inf if value is None and name in infinite else value
            for name, value in values.items()}


def limits_from(values):
    return Limits(*(float(values[k]) for k in ('length_min', 'length_max', 'speed_max',
                                                'accel_max', 'jerk_max')))


def stream_settings(values):
    """SetpointStream.configure's settings from ik_node's parameter values."""
    return dict(lookahead=values['lookahead'], max_age=values['max_phase_age'],
                timeout=values['input_timeout'], period=1.0 / values['rate_hz'],
                catchup_max=values['catchup_max'], pose_tolerance=values['pose_tolerance'],
                require_measured=values['require_measured'],
                fault_rejoin=values['fault_rejoin'], stall_rejoin=values['stall_rejoin'])


# Changed only at rest: each moves every pose (the geometry) or every due time (lookahead).
AT_REST = (*GEOMETRY, 'lookahead')


def timing_violation(lookahead, max_age, timeout, period):
    """Why the stream's timing cannot keep its points ahead, or None.

    - max_phase_age < lookahead: an accepted phase's point (due at its stamp + lookahead)
      is still ahead when it is served;
    - input_timeout + period < lookahead: a stall of the input is seen, and the stop's
      first point (one period after the last point) sent, before the last point is due.
      max_phase_age need not be in the sum: phases late by up to it leave less than
      input_timeout to their due time, but the watchdog also stops once the last point
      sent is due within a period (SetpointStream._watch), so it is the timeout or that,
      whichever comes first; this rule makes the timeout come first for phases on time."""
    if not max_age < lookahead:
        return (f'max_phase_age ({max_age}) must be below lookahead ({lookahead}): an '
                f'accepted phase\'s point must still be ahead')
    if not timeout + period < lookahead:
        return (f'input_timeout + stream period ({timeout} + {period:g} s) must be below '
                f'lookahead ({lookahead} s): a stall must be seen, and the stop begun, while '
                f'the last point is still ahead')
    return None


def dynamics_from(values):
    """The Dynamics (mass, inertia, gravity, tension box) that parameter values describe."""
    try:
        return Dynamics(mass=values['mass'], inertia=values['inertia'],
                        gravity=tuple(values['gravity']), tension_min=values['tension_min'],
                        tension_max=values['tension_max'])
    except DynamicsError as error:
        raise ParameterError(str(error)) from None


def validate(node, values, progress=None):
    """Check a node's full set of values; raises ParameterError with the first reason.
    `progress(message)`: of a long check (trajectory_node's optimal profile)."""
    specs = NODE_SPECS[node]
    checked = {name: check_value(name, specs[name], values[name]) for name in specs}
    if node in ('trajectory_node', 'ik_node', 'mobility_node'):
        geometry_from(checked)
    if node in ('trajectory_node', 'ik_node'):
        limits_from(checked)
        dynamics_from(checked)
    if node == 'trajectory_node':
        profile_from(checked, progress)
    if node == 'ik_node':
        why = timing_violation(checked['lookahead'], checked['max_phase_age'],
                               checked['input_timeout'], 1.0 / checked['rate_hz'])
        if why is not None:
            raise ParameterError(why)
        if math.isfinite(checked['jerk_max']):
            raise ParameterError(f'jerk_max {checked["jerk_max"]:g}: the stream keeps no jerk '
                                 f'limit yet, so ik_node takes only .inf (a finite one is for '
                                 f'trajectory_node\'s optimal profile and the offline tools: '
                                 f'set it in their sections)')
    return checked


def defaults(node):
    return {name: spec.default for name, spec in NODE_SPECS[node].items()}


def fully_qualified(name):
    """The node `name` as the graph runs it, in the package's namespace."""
    return f'/{NAMESPACE}/{name}'


def load_params_file(path, node, name=None):
    """The values of a node with schema `node`, named `name` (default: `node`) in the
    /vcable namespace, from a ROS 2 params file: its defaults, then every section that
    applies to it, in file order (rcl's and rclpy's rules: vcable_ros/rcl_params.py).

    Raises ParameterError for a missing or malformed file, for a file none of whose
    sections applies to a node of the graph (GRAPH_NODES: a section rcl would never
    give to any of them, such as a bare `ik_node:`, which is the node /ik_node), and for
    unknown or invalid values.
    """
    fqn = fully_qualified(name or node)
    try:
        with open(path, encoding='utf-8') as stream:
            sections = rcl_params.read_sections(stream.read())
    except OSError as error:
        raise ParameterError(f'cannot read params file {path}: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise ParameterError(f'params file {path} is not valid YAML: {error}') from None
    except rcl_params.ParamsFileError as error:
        raise ParameterError(f'params file {path}: {error}') from None
    graph = [fully_qualified(n) for n in GRAPH_NODES] + [fqn]
    if sections and not any(rcl_params.applies(section, node_fqn)
                            for section, _ in sections for node_fqn in graph):
        raise ParameterError(
            f'params file {path}: none of its sections ({", ".join(s for s, _ in sections)}) '
            f'applies to a node of the graph, which runs in /{NAMESPACE} (rcl matches a '
            f'section against the fully qualified name: for ik_node write /{NAMESPACE}/ik_node, '
            f'{NAMESPACE}: {{ik_node: ...}}, /**/ik_node or /**)')
    values = defaults(node)
    for section, parameters in sections:
        if not rcl_params.applies(section, fqn):
            continue
        for parameter, value in parameters.items():
            # A wildcard section's value only concerns the nodes that declare it.
            if parameter in values:
                values[parameter] = value
            elif not rcl_params.is_wildcard(section) and parameter not in ROS_BUILTIN_PARAMETERS:
                raise ParameterError(f'params file {path}: section {section!r} gives {fqn} '
                                     f'the parameter {parameter!r}, which it does not have')
    return validate(node, values)
