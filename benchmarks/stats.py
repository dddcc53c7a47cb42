"""Small helpers: medians with min–max over repeated runs, percentiles, memory readings."""

import os
import statistics


class Runs:
    """Values of one figure over repeated runs: median, min, max."""

    def __init__(self, values):
        self.values = [float(v) for v in values]

    @property
    def median(self):
        return statistics.median(self.values) if self.values else float('nan')

    @property
    def min(self):
        return min(self.values) if self.values else float('nan')

    @property
    def max(self):
        return max(self.values) if self.values else float('nan')

    def __len__(self):
        return len(self.values)

    def fmt(self, spec='.3g', unit=''):
        """'median (min–max) unit', the form every table uses."""
        if not self.values:
            return 'n/a'
        unit = f' {unit}' if unit else ''
        return (f'{self.median:{spec}} ({self.min:{spec}}–{self.max:{spec}}){unit}'
                f' ×{len(self)}')


def percentile(sorted_values, q):
    """The q-th percentile (0–100) of already sorted values, nearest rank."""
    if not sorted_values:
        return float('nan')
    rank = max(0, min(len(sorted_values) - 1,
                      int(round(q / 100.0 * len(sorted_values) + 0.5)) - 1))
    return sorted_values[rank]


def vm_hwm_kib(pid):
    """Peak resident set (VmHWM, KiB) of a live process, the figure getrusage's maxrss gives
    once it has exited; None when it cannot be read."""
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as status:
            for line in status:
                if line.startswith('VmHWM:'):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def cpu_seconds(pid):
    """utime + stime of a live process, all its threads (/proc/<pid>/stat fields 14 and 15),
    in seconds; None when it cannot be read.  Resolution: one clock tick (10 ms)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stat:
            fields = stat.read().rsplit(')', 1)[1].split()   # after the command name
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
