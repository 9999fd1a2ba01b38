"""sarl's defaults against the paper's Tables 1 and 2: every difference is a listed deviation."""

from __future__ import annotations

from sarl_cli import paper


def test_every_default_that_departs_from_the_paper_is_listed():
    assert paper.undeclared_deviations() == []
    assert paper.default_settings()["repr.patience"] == 5  # the one listed setting departure


def test_a_default_changed_without_a_listed_deviation_fails(monkeypatch):
    monkeypatch.setitem(paper.PAPER_SETTINGS, "policy.lr", 1e-3)  # as if the default moved
    assert paper.undeclared_deviations() == ["policy.lr"]
    monkeypatch.setitem(paper.PAPER_SETTINGS, "repr.patience", 5)  # a deviation gone stale
    assert paper.undeclared_deviations() == ["policy.lr", "stale: repr.patience"]


def test_the_paper_settings_name_real_fields():
    defaults = paper.default_settings()
    assert set(defaults) == set(paper.PAPER_SETTINGS)
    assert all(isinstance(d.what, str) and d.why for d in paper.DEVIATIONS.values())
