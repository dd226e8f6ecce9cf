"""The commands the documentation shows: fenced code blocks of README.md and msg_docs/*.md.

A command is a line of a ``bash``/``sh``/untagged block (backslash continuations joined, a trailing
``# comment`` removed, ``a && b`` split into its parts) whose first word is ``dpm-ros``, a node
executable, ``ros2``, ``colcon`` or ``make``.  ``python`` blocks are returned separately.
Used by ``test_documented_commands.py``; no ROS, no dpm_ros imports.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

NODES = ("vehicle_simulator", "pi_controller", "dpm_estimator", "smppi_controller", "bag_recorder",
         "bag_player", "maneuver_driver", "profile_driver")
PROGRAMS = ("dpm-ros", "ros2", "colcon", "make", *NODES)
SHELL_TAGS = ("", "bash", "sh", "shell", "console")
_FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)")


@dataclass(frozen=True)
class DocCommand:
    doc: str          # path relative to the repository root, e.g. "README.md"
    line: int         # 1-based line of the command's first line
    text: str         # the command, continuations joined, comment stripped, whitespace normalised

    @property
    def argv(self) -> list[str]:
        return shlex.split(self.text)

    def __str__(self) -> str:
        return f"{self.doc}:{self.line}: `{self.text}`"


@dataclass(frozen=True)
class DocSnippet:
    doc: str
    line: int
    lang: str
    code: str


def documentation_files(root: Path = ROOT) -> list[Path]:
    return [root / "README.md", *sorted((root / "msg_docs").glob("*.md"))]


def fenced_blocks(text: str) -> list[tuple[int, str, list[str]]]:
    """(line of the first content line, language tag, content lines) of each fenced block."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang, start = m.group(2), m.group(3).lower(), i + 1
        j = start
        while j < len(lines) and not lines[j].strip().startswith(fence[0] * len(fence)):
            j += 1
        out.append((start + 1, lang, lines[start:j]))
        i = j + 1
    return out


def strip_comment(line: str) -> str:
    """``line`` without a trailing shell comment (a ``#`` at a word start outside quotes)."""
    quote = None
    for k, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (k == 0 or line[k - 1].isspace()):
            return line[:k].rstrip()
    return line.rstrip()


def split_chain(line: str) -> list[str]:
    """``a && b ; c`` -> [a, b, c] (outside quotes)."""
    parts, cur, quote, k = [], [], None, 0
    while k < len(line):
        ch = line[k]
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif line.startswith("&&", k) or line.startswith("||", k) or ch == ";":
            parts.append("".join(cur))
            cur = []
            k += 1 if ch == ";" else 2
            continue
        cur.append(ch)
        k += 1
    parts.append("".join(cur))
    return [" ".join(p.split()) for p in parts if p.strip()]


def block_commands(doc: str, first_line: int, lines: list[str]) -> list[DocCommand]:
    out, k = [], 0
    while k < len(lines):
        start, text = first_line + k, strip_comment(lines[k])
        while text.endswith("\\") and k + 1 < len(lines):
            k += 1
            text = text[:-1].rstrip() + " " + strip_comment(lines[k]).strip()
        k += 1
        for part in split_chain(text):
            if part.split()[0] in PROGRAMS:
                out.append(DocCommand(doc, start, part))
    return out


def documented(root: Path = ROOT) -> tuple[list[DocCommand], list[DocSnippet]]:
    """Every command and python snippet of the documentation, in file order."""
    commands, snippets = [], []
    for path in documentation_files(root):
        doc = str(path.relative_to(root))
        for first, lang, lines in fenced_blocks(path.read_text()):
            if lang in SHELL_TAGS:
                commands += block_commands(doc, first, lines)
            elif lang == "python":
                snippets.append(DocSnippet(doc, first, lang, "\n".join(lines) + "\n"))
    return commands, snippets


def flags(argv: list[str]) -> list[str]:
    """Option words of an argv (``--x``, ``-p``), in order."""
    return [a for a in argv if re.match(r"^--?[A-Za-z]", a)]
