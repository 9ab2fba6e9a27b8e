"""The one exception type for errors a user can cause and fix."""

from dspstudio.advice import Advice


class DspError(Exception):
    """A problem the user can fix; the message says what is wrong and what to do.

    The CLI prints it on one line without a traceback and exits non-zero.
    """

    def __init__(self, message=""):
        """message: text, or an Advice (dspstudio/advice.py) whose actions the TUI says as
        keys; str(error) is the CLI's text either way."""
        super().__init__(str(message))
        self.advice = message if isinstance(message, Advice) else None
