"""The one error type users see: a bad input, named by field, value and allowed range."""
from __future__ import annotations


class InputError(ValueError):
    """Bad user input. Its message is one line: field, value, what is allowed."""

    def __init__(self, field: str, value: object, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}: {value!r} is not allowed; expected {allowed}")

    def __reduce__(self):
        # raised in a worker process it must cross back to the parent: the default pickling calls
        # __init__ with the one message argument, and the pool then breaks instead of reporting it
        return type(self), (self.field, self.value, self.allowed)


class SolverError(RuntimeError):
    """The solver left its valid domain (a state outside the property table, a NaN)."""
