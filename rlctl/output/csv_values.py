"""Values as ``metrics.csv`` holds them: what every reader of a row needs to agree on."""


def truthy(value) -> bool:
    """A boolean from a row: a Python bool, or its text as read back from metrics.csv."""
    return value in (True, 1, "1", "True", "true")
