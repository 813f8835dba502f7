"""Lint as ament_flake8 judges it on the cell: 99 columns, single quotes, Google imports."""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # `make lint` runs it alone
def test_flake8():
    paths = [str(REPO / d) for d in ('src', 'tests', 'benchmarks', 'docs', 'interfaces')]
    rc, errors = main_with_errors(argv=paths)
    assert rc == 0, f'{len(errors)} flake8 error(s):\n' + '\n'.join(errors)
