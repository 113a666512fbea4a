"""How a campaign folder's problems are reported: :class:`CampaignError` and its collector.

Every problem is one line ``<file>[ line <n>]: <what is wrong>``, the file relative to the
campaign folder, so that the person who measured can fix the file without reading the code.
:class:`_Problems` collects them, so that one run reports all of them, not only the first.
"""

from __future__ import annotations

from collections.abc import Iterable

from calib.messages import clean

_MAX_PROBLEMS = 20  # enough to fix a file in one go, short enough to read
_KEPT_PROBLEMS = 1000  # problems kept (the rest only counted): a file bad on every row stays small


class CampaignError(ValueError):
    """A campaign folder that does not follow docs/CAMPAIGN.md.

    The message has one line per problem, each ``<file>[ line <n>]: <what is wrong>``.

    Attributes
    ----------
    problems : list of str
        The problem lines of the message.
    file : str or None
        File (relative to the campaign folder) of the first problem.
    line : int or None
        1-based physical line of the first problem, if it has one.
    more : int
        Problems counted but not kept in ``problems`` (beyond the first thousand).

    Every problem line is passed through :func:`calib.messages.clean` (control characters
    escaped, length capped), so the message is safe to print whatever the files held.
    """

    def __init__(
        self, problems: str | Iterable[str], *, file: str | None = None, line: int | None = None, more: int = 0
    ):
        problems = [problems] if isinstance(problems, str) else list(problems)
        self.problems = [clean(p, newlines=False) for p in problems]
        self.file = file
        self.line = line
        self.more = more
        shown = self.problems[:_MAX_PROBLEMS]
        hidden = len(self.problems) + more - len(shown)
        if hidden > 0:
            shown.append(f"… and {hidden} more problems")
        super().__init__("\n".join(shown))


def _where(file: str, line: int | None = None) -> str:
    return file if line is None else f"{file} line {line}"


def _a(word: str) -> str:
    """``word`` with its indefinite article ("an iso", "a tool"), for the session kinds."""
    return f"{'an' if word[:1] in tuple('aeiou') else 'a'} {word}"


class _Problems:
    """Collects problems so that one run reports all of them, not only the first."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.more = 0  # problems beyond _KEPT_PROBLEMS, counted only
        self.first: tuple[str | None, int | None] = (None, None)

    def add(self, file: str, line: int | None, text: str) -> None:
        if not self.messages:
            self.first = (file, line)
        if len(self.messages) < _KEPT_PROBLEMS:
            self.messages.append(f"{_where(file, line)}: {text}")
        else:
            self.more += 1

    def extend(self, error: CampaignError) -> None:
        if not self.messages:
            self.first = (error.file, error.line)
        room = max(_KEPT_PROBLEMS - len(self.messages), 0)
        self.messages.extend(error.problems[:room])
        self.more += error.more + max(len(error.problems) - room, 0)

    def error(self) -> CampaignError:
        """The problems collected so far, as one error."""
        return CampaignError(self.messages, file=self.first[0], line=self.first[1], more=self.more)

    def raise_if_any(self) -> None:
        if self.messages:
            raise self.error()


def _reason(exc: OSError) -> str:
    return "permission denied" if isinstance(exc, PermissionError) else (exc.strerror or type(exc).__name__)
