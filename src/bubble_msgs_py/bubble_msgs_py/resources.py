"""Find a package's installed config files on the cell (ament index) and off it (venv)."""

import importlib.util
import os
from pathlib import Path
import sys


def config_file(package, name, folder='config'):
    """Return the path of `<folder>/<name>` of an ament_python package of this project.

    Looks, in order: the ament index (a colcon install on the cell), `<prefix>/share` of
    this interpreter (a plain pip install), the package's source tree (an editable install).

    Raises:
        FileNotFoundError: no such file in any of them; the text lists where it looked.
    """
    candidates = []
    if os.environ.get('AMENT_PREFIX_PATH'):
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
        try:
            candidates.append(Path(get_package_share_directory(package)) / folder / name)
        except PackageNotFoundError:
            pass
    candidates.append(Path(sys.prefix) / 'share' / package / folder / name)
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin is not None:
        candidates.append(Path(spec.origin).parent.parent / folder / name)
    for path in candidates:
        if path.is_file():
            return path
    raise FileNotFoundError(
        f'no {folder}/{name} of {package}; looked in: {", ".join(map(str, candidates))}')
