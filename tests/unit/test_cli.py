"""The command line refuses a grid too large for memory before any work."""

import pytest


def test_a_grid_too_large_for_memory_is_refused_before_any_work(tmp_path):
    from cageloop.core.errors import CageloopInputError
    from cageloop.stages.space import check_memory

    with pytest.raises(CageloopInputError, match="lower --resolution"):
        check_memory((2000, 2000, 2000), limit_bytes=8 << 30)
    check_memory((50, 50, 50), limit_bytes=8 << 30)
