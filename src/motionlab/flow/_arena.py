"""Scratch arrays by name, carved out of a few large blocks, for solvers that warp again and again.

One call of the robust Horn-Schunck at 640x480 uses about a hundred arrays of 1.2 MB. Made one by
one, each fresh array is fresh memory, which the kernel maps page by page on first touch, 4 kB per
page fault: tens of thousands of faults per call. NumPy asks for huge pages for arrays above 4 MB,
so where transparent huge pages are enabled ("madvise" or "always") the same memory carved out of
blocks of 32 MB faults in 2 MB at a time; and a pyramid level that :meth:`Arena.reset` s the arena
reuses the memory of the level before it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Arena"]


class Arena:
    """Named arrays handed out from large blocks; :meth:`reset` hands the same memory out again."""

    BLOCK_BYTES = 32 << 20
    ALIGNMENT = 64

    def __init__(self):
        self._blocks: list[np.ndarray] = []
        self._arrays: dict = {}
        self._block = self._offset = 0

    def __call__(self, *name, shape, dtype=np.float32) -> np.ndarray:
        """The array called ``name`` of ``shape`` and ``dtype``: made on the first call, the same array after.

        Its values are whatever the memory held (as ``np.empty``).
        """
        key = (name, shape, dtype)
        array = self._arrays.get(key)
        if array is None:
            array = self._arrays[key] = self._carve(tuple(int(n) for n in shape), np.dtype(dtype))
        return array

    def reset(self) -> None:
        """Forget every array handed out; their memory is handed out again. Earlier arrays must be dead."""
        self._arrays.clear()
        self._block = self._offset = 0

    def _carve(self, shape, dtype) -> np.ndarray:
        nbytes = math.prod(shape) * dtype.itemsize
        size = -(-nbytes // self.ALIGNMENT) * self.ALIGNMENT
        while True:
            if self._block == len(self._blocks):
                self._blocks.append(np.empty(max(self.BLOCK_BYTES, size), np.uint8))
                self._offset = 0
            block = self._blocks[self._block]
            if self._offset + size <= block.size:
                start, self._offset = self._offset, self._offset + size
                return block[start:start + nbytes].view(dtype).reshape(shape)
            self._block, self._offset = self._block + 1, 0
