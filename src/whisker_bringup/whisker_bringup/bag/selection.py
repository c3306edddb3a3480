"""Which topics a recorder or player handles: a name list, a regex, an exclusion regex.

With neither names nor a regex every topic is selected. Names are matched exactly (after the
caller has expanded relative names); regexes with ``re.search``. Hidden topics (a name token
starting with ``_``) are selected by an explicit name only, unless ``include_hidden``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field


def is_hidden(topic: str) -> bool:
    """A topic with a name token starting with ``_`` (hidden by ROS convention)."""
    return any(token.startswith('_') for token in topic.split('/'))


@dataclass
class TopicSelection:
    names: frozenset[str] = field(default_factory=frozenset)
    regex: re.Pattern[str] | None = None
    exclude: re.Pattern[str] | None = None
    include_hidden: bool = False

    @classmethod
    def from_parameters(
        cls,
        names: Iterable[str],
        regex: str,
        exclude_regex: str,
        *,
        include_hidden: bool = False,
    ) -> TopicSelection:
        """Build from parameter values (empty strings in ``names`` ignored); ValueError names a bad regex."""
        compiled = []
        for param, text in (('regex', regex), ('exclude_regex', exclude_regex)):
            try:
                compiled.append(re.compile(text) if text else None)
            except re.error as exc:
                raise ValueError(f'parameter {param} is not a valid regular expression ({exc}): {text!r}') from exc
        return cls(frozenset(n for n in names if n), compiled[0], compiled[1], include_hidden)

    @property
    def everything(self) -> bool:
        return not self.names and self.regex is None

    def __call__(self, topic: str) -> bool:
        if self.exclude is not None and self.exclude.search(topic):
            return False
        if topic in self.names:
            return True
        if is_hidden(topic) and not self.include_hidden:
            return False
        return self.everything or bool(self.regex is not None and self.regex.search(topic))

    def describe(self) -> str:
        if self.everything:
            what = 'all topics'
        else:
            what = ', '.join([*sorted(self.names), *([f'/{self.regex.pattern}/'] if self.regex else [])])
        return what + (f' except /{self.exclude.pattern}/' if self.exclude else '')
