"""The package's ``.npz`` files (histogram models, template sets): where one is written, how one is read.

Both kinds are a JSON ``header`` beside named arrays, written with ``np.savez_compressed``;
reading checks only that the file is such an archive with the entries asked for.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def npz_save_path(path: str | Path) -> Path:
    """The file ``np.savez_compressed`` writes for ``path`` (``.npz`` appended unless it ends so), its folder made.

    numpy appends the suffix itself; the package's file writers (models, template sets) return
    the path actually written, so the caller can report and reload it.
    """
    path = Path(path)
    if path.suffix != '.npz':
        path = path.with_name(path.name + '.npz')
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def read_npz(
    path: Path, keys: Sequence[str], *, kind: str, error: type[ValueError] = ValueError
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The JSON ``header`` and the arrays ``keys`` of one of the package's ``.npz`` files (models, template sets).

    Whatever keeps the file from being read (not a zip, a missing entry, a header that is not
    JSON) raises ``error``, one line naming the file as a ``kind`` file; whether the header is
    of a format the caller reads is the caller's to check.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data['header']))
            arrays = {k: data[k] for k in keys}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise error(f'{path}: not a readable {kind} file ({exc})') from exc
    return header, arrays
