"""Which topics a recorder or a bridge takes: a list, regexes to include and to exclude (pure)."""

from __future__ import annotations

from dataclasses import dataclass
import re
from typing import Iterable

from sphere_common.errors import ParameterError
from sphere_log.playback import absolute_topic


@dataclass(frozen=True)
class TopicFilter:
    """Select topics by name.

    A topic is taken when it does not match ``exclude`` and either matches ``include`` or is in
    ``wanted``; with neither a list nor ``include``, every topic is taken.
    """

    wanted: frozenset[str]
    include: re.Pattern | None
    exclude: re.Pattern | None

    @classmethod
    def from_values(cls, topics: Iterable[str], include: str, exclude: str) -> 'TopicFilter':
        """Build from parameter values; a regex that does not compile is a ParameterError."""
        def compiled(name: str, text: str) -> re.Pattern | None:
            if not text:
                return None
            try:
                return re.compile(text)
            except re.error as exc:
                raise ParameterError(f'{name} {text!r} is not a regular expression: {exc}') \
                    from exc
        return cls(frozenset(absolute_topic(t) for t in topics),
                   compiled('include_regex', include), compiled('exclude_regex', exclude))

    def selected(self, name: str) -> bool:
        """Whether topic ``name`` (absolute) is taken."""
        if self.exclude is not None and self.exclude.search(name):
            return False
        if self.include is not None and self.include.search(name):
            return True
        if self.wanted:
            return name in self.wanted
        return self.include is None
