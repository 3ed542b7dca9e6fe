"""One argument name per meaning (docs/glossary.md), checked over every public signature."""

from __future__ import annotations

import importlib
import inspect
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import bayes_featsel as bfs

#: The public modules whose ``__all__`` the walk reads.
PUBLIC = [
    "bayes_featsel",
    "bayes_featsel.counts",
    "bayes_featsel.priors",
    "bayes_featsel.entropy",
    "bayes_featsel.selection",
    "bayes_featsel.pooled",
    "bayes_featsel.online",
    "bayes_featsel.multitask",
    "bayes_featsel.collect",
    "bayes_featsel.rl",
    "bayes_featsel.domains",
    "bayes_featsel.domains.factory",
]

#: name -> a pattern its numpydoc entry (type and description) must match.
GLOSSARY = {
    "counts": r"α|[Cc]ounts to add into",
    "prior": r"α⁰",
    "theta": r"θ",
    "theta_prior": r"α⁰",
    "seed": r"int.*Generator|Generator.*int|[Rr]andomness",
    "method": r"[Ii]mportance method|plugin|posterior",
    "model": r"[Pp]osterior model|context",
    "rule": r"mean.*evidence|[Ss]election rule",
    "score": r"evidence|predictive",
    "base": r"[Ll]ogarithm base",
    "draws": r"[Nn]umber of posterior draws|posterior draws|[Dd]raws",
    "task_states": r"[Tt]ask label|[Pp]er-task states",
    "states": r'"all".*"visited"|all.*visited',
}

#: A meaning -> the one name that may carry it (a description that says it, under another
#: name, is the same idea under two names).
MEANINGS = {
    r"[Hh]yperprior α⁰": {"prior", "theta_prior"},
    r"^θ table|^θ_φ\(s\) per state|^A θ table": {"theta"},
}


def _public() -> Iterator[tuple[str, object]]:
    seen = set()
    for module_name in PUBLIC:
        module = importlib.import_module(module_name)
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if id(obj) in seen or not callable(obj):
                continue
            seen.add(id(obj))
            yield name, obj
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if not attr.startswith("_") and inspect.isfunction(member):
                        yield f"{name}.{attr}", getattr(obj, attr)


def _documented() -> Iterator[tuple[str, str, str, str]]:
    """(qualified name, parameter, its numpydoc type, its description) for every parameter."""
    for qual, obj in _public():
        try:
            params = inspect.signature(obj).parameters
        except (TypeError, ValueError):
            continue
        if not obj.__doc__:
            continue
        doc = ClassDoc(obj) if inspect.isclass(obj) else FunctionDoc(obj)
        entries = {p.name: (p.type, " ".join(p.desc)) for p in doc["Parameters"]}
        for name in params:
            if name in ("self", "cls") or name not in entries:
                continue
            yield qual, name, *entries[name]


def test_the_walk_sees_the_api():
    found = {(q, n) for q, n, _, _ in _documented()}
    for must in [
        ("feature_importance", "prior"), ("q_learning", "theta"), ("select_features", "rule"),
        ("OnlineFeatureSelector", "theta_prior"), ("search_features", "task_states"),
        ("run_online", "states"), ("sample_task", "seed"),
    ]:  # fmt: skip
        assert must in found, must


@pytest.mark.parametrize("name", sorted(GLOSSARY))
def test_a_glossary_name_has_its_one_meaning(name):
    wrong = [
        (qual, f"{kind} {desc}"[:120])
        for qual, param, kind, desc in _documented()
        if param == name and not re.search(GLOSSARY[name], f"{kind} {desc}")
    ]
    assert not wrong, f"{name!r} used with another meaning: {wrong}"


@pytest.mark.parametrize("meaning", sorted(MEANINGS))
def test_a_meaning_has_its_one_name(meaning):
    names = MEANINGS[meaning]
    wrong = [
        (qual, param)
        for qual, param, _, desc in _documented()
        if re.search(meaning, desc) and param not in names
    ]
    assert not wrong, f"{meaning!r} is {sorted(names)}, not: {wrong}"


def test_the_randomness_is_always_seed():
    other = [
        (qual, param)
        for qual, param, kind, desc in _documented()
        if param in ("rng", "random_state", "generator") and "Generator" in f"{kind} {desc}"
    ]
    assert not other, f"randomness goes by seed=, not: {other}"


def test_the_glossary_page_lists_every_checked_name():
    page = (Path(__file__).parents[1] / "docs" / "glossary.md").read_text()
    listed = set(re.findall(r"^\| `(\w+)` \|", page, flags=re.M))
    assert set(GLOSSARY) <= listed, sorted(set(GLOSSARY) - listed)
    assert bfs.__version__ == "0.2.0"
