"""The project's own exceptions and warnings.

Everything a user can get wrong raises a subclass of :class:`QuadmanipInputError`, whose
message is one line naming the field and the fix; the command line turns it into exit 2.
"""

from __future__ import annotations


class QuadmanipInputError(ValueError):
    """Bad input from a user: a scenario, a spec or a command-line argument."""


class ModelError(QuadmanipInputError):
    """A robot spec that no rigid-body system can have."""


class PhysicalConsistencyWarning(UserWarning):
    """A parameter kept for reproducing the paper although no real robot has it."""


class TheoremConditionWarning(UserWarning):
    """Gains that break a stability theorem's conditions (the run still goes ahead)."""


# Characters that would break a one-line message or rewrite the terminal: every control
# character (C0, DEL, C1), the Unicode line and paragraph separators and the bidirectional
# overrides. Line breaks keep the escapes Python uses for them (\n, \r, …).
_NAMED = {"\t": "\\t", "\n": "\\n", "\r": "\\r", "\v": "\\v", "\f": "\\f"}
_ESCAPES = {
    code: _NAMED.get(chr(code), f"\\x{code:02x}") for code in (*range(0x20), *range(0x7F, 0xA0))
}
_ESCAPES.update(
    {
        code: f"\\u{code:04x}"
        for code in (0x2028, 0x2029, *range(0x202A, 0x202F), *range(0x2066, 0x206A))
    }
)


def one_line(text: str) -> str:
    """``text`` with line breaks and other control characters escaped (``\\r`` → ``\\\\r``).

    Every message of a :class:`QuadmanipInputError` goes through it where it quotes what
    the user wrote (a key, a path, a value), so the message stays one printable line.
    """
    return text.translate(_ESCAPES)
