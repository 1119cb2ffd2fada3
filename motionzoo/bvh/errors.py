"""The one exception family raised for malformed BVH input."""
from __future__ import annotations

__all__ = ["BVHError"]


class BVHError(ValueError):
    """A BVH file is malformed.

    The message names the file, the line (and column or value where that helps), what was
    expected and what was found. Being a ``ValueError``, existing ``except ValueError``
    handlers keep working.

    Example:
        >>> try:
        ...     raise BVHError("walk.bvh: line 3: expected '{', found 'OFFSET'")
        ... except ValueError as err:
        ...     print(err)
        walk.bvh: line 3: expected '{', found 'OFFSET'
    """
