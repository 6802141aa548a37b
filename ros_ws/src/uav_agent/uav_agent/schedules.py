"""Pure schedule functions (CleanRL style)."""


def linear_schedule(start, end, duration, t):
    """Return the value at step ``t`` of a line from ``start`` to ``end`` over ``duration``."""
    if duration <= 0:
        return end
    return start + (end - start) * min(max(t, 0) / duration, 1.0)
