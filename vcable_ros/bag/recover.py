"""Recover the bag of a recorder that was killed (`vcable_record --recover BAG`), as
`ros2 bag reindex` rebuilds the metadata of a bag whose recorder died.

The closed splits are listed in metadata.yaml already.  What the open split (in
`.pending/`) had written out, its complete MCAP chunks (storage.salvage), is written
into a closed split of its own name and listed too, as is a closed split not yet listed;
then `.pending/` goes.  An open
sqlite3 split holds nothing committed, and is dropped.  Recovering a bag twice, or a bag
closed cleanly, changes nothing.
"""

import shutil
from dataclasses import dataclass

import yaml
from rosbags.rosbag2.metadata import parse_qos

from .storage import salvage
from .writer import METADATA, PENDING_DIR, SplitBag


@dataclass
class Recovered:
    splits: int          # closed splits the bag lists now
    messages: int        # messages salvaged from the open split
    first_ns: int        # receive times of the first and last of them (0: none)
    last_ns: int


def recover(path):
    """Salvage the open split of the bag at `path` (a directory with metadata.yaml);
    returns what it did.  Raises FileNotFoundError if `path` is no such bag, ValueError if
    its metadata is unreadable."""
    if not (path / METADATA).is_file():
        raise FileNotFoundError(f'{path} is not a bag written by vcable_record '
                                f'(no {METADATA})')
    pending = path / PENDING_DIR
    had_pending = pending.is_dir()
    try:
        bag = SplitBag.reopen(path)
    except (yaml.YAMLError, KeyError, TypeError) as error:
        raise ValueError(f'its {METADATA} is not a rosbag2 metadata file ({error})') from None
    # A split closed and moved in, not yet listed (killed between the two): salvaged too.
    listed = {f['path'] for f in bag.files}
    for orphan in path.glob('*.mcap'):
        if orphan.name not in listed:
            orphan.rename(pending / orphan.name)
            had_pending = True
    times = []
    for source in sorted(pending.glob('*.mcap')) if had_pending else ():
        # Moved aside: the recovered split is written under the same name.
        aside = source.rename(source.with_name(f'{source.name}.crashed'))
        bag.name_next(source.stem)
        for topic, msgtype, qos, received_ns, sent_ns, data in salvage(aside):
            if topic not in bag.topics:
                bag.add_topic(topic, msgtype, parse_qos(qos))
            bag.write(topic, received_ns, sent_ns, data)
            times.append(received_ns)
        bag.rotate()
    shutil.rmtree(pending)
    return Recovered(len(bag.files), len(times), min(times, default=0), max(times, default=0))
