"""`Closing`: the context-manager half of everything hil opens and closes.

A class that holds something to release (a transport, a publisher, a log reader)
writes its own ``close`` and inherits the rest: ``with`` hands back the object and
closes it on the way out, also on an error; ``closed`` says whether it was closed;
``_check_open`` raises the class's own error once it is. Classes whose ``__enter__``
does more than return themselves (opening a file, starting a recorder) do not use it.
"""

from __future__ import annotations

from types import TracebackType
from typing import Self

__all__ = ["Closing"]


class Closing:
    """Mixin: ``with obj:`` closes ``obj``, and a closed one refuses further use.

    A subclass defines `close` (which sets ``_closed``, or overrides `closed` where
    its own state says it) and, if it calls `_check_open`, `_closed_error`.
    """

    _closed: bool = False

    @property
    def closed(self) -> bool:
        """Whether `close` was called."""
        return self._closed

    def close(self) -> None:
        """Release what the object holds. Idempotent."""
        raise NotImplementedError

    def _closed_error(self) -> Exception:
        """The error a use after `close` raises (the class's own closed error)."""
        return RuntimeError(f"{type(self).__name__} is closed")

    def _check_open(self) -> None:
        """Raise `_closed_error` if closed."""
        if self.closed:
            raise self._closed_error()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
