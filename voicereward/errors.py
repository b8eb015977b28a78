"""Error types shared by every module.

:class:`UserError` is for problems the user can fix (a missing file, a bad option, bad audio);
its message says what was wrong and what to do. The CLI prints it without a traceback.
"""


class UserError(Exception):
    """A problem with the user's input or setup; the message tells how to fix it."""
