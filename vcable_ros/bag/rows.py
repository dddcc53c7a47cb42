"""Columns of rows carried from window to window by the validator and its checks."""

import numpy as np

INT64_MIN, INT64_MAX = np.iinfo(np.int64).min, np.iinfo(np.int64).max


class Rows:
    """Named columns of equal length: appended at the back, cut off at the front."""

    def __init__(self):
        self.cols = None

    def __len__(self):
        return 0 if self.cols is None else len(next(iter(self.cols.values())))

    def add(self, **cols):
        if self.cols is None or not len(self):
            self.cols = cols
        elif len(next(iter(cols.values()))):
            self.cols = {k: np.concatenate((v, cols[k])) for k, v in self.cols.items()}

    def take(self, n):
        """The first n rows, removed."""
        if self.cols is None:
            return {}
        head = {k: v[:n] for k, v in self.cols.items()}
        self.cols = {k: v[n:] for k, v in self.cols.items()}
        return head

    def until(self, column, limit):
        """How many leading rows have `column` < limit."""
        if not len(self):
            return 0
        later = np.flatnonzero(self.cols[column] >= limit)
        return int(later[0]) if len(later) else len(self)
