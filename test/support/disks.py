"""A small real disk: a tmpfs of a given size (needs root; else the test is skipped)."""

import subprocess
from contextlib import contextmanager

import pytest


@contextmanager
def small_disk(path, size):
    """A tmpfs of `size` bytes mounted at `path` (created) while the block runs."""
    path.mkdir(parents=True, exist_ok=True)
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs: {mounted.stderr.strip()}')
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], check=True)


def fill(disk, leave=0):
    """Fill `disk` up to `leave` bytes free, with a file of its own; returns the file."""
    import shutil

    filler = disk / 'filler'
    with filler.open('ab') as stream:
        while (free := shutil.disk_usage(disk).free) > leave:
            try:
                stream.write(b'\0' * min(free - leave, 1 << 20))
                stream.flush()
            except OSError:
                break
    return filler
