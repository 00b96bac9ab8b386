"""Errors cross process boundaries (worker pools) as themselves."""
from __future__ import annotations

import pickle

from arcnav.errors import InputError, NoSolutionError


def test_input_and_no_solution_errors_pickle():
    e = pickle.loads(pickle.dumps(InputError("lib.json", "bad  value\nhere")))
    assert isinstance(e, InputError) and e.one_line() == "lib.json: bad value here"
    n = pickle.loads(pickle.dumps(NoSolutionError("no path")))
    assert isinstance(n, NoSolutionError) and n.reason == "no path"
