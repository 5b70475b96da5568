"""``LocalExecutor``: the serial loop, every task in this process; no Dask needed."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

__all__ = ["LocalExecutor"]


class LocalExecutor:
    """The serial loop: every item in this process, one after another."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return "this process (serial loop)"

    def as_completed(self, fn, items: Sequence, *args, priorities=None) -> Iterator[tuple[int, object]]:
        for position, item in enumerate(items):
            yield position, fn(item, *args)

    def map(self, fn, items: Sequence, *args) -> list:
        return [fn(item, *args) for item in items]
