"""The errors of the bag tools: each says in one line what is wrong."""


class BagError(Exception):
    """A missing, unreadable, truncated or corrupt bag, or one without the needed topics."""


class UsageError(Exception):
    """A problem with the arguments or the configuration, not with the recorded run."""


def one_line(error):
    """'ValueError: first line of the message' of any exception."""
    text = str(error).strip().splitlines()
    return f'{type(error).__name__}: {text[0] if text else ""}'.rstrip(': ')
