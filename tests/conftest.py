import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    """Tests never read or write the user's decomposition cache."""
    os.environ["GRASPBENCH_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield


@pytest.fixture(scope="session")
def shapes():
    from bench.objects.asset import build_object
    from bench.objects.sets import resolve_set

    return {s.id: build_object(s) for s in resolve_set("shapes")}
