"""What a validation found, per check and topic, and its printed form."""

import bisect
import sys

from ..contract import SETPOINTS, STATES

# The checks in the order the report lists them (validator.py says what each checks).
CHECKS = ('shape', 'refusals', 'one_per_phase', 'stamps', 'values', 'limits', 'on_curve',
          'stream', 'jerk', 'stops', 'held', 'approaches', 'tracking', 'tensions')
SHOW = 5             # violations shown per check and topic

# The winch topics' points paired by due time (on_curve: a pose needs both lengths).
WINCH_PAIR = 'winch_1+2/setpoint'

_TOPIC_ORDER = {t: i for i, t in enumerate((*SETPOINTS[:2], WINCH_PAIR, *SETPOINTS[2:],
                                            *STATES))}


def format_stamp(ns):
    return f'{ns / 1e9:.6f}'


def _index_key(item):
    return tuple(int(x) for x in item) if isinstance(item, tuple) else (int(item),)


class Report:
    """Per (check, topic): messages checked, violations and the worst value; and the first
    SHOW violations of each, in the order of the listing of a whole-bag pass (each comes
    with a sort key; only the SHOW smallest are kept).  A violation is a record of its
    check (checks.py) that formats itself when printed."""

    def __init__(self):
        self.rows = {}          # (check, topic) -> [checked, violations, worst]
        self.violations_kept = {}   # (check, topic) -> [(key, violation)], sorted, <= SHOW
        self.kinds = {}         # (check, topic, kind) -> [checked, violations, {quantity:
        #                         (value, key, where)}]: per kind of point, the largest values
        self.unchecked = {}     # (check, topic) -> why it cannot be judged

    def checked(self, check, topic, count, worst=None):
        row = self.rows.setdefault((check, topic), [0, 0, None])
        row[0] += count
        if worst is not None:
            row[2] = worst if row[2] is None else max(row[2], worst)

    def not_checked(self, check, topic, why):
        """(check, topic) cannot be judged on this bag: its row says why rather than pass."""
        self.rows.setdefault((check, topic), [0, 0, None])
        self.unchecked[check, topic] = why

    def fail(self, violation, key=()):
        """One violation of `violation.check` on `violation.topic`."""
        check, topic = violation.check, violation.topic
        self.rows.setdefault((check, topic), [0, 0, None])[1] += 1
        kept = self.violations_kept.setdefault((check, topic), [])
        if len(kept) < SHOW or key < kept[-1][0]:
            bisect.insort(kept, (key, violation), key=lambda item: item[0])
            del kept[SHOW:]

    def more(self, check, topic, count):
        """`count` further violations after the SHOW that were given to fail()."""
        if count > 0:
            self.rows.setdefault((check, topic), [0, 0, None])[1] += count

    def fail_all(self, check, topic, items, violation_of, key=_index_key):
        """Violations at `items` (in key order): violation_of(item) for the first SHOW."""
        for item in items[:SHOW]:
            self.fail(violation_of(item), key(item))
        self.more(check, topic, len(items) - SHOW)

    def by_kind(self, check, topic, kind, checked, violations, largest):
        """`checked` points of `kind` on (check, topic), `violations` of them, and the largest
        of named values there, {(quantity, unit): (value, key, where)}; of equal values the
        one with the smallest key."""
        row = self.kinds.setdefault((check, topic, kind), [0, 0, {}])
        row[0] += checked
        row[1] += violations
        for quantity, (value, key, where) in largest.items():
            kept = row[2].get(quantity)
            if kept is None or value > kept[0] or (value == kept[0] and key < kept[1]):
                row[2][quantity] = (value, key, where)

    @property
    def violations(self):
        return sum(row[1] for row in self.rows.values())

    def ordered_rows(self):
        return sorted(self.rows.items(), key=lambda kv: (CHECKS.index(kv[0][0]),
                                                         _TOPIC_ORDER.get(kv[0][1], 99)))

    def ordered_violations(self):
        """(check, topic), the violations kept, and how many there are in all."""
        for key in sorted(self.violations_kept, key=lambda k: (_TOPIC_ORDER.get(k[1], 99),
                                                               CHECKS.index(k[0]))):
            yield key, [violation for _, violation in self.violations_kept[key]], \
                self.rows[key][1]


def print_report(report, summary, bag, config, elapsed, out=None):
    out = out or sys.stdout
    messages = sum(bag.counts.values())
    print(f'bag {bag.path} ({bag.storage}, namespace /{bag.namespace}): {messages} messages, '
          f'read and checked in {elapsed:.2f} s ({messages / max(elapsed, 1e-9):,.0f} msg/s)',
          file=out)
    print(f'configuration: {config.source}: {config.values.get("preset", "?")} geometry, '
          f'{config.geometry.orientation}; limits length [{config.limits.length_min}, '
          f'{config.limits.length_max}] m, speed {config.limits.speed_max} m/s, accel '
          f'{config.limits.accel_max} m/s^2, jerk {config.limits.jerk_max} m/s^3, input_timeout '
          f'{config.timeout} s', file=out)
    print('phases: ' + ', '.join(f'{k} {v}' for k, v in summary.items()), file=out)
    print(f'{"check":14} {"topic":18} {"checked":>8} {"violations":>10}  {"worst":>10}  result',
          file=out)
    for (check, topic), (checked, violations, worst) in report.ordered_rows():
        worst_text = '' if worst is None else f'{worst:.3g}'
        unchecked = report.unchecked.get((check, topic))
        result = ('FAIL' if violations else 'ok' if unchecked is None
                  else f'not checked: {unchecked}')
        print(f'{check:14} {topic:18} {checked:8d} {violations:10d}  {worst_text:>10}  '
              f'{result}', file=out)
    for (check, topic, kind), (checked, violations, largest) in sorted(
            report.kinds.items(), key=lambda kv: (CHECKS.index(kv[0][0]),
                                                  _TOPIC_ORDER.get(kv[0][1], 99), kv[0][2])):
        values = ', '.join(f'{quantity} {value:.3g} {unit} at {where}' for (quantity, unit), (
            value, _, where) in largest.items())
        print(f'{check} {topic} {kind}: {checked} checked, {violations} off; largest {values}',
              file=out)
    for (check, topic), violations, total in report.ordered_violations():
        for violation in violations[:SHOW]:
            print(f'FAIL {violation}', file=out)
        if total > SHOW:
            print(f'FAIL {check}: {topic}: ... and {total - SHOW} more', file=out)
    print(f'{"FAIL" if report.violations else "OK"}: {report.violations} violation(s)', file=out)
