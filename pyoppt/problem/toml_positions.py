"""Where each key of a TOML text is defined: the line of every key path.

tomllib parses TOML exactly but keeps no positions, and neither does any maintained library
that fits a light core: tomlkit keeps the layout for rewriting but exposes no line numbers, and
tree-sitter-toml has positions at the cost of two compiled dependencies (and a grammar that
accepts what tomllib rejects). So tomllib stays the parser and this scanner, run only on text
tomllib accepted, finds the lines. Problem files and experiment files both use it.
"""

from __future__ import annotations

import bisect
import re
import tomllib

from pyoppt.problem.keys import BARE_KEY, KeyPath


class KeyLineScanner:
    """Maps each key path of a TOML text to the line defining it.

    Only run on text tomllib accepted, so it can be lenient: it understands table headers,
    arrays of tables and their sub-tables, dotted and quoted keys, inline tables, arrays (each
    element gets its own line) and skips the inside of strings, which may span lines.
    """

    _SCALAR = re.compile(r"[^,\]}\n#]*")

    def __init__(self, text: str) -> None:
        self.s, self.i = text, 0
        self.newlines = [m.start() for m in re.finditer("\n", text)]
        self.lines: dict[KeyPath, int] = {}
        self._aot: dict[KeyPath, int] = {}  # array-of-tables path -> last index

    def scan(self) -> dict[KeyPath, int]:
        try:
            self._document()
        except (IndexError, ValueError, tomllib.TOMLDecodeError):
            pass  # keep what was found; lines are a help, not a requirement
        return self.lines

    def _line(self) -> int:
        return bisect.bisect_left(self.newlines, self.i) + 1

    def _record(self, path: KeyPath, line: int) -> None:
        self.lines[path] = line
        for n in range(1, len(path)):  # implicitly created parent tables
            self.lines.setdefault(path[:n], line)

    def _skip(self, newlines: bool = True) -> None:
        s = self.s
        while self.i < len(s):
            c = s[self.i]
            if c in " \t" or (newlines and c in "\r\n"):
                self.i += 1
            elif c == "#" and newlines:
                end = s.find("\n", self.i)
                self.i = len(s) if end < 0 else end
            else:
                return

    def _document(self) -> None:
        table: KeyPath = ()
        while True:
            self._skip()
            if self.i >= len(self.s):
                return
            line = self._line()
            if self.s.startswith("[[", self.i):
                self.i += 2
                key = self._in_arrays(self._key(), last=False)
                self.i += 2  # "]]"
                index = self._aot.get(key, -1) + 1
                self._aot[key] = index
                self.lines.setdefault(key, line)
                table = key + (index,)
                self._record(table, line)
            elif self.s[self.i] == "[":
                self.i += 1
                table = self._in_arrays(self._key(), last=True)
                self.i += 1  # "]"
                self._record(table, line)
            else:
                path = table + self._key()
                self.i += 1  # "="
                self._record(path, line)
                self._value(path)

    def _in_arrays(self, key: KeyPath, last: bool) -> KeyPath:
        """``key`` as a path into the document: a header's part that names an array of tables
        means its latest element (``[part.grid]`` after a ``[[part]]`` is ``part[i].grid``).
        ``last``: whether the final part may be such an array too (a ``[[...]]`` header adds
        an element to its final part instead)."""
        out: KeyPath = ()
        for n, part in enumerate(key, 1):
            out += (part,)
            if (n < len(key) or last) and out in self._aot:
                out += (self._aot[out],)
        return out

    def _key(self) -> KeyPath:
        parts: list[str] = []
        s = self.s
        while True:
            self._skip(newlines=False)
            start = self.i
            if s[self.i] == '"':
                self._basic_string()
                parts.append(tomllib.loads("k = " + s[start : self.i])["k"])
            elif s[self.i] == "'":
                end = s.index("'", self.i + 1)
                parts.append(s[self.i + 1 : end])
                self.i = end + 1
            else:
                m = BARE_KEY.match(s, self.i)
                if not m:
                    raise ValueError("not a key")
                parts.append(m.group())
                self.i = m.end()
            self._skip(newlines=False)
            if s[self.i] != ".":
                return tuple(parts)
            self.i += 1

    def _basic_string(self) -> None:
        s, i = self.s, self.i + 1
        while s[i] != '"':
            i += 2 if s[i] == "\\" else 1
        self.i = i + 1

    def _value(self, path: KeyPath) -> None:
        self._skip(newlines=False)
        s = self.s
        for quote in ('"""', "'''"):
            if s.startswith(quote, self.i):
                i = self.i + 3
                while not s.startswith(quote, i):
                    i += 2 if (quote == '"""' and s[i] == "\\") else 1
                i += 3
                while i < len(s) and s[i] == quote[0]:  # up to two quotes may end the content
                    i += 1
                self.i = i
                return
        c = s[self.i]
        if c == '"':
            self._basic_string()
        elif c == "'":
            self.i = s.index("'", self.i + 1) + 1
        elif c == "[":
            self.i += 1
            index = 0
            while True:
                self._skip()
                if s[self.i] == "]":
                    self.i += 1
                    return
                self._record(path + (index,), self._line())
                self._value(path + (index,))
                index += 1
                self._skip()
                if s[self.i] == ",":
                    self.i += 1
        elif c == "{":
            self.i += 1
            while True:
                self._skip(newlines=False)
                if s[self.i] == "}":
                    self.i += 1
                    return
                line = self._line()
                key = path + self._key()
                self.i += 1  # "="
                self._record(key, line)
                self._value(key)
                self._skip(newlines=False)
                if s[self.i] == ",":
                    self.i += 1
        else:  # number, bool, date: up to the next delimiter
            m = self._SCALAR.match(s, self.i)
            self.i = m.end() if m else len(s)


def key_lines(text: str) -> dict[KeyPath, int]:
    """Line numbers (from 1) of every key path defined in a TOML text."""
    return KeyLineScanner(text).scan()
