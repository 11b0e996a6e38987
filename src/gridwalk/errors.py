"""Bad input (UserError: the CLI prints `error: <message>`, exit 2) and notes (Note: `note: <message>`)."""


class UserError(Exception):
    """Bad input from the user (map, config, flags, files, profile): a one-line, precise message."""


class Note(UserWarning):
    """Something the user should know that is not an error (an old file migrated); the CLI prints `note: ...`
    on stderr. Raise it with warnings.warn, so library callers can filter it as any warning."""
