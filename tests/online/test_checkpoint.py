"""The selector file's reader (bayes_featsel.online.checkpoint): what a current-format file
must hold is said when a part of it is missing, without a warning."""

from __future__ import annotations

import warnings

import pytest
from conftest import rewrite

from bayes_featsel import io
from bayes_featsel.datasets import synthetic_policy
from bayes_featsel.online.selector import OnlineFeatureSelector


@pytest.fixture
def selector_file(tmp_path, card):
    sel = OnlineFeatureSelector(method="posterior", draws=10, seed=3)
    for t in range(2):
        sel.partial_fit(*synthetic_policy(300, card, ["x", "z"], ties=0.2, seed=t))
    return sel.save(tmp_path / "sel.nc")


@pytest.mark.parametrize("group", ["task_counts", "history", "counts"])
def test_a_current_file_without_a_group_is_refused_saying_what_it_must_hold(
    selector_file, group
):
    rewrite(selector_file, lambda f: f.__delitem__(f"selector/{group}"), "signed")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused, not loaded with a warning
        with pytest.raises(io.InvalidFileError) as err:
            OnlineFeatureSelector.load(selector_file)
    message = str(err.value)
    assert str(selector_file) in message and f"['{group}'] are missing" in message
    assert "format_version 3 holds the groups ['counts', 'history', 'task_counts']" in message
