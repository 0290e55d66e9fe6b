"""The one error bag I/O raises: its message says what is wrong in one line."""


class BagError(Exception):
    """A bag that cannot be written or read; the message says why in one line."""
