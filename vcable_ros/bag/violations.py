"""The violations vcable_validate reports: one frozen record per kind, naming its check and
topic, that formats itself when printed (the report keeps the first few of each)."""

from dataclasses import dataclass

from .report import format_stamp


@dataclass(frozen=True)
class MalformedSetpoint:
    check = 'shape'
    topic: str
    index: int
    problem: str

    def __str__(self):
        return f'shape: {self.topic}[{self.index}]: {self.problem}'


@dataclass(frozen=True)
class StreamBreak:
    check = 'stream'
    topic: str
    index: int
    due: int
    reason: str

    def __str__(self):
        return (f'stream: {self.topic}[{self.index}] (due {format_stamp(self.due)}): '
                f'{self.reason}: a winch following the stream could not keep it')


@dataclass(frozen=True)
class JerkBreak:
    check = 'jerk'
    topic: str
    index: int
    due: int
    reason: str

    def __str__(self):
        return (f'jerk: {self.topic}[{self.index}] (due {format_stamp(self.due)}): '
                f'{self.reason}')


@dataclass(frozen=True)
class NotRecorded:
    check = 'shape'
    topic: str

    def __str__(self):
        return f'shape: {self.topic}: not recorded'


@dataclass(frozen=True)
class SetpointOfRefusedPhase:
    check = 'refusals'
    topic: str
    index: int
    stamp: int
    phase: int
    reason: str

    def __str__(self):
        return (f'refusals: {self.topic}[{self.index}] carries the stamp '
                f'{format_stamp(self.stamp)} of phase {self.phase}, which the configuration '
                f'refuses ({self.reason})')


@dataclass(frozen=True)
class MissingSetpoint:
    check = 'one_per_phase'
    topic: str
    phase: int
    stamp: int
    alpha: float

    def __str__(self):
        return (f'one_per_phase: {self.topic}: no setpoint for accepted phase {self.phase} '
                f'(stamp {format_stamp(self.stamp)}, alpha {self.alpha:.9f})')


@dataclass(frozen=True)
class ExtraSetpoints:
    check = 'one_per_phase'
    topic: str
    count: int
    phase: int
    stamp: int

    def __str__(self):
        return (f'one_per_phase: {self.topic}: {self.count} setpoints for phase {self.phase} '
                f'(stamp {format_stamp(self.stamp)})')


@dataclass(frozen=True)
class OutOfOrder:
    check = 'stamps'
    topic: str
    index: int
    stamp: int
    phase: int
    previous_index: int
    previous_phase: int

    def __str__(self):
        return (f'stamps: {self.topic}[{self.index}] has the stamp {format_stamp(self.stamp)} '
                f'of phase {self.phase} but comes after {self.topic}[{self.previous_index}] '
                f'with the stamp of phase {self.previous_phase}: a setpoint stamp is not its '
                f'phase\'s')


@dataclass(frozen=True)
class ValueMismatch:
    check = 'values'
    topic: str
    index: int
    phase: int
    stamp: int
    joint: str
    quantity: str
    recorded: float
    model: float
    difference: float
    tolerance: float

    def __str__(self):
        return (f'values: {self.topic}[{self.index}] (phase {self.phase}, stamp '
                f'{format_stamp(self.stamp)}): {self.joint} {self.quantity} '
                f'{self.recorded:.12f} != model {self.model:.12f} (|diff| '
                f'{self.difference:.3g} > {self.tolerance:g})')


@dataclass(frozen=True)
class OutsideLimits:
    check = 'limits'
    topic: str
    index: int
    reason: str

    def __str__(self):
        return f'limits: {self.topic}[{self.index}]: {self.reason}'


@dataclass(frozen=True)
class UnexpectedStop:
    check = 'stops'
    topic: str
    index: int
    stamp: int
    why: str

    def __str__(self):
        return (f'stops: {self.topic}[{self.index}] (stamp {format_stamp(self.stamp)}) matches '
                f'no phase and is no stop the node makes: {self.why}')


@dataclass(frozen=True)
class StopNotDecelerating:
    check = 'stops'
    topic: str
    index: int
    stamp: int
    why: str

    def __str__(self):
        return (f'stops: {self.topic}[{self.index}] (stamp {format_stamp(self.stamp)}) is no '
                f'deceleration to rest: {self.why}')


@dataclass(frozen=True)
class MissingStop:
    check = 'stops'
    topic: str
    phase: int
    why: str

    def __str__(self):
        return f'stops: {self.topic}: missing stop after phase {self.phase}: {self.why}'


@dataclass(frozen=True)
class ServedWhileHeld:
    check = 'held'
    topic: str
    index: int
    phase: int
    why: str

    def __str__(self):
        return (f'held: {self.topic}[{self.index}] serves phase {self.phase} {self.why}; '
                f'after a stop the node stays at rest until it rejoins by an approach')


@dataclass(frozen=True)
class HeldTooLong:
    check = 'held'
    topic: str
    phase: int
    rejoined: int

    def __str__(self):
        return (f'held: {self.topic}: rejoin auto, but valid phase {self.phase} after the stop '
                f'came to rest was not served (the rejoin came at phase {self.rejoined})')


@dataclass(frozen=True)
class BadApproach:
    check = 'approaches'
    topic: str
    index: int
    phase: int

    def __str__(self):
        return (f'approaches: {self.topic}[{self.index}] (phase {self.phase}) leaves the '
                f'model, whose point could follow the last ones within the stream rules '
                f'(on both cables: with a stop possible from it)')


@dataclass(frozen=True)
class MalformedState:
    check = 'tracking'
    topic: str
    index: int
    problem: str
    names: tuple

    def __str__(self):
        return f'tracking: {self.topic}[{self.index}]: {self.problem}, expected {list(self.names)}'


@dataclass(frozen=True)
class TrackingError:
    check = 'tracking'
    topic: str
    index: int
    stamp: int
    measured: float
    setpoint: float
    error: float
    tolerance: float

    def __str__(self):
        return (f'tracking: {self.topic}[{self.index}] (stamp {format_stamp(self.stamp)}): '
                f'measured {self.measured:.6f} m, setpoint {self.setpoint:.6f} m (|error| '
                f'{self.error:.4f} > {self.tolerance} m)')


@dataclass(frozen=True)
class NoTautTensions:
    check = 'tensions'
    topic: str
    index: int
    stamp: int
    alpha: float
    reason: str

    def __str__(self):
        return (f'tensions: {self.topic}[{self.index}] (stamp {format_stamp(self.stamp)}, '
                f'alpha {self.alpha:.6f}) is sent to the winches but has {self.reason}')


@dataclass(frozen=True)
class OffCurve:
    check = 'on_curve'
    topic: str
    where: str                # the setpoint (or the pair of winch setpoints)
    due: int
    kind: str
    alpha: float              # the nearest pose's phase
    residuals: tuple          # length (m), speed (m/s), accel (m/s^2)
    tolerances: tuple

    def __str__(self):
        off = '; '.join(
            f'{quantity} residual {r:.3g} > {t:.3g} {unit}' for quantity, unit, r, t in zip(
                ('length', 'speed', 'accel'), ('m', 'm/s', 'm/s^2'), self.residuals,
                self.tolerances) if not r <= t)
        return (f'on_curve: {self.where} (due {format_stamp(self.due)}, {self.kind}) is no pose '
                f'moving along the curve: {off} (nearest pose alpha {self.alpha:.9f} rad)')
