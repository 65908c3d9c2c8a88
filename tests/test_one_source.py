"""Each piece of the core's physics is written once: a second copy of the twist coefficients,
of the elliptic closed form or of the quaternion rule fails here.

Read from the sources (the ast of every module of ctr_model), not by importing them.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from conftest import ROOT

CORE = ROOT / 'ctr_model' / 'ctr_model'
MODULES = sorted(CORE.rglob('*.py'))
TWIST = CORE / 'mechanics' / 'two_tube' / 'twist.py'
SE3 = CORE / 'mechanics' / 'se3.py'
TUBES = CORE / 'mechanics' / 'tubes.py'
STACK = CORE / 'mechanics' / 'cosserat' / 'stack.py'


def names_used(tree: ast.AST) -> set[str]:
    """Every name and attribute a module reads."""
    out = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    return out | {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}


# what the twist coefficients are made of (the tubes' stiffnesses and transmissions)
TWIST_INPUTS = {'g1', 'g2', 'k1', 'k2', 'kappa1', 'kappa2', 'lt1', 'lt2', 'torsional_stiffness',
                'bending_stiffness', 'transmission_length'}


def computed_assignments(tree: ast.AST, names: set[str]) -> list[int]:
    """Lines where one of ``names`` (a name or an attribute) is assigned arithmetic on the
    twist's inputs."""
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and isinstance(node.value, ast.BinOp) \
                and names_used(node.value) & TWIST_INPUTS:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                name = target.id if isinstance(target, ast.Name) else \
                    target.attr if isinstance(target, ast.Attribute) else None
                if name in names:
                    lines.append(node.lineno)
    return lines


def offenders(check, allowed: set[Path]) -> list[str]:
    out = []
    for path in MODULES:
        if path in allowed:
            continue
        found = check(path, ast.parse(path.read_text()))
        if found:
            out.append(f'{path.relative_to(ROOT)}: {found}')
    return out


def test_the_twist_coefficients_are_computed_once():
    """c and tau (and the torsional stiffnesses they come from) only in twist.twist_coefficients.

    The general family (N tubes, docs/model.md §14) needs each tube's GJ_i, not the two-tube
    c and tau: it reads them in one place, TubeStack.torsional_stiffnesses (cosserat/stack.py);
    no module of it may compute c or tau either.
    """
    def check(path, tree):
        return (computed_assignments(tree, {'c', 'tau', 'big_k', 'tau_slope'})
                or (path != STACK and 'torsional_stiffness' in names_used(tree) and 'torsional_stiffness'))

    wrong = offenders(check, {TWIST, TUBES})
    assert not wrong, wrong


def test_the_elliptic_closed_form_is_written_once():
    """scipy's ellipj, the closed form's elliptic functions, only in twist.py."""
    wrong = offenders(lambda path, tree: 'ellipj' in names_used(tree), {TWIST})
    assert not wrong, wrong


# R(q) written out: 1 - 2 (y y + z z) on the diagonal, 2 (x y - z w) off it
QUATERNION_RULE = re.compile(r'1(\.0)?\s*-\s*2(\.0)?\s*\*\s*\('
                             r'|2(\.0)?\s*\*\s*\(\s*\w+\s*\*\s*\w+\s*[-+]\s*\w+\s*\*\s*\w+\s*\)')


def test_the_quaternion_rule_is_written_once():
    """R(q) only in se3.py (ROTATION_RULE and rotation_of); everything else calls them."""
    wrong = offenders(lambda path, tree: QUATERNION_RULE.findall(path.read_text()) and 'R(q) written out',
                      {SE3})
    assert not wrong, wrong
    assert len(re.findall(r'1 - 2 \* \(', SE3.read_text())) == 3     # rotation_of's diagonal, once


@pytest.mark.parametrize('source, caught', [
    ('c = k1 * k2 * kappa1 * kappa2 / (k1 + k2) * (g1 + g2) / (g1 * g2)\n', 'coefficients'),
    ('from scipy.special import ellipj\nsn = ellipj(x, m)[0]\n', 'ellipj'),
    ('r00 = 1 - 2 * (y * y + z * z)\n', 'quaternion'),
    ('self.tau = (lt2 * g1 + lt1 * g2) / (g1 + g2)\n', 'coefficients'),
])
def test_the_checks_catch_a_second_copy(source, caught):
    tree = ast.parse(source)
    found = {'coefficients': bool(computed_assignments(tree, {'c', 'tau', 'big_k', 'tau_slope'})),
             'ellipj': 'ellipj' in names_used(tree),
             'quaternion': bool(QUATERNION_RULE.findall(source))}
    assert found[caught]
