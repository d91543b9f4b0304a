"""app/ uses what the lab returns (``Lab.step``, ``Lab.reading``, ``Lab.retune``, ...), never its
insides: no ``lab.maker``, ``lab.plant`` or the agents behind the lab, no decision maker's or
arbitrator's fields, no learner's fields (its methods are its face), and no state index decoded
by hand (``StateEncoder.cell`` decodes it). Checked on the code, comments and strings left out."""

from __future__ import annotations

import io
import re
import tokenize
from pathlib import Path

import pytest

APP = Path(__file__).resolve().parents[2] / "app"

REACHING_IN = {
    "the lab's decision maker": r"\blab\.maker\b",
    "the lab's plant": r"\blab\.(sim|plant)\b",
    "the lab's agents and bus": r"\blab\.(learning|vision|bus|physical|assistants)\b",
    "a decision maker's insides": r"\bmaker\.\w",
    "an arbitrator's insides": r"\barbitrator\.\w",
    "a learner's fields": r"\blearner\.(tau|config|tables|algorithm|actions|robots|joints|joint_index|steps|can_sweep)\b",
    "a state index decoded by hand": r">>|//\s*2\s*\*\*|%\s*2\s*\*\*|\bbin\(",
}


def code_of(source: str) -> str:
    """``source`` with its comments and string literals blanked out, lines kept."""
    tokens = [
        tok._replace(string='""') if tok.type == tokenize.STRING else tok
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type != tokenize.COMMENT
    ]
    return tokenize.untokenize(tokens)


def reaching_in(source: str, name: str) -> list[str]:
    """``name:line: what`` for each line of ``source`` that reaches into what it should not."""
    found = []
    for number, line in enumerate(code_of(source).splitlines(), 1):
        for what, pattern in REACHING_IN.items():
            if re.search(pattern, line):
                found.append(f"{name}:{number}: {what}")
    return found


def test_app_reaches_into_no_lab_internals():
    found = [hit for path in sorted(APP.rglob("*.py")) for hit in reaching_in(path.read_text(encoding="utf-8"), str(path.relative_to(APP)))]
    assert found == []


@pytest.mark.parametrize(
    "line, what",
    [
        ("tau = runner.lab.maker.learner.tau", "the lab's decision maker"),
        ("world = self.lab.plant.world", "the lab's plant"),
        ("records = lab.learning.records", "the lab's agents and bus"),
        ("maker.arbitrator.rl_probability = 0.5", "a decision maker's insides"),
        ("p = arbitrator.rl_probability", "an arbitrator's insides"),
        ("learner.config = learning", "a learner's fields"),
        ("if learner.algorithm == 'team': pass", "a learner's fields"),
        ("occupied = bin(code).count('1')", "a state index decoded by hand"),
        ("theta = index >> 16", "a state index decoded by hand"),
        ("theta = state // 2**n_sectors", "a state index decoded by hand"),
    ],
)
def test_a_planted_reach_is_found(line, what):
    source = f"def f(runner, lab, maker, learner, arbitrator, code, index, state, n_sectors, learning, self):\n    {line}\n"
    assert f"x.py:2: {what}" in reaching_in(source, "x.py")


def test_faces_comments_and_strings_pass():
    source = 'lab.reading()  # not lab.plant.world\nlab.retune(tau=0.5)\nlearner.q_blocks(blocks)\ntext = "lab.maker.learner.tau"\n'
    assert reaching_in(source, "x.py") == []
