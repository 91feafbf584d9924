import pytest


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", help="rewrite tests/golden/ from the generator")


@pytest.fixture(scope="session")
def update_golden(request):
    return request.config.getoption("--update-golden")


@pytest.fixture(scope="session")
def gen_cache(tmp_path_factory):
    """Generated code per (example, seed, overrides), built once per session."""
    from host_tools.sil.build import generate
    from lnoc_codegen.examples import load

    root = tmp_path_factory.mktemp("gen")
    cache = {}

    def get(name, seed=0, **overrides):
        key = (name, seed, repr(sorted(overrides.items())))
        if key not in cache:
            model = load(name, seed=seed, **overrides)
            cache[key] = (model, generate(model, root / f"{name}_{seed}_{len(cache)}"))
        return cache[key]

    return get
