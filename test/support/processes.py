"""Processes seen from /proc, without DDS."""

import os
from pathlib import Path


def children(pid=None):
    """The pids whose parent is `pid` (default: this process), zombies included (a process
    not waited for is still its parent's child): /proc/PID/stat, field 4."""
    parent = os.getpid() if pid is None else pid
    found = set()
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:          # gone meanwhile
            continue
        if int(fields[1]) == parent:
            found.add(int(stat.parent.name))
    return found
