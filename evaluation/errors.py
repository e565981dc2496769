"""The one exception of the evaluation engine.

Every problem with the user's data is an :class:`InputError` whose message is one line
saying what is wrong and where (file, row/line, column), so a CLI can print it as is and
exit with status 2, and the analysis worker can put it into a failed result.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input data: a missing column, an unreadable value, too few runs, an empty file ..."""

    def __init__(self, message: str, *, source: str = "") -> None:
        self.source = source
        self.detail = message
        super().__init__(f"{source}: {message}" if source else message)
