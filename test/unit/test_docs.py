"""docs/ stays true to the code: the per-node parameter pages are those the tables generate."""
import pytest

from tps_shell.catalog import DOCS, NODES, page


@pytest.mark.parametrize('entry', NODES, ids=[e.executable for e in NODES])
def test_parameter_page_is_up_to_date(entry):
    path = DOCS / f'{entry.executable}.md'
    assert path.exists(), f'{path} missing: run python -m tps_shell.catalog --write'
    assert path.read_text() == page(entry) + '\n', \
        f'{path} is out of date: run python -m tps_shell.catalog --write'


def test_every_parameter_has_a_description():
    for entry in NODES:
        for spec in entry.specs():
            assert spec.description.strip(), (entry.executable, spec.name)
