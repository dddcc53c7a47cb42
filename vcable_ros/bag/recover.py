"""Recover the bag of a recorder that was killed (`vcable_record --recover BAG`), as
`ros2 bag reindex` rebuilds the metadata of a bag whose recorder died.

The closed splits are listed in metadata.yaml already.  A merge the kill interrupted is
finished or undone (writer.settle_merge).  A closed split moved in but not yet listed,
then what the open split (in `.pending/`) had written out, its complete MCAP chunks, are
each made a closed file in place (storage.UnfinishedMcap: cut after the last whole chunk,
the summary appended; no copy, so the space needed is the summary's, which the bag's
reserve in `.pending/` holds) and listed; then `.pending/` goes.  An open sqlite3 split
holds nothing committed, and is dropped.  Recovering a bag twice, or a bag closed
cleanly, changes nothing.
"""

import shutil
from dataclasses import dataclass

import yaml

from .writer import METADATA, PENDING_DIR, RESERVE, SplitBag, settle_merge


@dataclass
class Recovered:
    splits: int          # closed splits the bag lists now
    messages: int        # messages of the splits it listed
    first_ns: int        # receive times of the first and last of them (0: none)
    last_ns: int


def recover(path):
    """Salvage the open split of the bag at `path` (a directory with metadata.yaml);
    returns what it did.  Raises FileNotFoundError if `path` is no such bag, ValueError if
    its metadata is unreadable; OSError if a write fails (run it again once there is
    room: every step leaves a bag that opens and a recovery still to do)."""
    if not (path / METADATA).is_file():
        raise FileNotFoundError(f'{path} is not a bag written by vcable_record '
                                f'(no {METADATA})')
    try:
        bag = SplitBag.reopen(path)
    except (yaml.YAMLError, KeyError, TypeError) as error:
        raise ValueError(f'its {METADATA} is not a rosbag2 metadata file ({error})') from None
    settle_merge(path)
    (path / f'{METADATA}.tmp').unlink(missing_ok=True)     # a rewrite killed half-way
    pending = path / PENDING_DIR
    (pending / RESERVE).unlink(missing_ok=True)
    listed = {f['path'] for f in bag.files}
    # A split closed and moved in, not yet listed (killed between the two), before the
    # open split that followed it.
    orphans = sorted(p for p in path.glob('*.mcap') if p.name not in listed)
    adopted = [done for split in orphans + sorted(pending.glob('*.mcap'))
               if (done := bag.adopt(split)) is not None]
    shutil.rmtree(pending)
    return Recovered(len(bag.files), sum(a.count for a in adopted),
                     min((a.first_ns for a in adopted), default=0),
                     max((a.last_ns for a in adopted), default=0))
