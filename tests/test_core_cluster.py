from __future__ import annotations

import time

import pytest

from pilepick.core.cluster import check_reachable
from pilepick.core.errors import ClusterUnreachableError, InvalidArgumentError


def test_an_address_where_nothing_answers_fails_within_seconds():
    for address in ("127.0.0.1:1", "ray://127.0.0.1:1", "localhost"):  # localhost: port 6379, nothing there
        t0 = time.perf_counter()
        with pytest.raises(ClusterUnreachableError, match="ray start --head"):
            check_reachable(address)
        assert time.perf_counter() - t0 < 5.0
    with pytest.raises(InvalidArgumentError, match="HOST:PORT"):
        check_reachable("localhost:port")
