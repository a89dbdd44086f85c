"""A tiny document model that both report templates (HTML and Markdown) render.

The report's content is built once, as sections of blocks holding only strings; the
templates choose the markup. That keeps the two formats saying the same thing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class Cell:
    text: str
    css: str = ""


@dataclass(frozen=True)
class Block:
    kind: str  # para | note | pre | figure | table | math (text: LaTeX, src: MathML markup)
    text: str = ""
    src: str = ""
    caption: str = ""
    headers: list[str] = field(default_factory=list)
    rows: list[list[Cell]] = field(default_factory=list)


@dataclass
class Section:
    title: str
    anchor: str
    blocks: list[Block] = field(default_factory=list)

    def para(self, text: str) -> None:
        self.blocks.append(Block("para", text=text))

    def note(self, text: str) -> None:
        self.blocks.append(Block("note", text=text))

    def pre(self, text: str) -> None:
        self.blocks.append(Block("pre", text=text))

    def math(self, latex: str, mathml: str) -> None:
        """A displayed equation: MathML for the HTML report, LaTeX for the Markdown one.
        Both are printed by sympy from rftc's own expressions, never from user text."""
        self.blocks.append(Block("math", text=latex, src=mathml))

    def figure(self, src: str, caption: str) -> None:
        self.blocks.append(Block("figure", src=src, caption=caption))

    def table(self, headers: list[str], rows: list[list[object]], caption: str = "") -> None:
        cells = [[c if isinstance(c, Cell) else Cell(str(c)) for c in row] for row in rows]
        self.blocks.append(Block("table", headers=headers, rows=cells, caption=caption))


def verdict(ok: bool, yes: str = "pass", no: str = "FAIL") -> Cell:
    return Cell(yes if ok else no, "pass" if ok else "fail")


def as_context(sections: list[Section]) -> list[dict]:
    return [asdict(s) for s in sections]
