import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    """Tests never read or write the user's decomposition cache. Under pytest-xdist the workers
    of one session share theirs (entries are content-keyed and written atomically), so an object
    is decomposed and a scene settled once, not once per worker; tests that need a cold cache
    set their own."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = tmp_path_factory.getbasetemp().parent / "shared-cache"
        shared.mkdir(exist_ok=True)
        os.environ["GRASPBENCH_CACHE"] = str(shared)
    else:
        os.environ["GRASPBENCH_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield


@pytest.fixture(scope="session")
def shapes():
    from bench.objects.asset import build_object
    from bench.objects.sets import resolve_set

    return {s.id: build_object(s) for s in resolve_set("shapes")}


@pytest.fixture(scope="session")
def shapes_dataset(tmp_path_factory):
    """One labelled image of each `shapes` object, 8 candidates each, shared by the tests that
    only read a data set (training, selection, the Dex-Net scorer): labelling is their main cost."""
    from dataclasses import replace

    from bench.labelling.generate import DatasetConfig, generate

    # two jaw sizes, not Jacquard's five: the retests of every positive were four fifths of its cost
    cfg = DatasetConfig(objects="shapes", scenes_per_object=1, sampler=replace(DatasetConfig().sampler, candidates=8),
                        jaw_sizes=(0.02, 0.06))
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        out = tmp_path_factory.mktemp("shapes_dataset")
        generate(cfg, out, show_progress=False)
        return out
    # pytest-xdist: the first worker to need it labels it, the others wait and read the same folder
    from filelock import FileLock

    out = tmp_path_factory.getbasetemp().parent / "shapes_dataset"
    with FileLock(str(out) + ".lock"):
        done = out.parent / "shapes_dataset.complete"
        if not done.is_file():
            generate(cfg, out, show_progress=False)
            done.touch()
    return out
