"""Closed-loop execution of plans: a pure per-cycle step plus the runner that owns clock and robot."""
