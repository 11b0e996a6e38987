"""The one exception type for bad input. The CLI turns it into `error: <message>` on stderr, exit 2."""


class UserError(Exception):
    """Bad input from the user (map, config, flags, files, profile): a one-line, precise message."""
