"""The closed-loop δ rule: fewest collisions, then most successes, then the smallest δ, pooled over sets."""

import pytest

from orncbf.evaluation.margin_choice import choose_margin


def row(margin, set_name, runs, collisions, successes, filter_name="orn"):
    return {
        "margin": margin,
        "set": set_name,
        "filter": filter_name,
        "runs": runs,
        "collision": {"count": collisions, "rate": collisions / runs},
        "success": {"count": successes, "rate": successes / runs},
    }


def test_fewest_collisions_win_over_more_successes():
    rows = [row(0.0, "a", 10, 2, 8), row(0.1, "a", 10, 1, 6), row(0.2, "a", 10, 1, 5)]
    assert choose_margin(rows, "orn") == {"margin": 0.1, "runs": 10, "collisions": 1, "successes": 6}


def test_equal_safety_takes_the_most_successes_then_the_smallest_margin():
    rows = [row(0.3, "a", 10, 0, 7), row(0.2, "a", 10, 0, 9), row(0.1, "a", 10, 0, 9), row(0.0, "a", 10, 1, 9)]
    assert choose_margin(rows, "orn")["margin"] == 0.1


def test_sets_are_pooled_and_other_filters_ignored():
    # per set the choices disagree (a: 0.0 is safe, b: 0.1 is); pooled, 0.1 has fewer collisions
    rows = [
        row(0.0, "a", 10, 0, 10), row(0.0, "b", 10, 3, 7),
        row(0.1, "a", 10, 1, 9), row(0.1, "b", 10, 0, 10),
        row(0.0, "a", 10, 0, 10, filter_name="on"), row(0.1, "a", 10, 5, 5, filter_name="on"),
    ]  # fmt: skip
    assert choose_margin(rows, "orn") == {"margin": 0.1, "runs": 20, "collisions": 1, "successes": 19}
    assert choose_margin(rows, "on")["margin"] == 0.0


def test_a_filter_without_runs_is_an_error():
    with pytest.raises(ValueError, match="no runs of filter 'on'"):
        choose_margin([row(0.0, "a", 10, 0, 10)], "on")
