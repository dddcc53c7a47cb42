"""What a node's /diagnostics status says: its name, its hardware_id, and levels that mean now.

No rclpy here; the nodes feed it their counters and clock.

Names follow diagnostic_updater (ros/diagnostics, branch ros2-jazzy, 4.0.0): the updater
prefixes every task's status with the node's name, `<node name>: <task name>`
(diagnostic_updater/_diagnostic_updater.py, Updater.publish, line 368; C++
src/diagnostic_updater.cpp line 183), the plain name unless `diagnostic_updater.use_fqn`
(lines 250-261).  diagnostic_aggregator keys its items by that name
(generic_analyzer_base.hpp line 151, `items_[item->getName()]`) and matches analyzers on
it with `startswith`, `contains`, `name`, `expected` or `regex` (generic_analyzer.cpp,
GenericAnalyzer::match, lines 186-239): so every status name must be unique in the graph
and start with its node's name, which config/diagnostic_aggregator.yaml relies on.
`hardware_id` is the device a status is about (Updater.setHardwareID): one per node, and the
winch itself for a winch driver, so rqt_robot_monitor tells the two winches apart.
"""

from collections import deque

# Seconds over which an event (a refused phase) keeps a status at WARN.  Five reports at the
# 1 s diagnostics period, so a monitor that misses a report still sees it; and the
# aggregator's default item timeout (generic_analyzer.cpp line 76, `timeout = 5.0`), so the
# WARN lasts as long as the aggregator would keep the report itself, and no longer.
RECENT_WINDOW = 5.0


def setpoint_input(age, stale_after, moving, length):
    """(warn, message) of a winch driver's setpoint input: 'tracking' while setpoints come;
    once none came for `stale_after` s, a WARN if the last one was still moving (whoever
    sends them is gone or stuck), else at rest (a hold, or the end of a run)."""
    if age <= stale_after:
        return False, 'tracking'
    if moving:
        return True, f'setpoints stale ({age:.3g} s) while moving: holding at {length:.6f} m'
    return False, f'at rest: holding at {length:.6f} m'


def status_name(node_name, task):
    """The name diagnostic_updater gives a task's status: '<node name>: <task name>'."""
    return f'{node_name}: {task}'


class RecentCount:
    """How much a running total grew over the last `window` seconds.

    Fed at each report with the total so far; the increase is measured from the newest
    report at least `window` old (or from zero at start), so an event counts for between
    `window` and `window` plus one report period, then drops out.
    """

    def __init__(self, window, start_ns):
        self._window_ns = int(window * 1e9)
        self._marks = deque([(start_ns, 0)])   # (time, total) at each report

    def update(self, now_ns, total):
        """Record `total` at `now_ns`; returns its increase over the window."""
        self._marks.append((now_ns, total))
        horizon = now_ns - self._window_ns
        while len(self._marks) > 1 and self._marks[1][0] <= horizon:
            self._marks.popleft()
        return total - self._marks[0][1]
