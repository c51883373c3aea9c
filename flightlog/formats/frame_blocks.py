"""A DataFrame from column arrays without copying them: what ``pd.DataFrame(dict)`` gives, faster.

``pd.DataFrame({label: array, ...})`` stacks every numeric column into one 2-D block per dtype,
copying all the values. The readers already hold their numeric columns back to back in a few
large arrays (one row of values per column), so :func:`frame_of` hands pandas those as ready
2-D blocks (views) instead; every other column goes through pandas' own inference, one column at
a time, so dtypes and values are exactly those of the dict constructor
(``tests/test_native_kernels.py`` checks it on every real log). Without pandas' block API
(pandas < 3) it is the dict constructor. pandas is imported when the first frame is built.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=1)
def _pandas():
    """(pandas, the block constructor or None, the dtype pandas gives an Index of labels)."""
    import pandas as pd

    try:  # pandas >= 3: a DataFrame from ready blocks, without per-column checks
        from pandas.api.internals import create_dataframe_from_blocks as from_blocks
    except ImportError:  # pragma: no cover - older pandas
        from_blocks = None
    return pd, from_blocks, pd.Index(["time_s"]).dtype


def _root(array: np.ndarray) -> np.ndarray:
    while isinstance(array.base, np.ndarray):
        array = array.base
    return array


def _stackable(array) -> bool:
    return (isinstance(array, np.ndarray) and array.ndim == 1 and array.dtype.kind in "iuf"
            and array.dtype.isnative and array.flags.c_contiguous)


def _runs(arrays: list, n: int) -> list[tuple[list[int], list[np.ndarray]]]:
    """Positions of columns that lie back to back in memory (same dtype and base array)."""
    runs: list[tuple[list[int], list[np.ndarray]]] = []
    for pos, array in enumerate(arrays):
        if not _stackable(array):
            runs.append(([pos], [array]))
            continue
        if runs and _stackable(runs[-1][1][-1]):
            last = runs[-1][1][-1]
            if (last.dtype == array.dtype and _root(last) is _root(array) and n > 0
                    and last.ctypes.data + n * last.itemsize == array.ctypes.data):
                runs[-1][0].append(pos)
                runs[-1][1].append(array)
                continue
        runs.append(([pos], [array]))
    return runs


def frame_of(columns: dict[str, object], n: int):
    """The DataFrame ``pd.DataFrame(columns, index=pd.RangeIndex(n))`` would give.

    Parameters
    ----------
    columns : dict
        Label -> 1-D array of ``n`` values, in column order.
    n : int
        Rows.
    """
    pd, _from_blocks, label_dtype = _pandas()
    index = pd.RangeIndex(n)
    if _from_blocks is None or not columns or any(len(v) != n for v in columns.values()):
        return pd.DataFrame(columns, index=index)
    labels = list(columns)
    blocks = []
    for positions, arrays in _runs(list(columns.values()), n):
        first = arrays[0]
        if _stackable(first):
            values = np.lib.stride_tricks.as_strided(first, shape=(len(arrays), n), strides=(n * first.itemsize,
                                                                                              first.itemsize))
            blocks.append((values, np.asarray(positions, dtype=np.intp)))
            continue
        inferred = pd.Series(first, index=index, copy=False).array  # pandas' own inference
        if isinstance(inferred, pd.arrays.NumpyExtensionArray):
            inferred = np.asarray(inferred).reshape(1, n)
        blocks.append((inferred, np.asarray(positions, dtype=np.intp)))
    return _from_blocks(blocks, index, pd.Index(labels, dtype=label_dtype))
