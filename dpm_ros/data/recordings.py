"""Several recordings (bag folders, e.g. one per road surface) -> one list of episodes / one data set.

Why: ``collect`` writes one folder per run and each folder's ``campaign.yaml`` says under which
topic names it was recorded, so recordings of different surfaces (or made with different
interface files) are combined here, each read with its own manifest.  With more than one folder an
episode is named ``<folder>/<bag>``, so equal bag names in two folders never clash.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path

from dpm_ros.data.episodes import Episode


def _folders(folders: str | Path | Sequence[str | Path]) -> list[Path]:
    out = [Path(folders)] if isinstance(folders, (str, Path)) else [Path(f) for f in folders]
    if not out:
        raise ValueError("no bag folder given")
    resolved = [f.resolve() for f in out]
    if len(set(resolved)) != len(resolved):
        raise ValueError("a bag folder is given twice")
    return out


def episodes_from_folders(folders: str | Path | Sequence[str | Path], progress: bool = False) -> list[Episode]:
    """Every bag below every folder, each folder with its own ``campaign.yaml`` (metadata, topic names)."""
    from dpm_ros.data.from_bags import episodes_from_folder

    dirs = _folders(folders)
    episodes: list[Episode] = []
    for folder in dirs:
        eps = episodes_from_folder(folder, progress=progress)
        if len(dirs) > 1:
            eps = [replace(e, name=f"{folder.name}/{e.name}", meta={**e.meta, "recording": str(folder)}) for e in eps]
        episodes += eps
    names = [e.name for e in episodes]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"two recordings hold an episode named {dup[0]}: give the bag folders distinct names")
    return episodes


def folders_hash(folders: str | Path | Sequence[str | Path]) -> str:
    """SHA-256 over the folders' names, bag bytes and manifests, in the order given."""
    from dpm_ros.data.from_bags import bag_files_hash

    dirs = _folders(folders)
    if len(dirs) == 1:
        return bag_files_hash(dirs[0])
    h = hashlib.sha256()
    for folder in dirs:
        h.update(folder.name.encode() + b"\0" + bag_files_hash(folder).encode())
    return h.hexdigest()


def dataset_from_folders(folders: str | Path | Sequence[str | Path], settings=None,
                         cache_dir: str | Path | None = None, progress: bool = False):
    """:func:`~dpm_ros.data.dataset.build_dataset` of every bag below every folder (cached by bag bytes)."""
    from dpm_ros.data.dataset import DatasetSettings, build_dataset, load_cached, save_cached

    settings = settings or DatasetSettings()
    path = None
    if cache_dir is not None:
        key = hashlib.sha256((folders_hash(folders) + json.dumps(asdict(settings), sort_keys=True)).encode()
                             ).hexdigest()
        path = Path(cache_dir) / f"bags_{key[:16]}.npz"
        cached = load_cached(path, settings)
        if cached is not None:
            return cached
    data = build_dataset(episodes_from_folders(folders, progress=progress), settings)
    if path is not None:
        save_cached(path, data)
    return data
