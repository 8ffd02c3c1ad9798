"""box_rows: the (K, 5) box rows of the association and merge stages."""

from __future__ import annotations

import numpy as np

from coopmap.mapping.association import box_rows


def test_box_rows_is_column_stack_of_the_columns() -> None:
    rng = np.random.default_rng(0)
    for k in (0, 1, 7):
        xy, w, l, yaw = rng.normal(size=(k, 2)), rng.random(k), rng.random(k), rng.normal(size=k)  # noqa: E741
        rows = box_rows(xy, w, l, yaw)
        assert rows.shape == (k, 5) and rows.dtype == np.float64
        np.testing.assert_array_equal(rows, np.column_stack([xy, w, l, yaw]))
