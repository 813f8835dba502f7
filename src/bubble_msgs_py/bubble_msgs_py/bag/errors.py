"""The one error type of the bag tools."""


class BagError(Exception):
    """A bag that cannot be written or read; the text names the file and what is wrong."""
