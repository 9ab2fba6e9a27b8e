"""The one exception type for errors a user can cause and fix."""


class DspError(Exception):
    """A problem the user can fix; the message says what is wrong and what to do.

    The CLI prints it on one line without a traceback and exits non-zero.
    """
