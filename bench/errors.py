"""Errors that the CLI reports as one line, without a traceback."""

from __future__ import annotations


class BenchError(Exception):
    """A user-facing problem: bad input, bad config, missing backend."""


class MeshError(BenchError):
    """A mesh file that cannot become a benchmark object."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
