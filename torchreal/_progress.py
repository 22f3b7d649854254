"""Progress bars for long batches: off by default in the library, tqdm (rate, ETA) when asked."""

from __future__ import annotations

from typing import Any


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(enabled: bool, *, total: int | None = None, desc: str, unit: str = "sim") -> Any:
    """A tqdm bar with rate and ETA when ``enabled``, else an object that ignores updates."""
    if not enabled:
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, unit=unit, desc=desc, smoothing=0.1)
