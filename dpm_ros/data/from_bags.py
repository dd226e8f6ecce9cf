"""Bags -> :class:`~dpm_ros.data.episodes.Episode` (no ROS import: CDR decoded from the bags' schemas).

One bag directory is one episode by default.  Rows are the odometry stamps that the recorded
commands answered (steering_cmd and v_des with the same header stamp — the lockstep protocol);
an odometry stamp without both commands ends a contiguous stretch (the dataset's gap rule then
keeps windows from crossing it).  Ground-truth topics, when recorded, are joined by stamp and
travel as evaluation-only channels.  A folder of bags, optionally with a ``campaign.yaml``
manifest (name, maneuver, track, mu, seed per episode), gives a list of episodes.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import yaml

from dpm_ros.data.episodes import Episode
from dpm_ros.interface import DEFAULT_TOPICS

ODOM = DEFAULT_TOPICS["odom"].absolute
STEERING = DEFAULT_TOPICS["steering_cmd"].absolute
V_DES = DEFAULT_TOPICS["v_des"].absolute
GT_FRONT = DEFAULT_TOPICS["front_axle_wrench"].absolute
GT_REAR = DEFAULT_TOPICS["rear_axle_wrench"].absolute
GT_SLIP = DEFAULT_TOPICS["slip_angles"].absolute
GT_STATUS = DEFAULT_TOPICS["vehicle_status"].absolute
ACTUATORS = DEFAULT_TOPICS["actuators"].absolute
TOPICS = (ODOM, STEERING, V_DES, GT_FRONT, GT_REAR, GT_SLIP, GT_STATUS, ACTUATORS)
#: interface keys (dpm_ros.interface) of the topics above: a bag folder recorded under other names says
#: so in its campaign.yaml (``topics: {odom: /sim/odom, ...}``, written by ``dpm-ros collect --external``)
ROLES = {"odom": ODOM, "steering_cmd": STEERING, "v_des": V_DES, "front_axle_wrench": GT_FRONT,
         "rear_axle_wrench": GT_REAR, "slip_angles": GT_SLIP, "vehicle_status": GT_STATUS, "actuators": ACTUATORS}


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _joint(msg, name: str) -> float:
    names = list(msg.name)
    return float(msg.position[names.index(name)]) if name in names else float("nan")


def topic_names(renamed: dict | None) -> dict[str, str]:
    """Contract name -> the name in the bag, from a campaign.yaml ``topics`` mapping (interface keys)."""
    out = {t: t for t in TOPICS}
    for key, name in (renamed or {}).items():
        if key in ROLES and isinstance(name, str) and name:
            out[ROLES[key]] = name if name.startswith("/") else "/" + name
    return out


def episode_from_bag(path: str | Path, name: str | None = None, meta: dict | None = None,
                     topics: dict | None = None) -> Episode:
    """Read one bag directory into an episode (see the module docstring for the alignment).

    ``topics``: interface key -> recorded name, for bags recorded under other names than the contract's.
    """
    from dpm_ros.bag.errors import BagError
    from dpm_ros.bag.reader import BagReader

    path = Path(path)
    names = topic_names(topics)
    role_of = {v: k for k, v in names.items()}
    odom: dict[int, tuple[float, float, float, float, float]] = {}
    steer: dict[int, float] = {}
    vdes: dict[int, float] = {}
    truth: dict[str, dict[int, float]] = {k: {} for k in ("fy_front", "fy_rear", "alpha_front", "alpha_rear",
                                                          "mu_min", "steer")}
    with BagReader(path) as bag:
        if bag.damage:  # a killed recording's lost tail is fine; data lost to damage is not
            raise BagError(bag.damage[0])
        recorded = bag.topics()
        present = [names[t] for t in TOPICS if names[t] in recorded]
        missing = [names[t] for t in (ODOM, STEERING, V_DES) if names[t] not in present]
        if missing:
            raise ValueError(f"bag {path} lacks {', '.join(missing)} (needed for training)")
        for m in bag.messages(present):
            msg = bag.decode(m)
            ns = _ns(msg.header.stamp)
            topic = role_of[m.topic]
            if topic == ODOM:
                p, tw = msg.pose.pose, msg.twist.twist
                odom.setdefault(ns, (tw.linear.x, tw.linear.y, tw.angular.z, p.position.x, p.position.y))
            elif topic == STEERING:
                steer.setdefault(ns, _joint(msg, "steering"))
            elif topic == V_DES:
                vdes.setdefault(ns, float(msg.twist.linear.x))
            elif topic == GT_FRONT:
                truth["fy_front"].setdefault(ns, float(msg.wrench.force.y))
            elif topic == GT_REAR:
                truth["fy_rear"].setdefault(ns, float(msg.wrench.force.y))
            elif topic == GT_SLIP:
                truth["alpha_front"].setdefault(ns, float(msg.vector.x))
                truth["alpha_rear"].setdefault(ns, float(msg.vector.y))
            elif topic == GT_STATUS and msg.status:
                vals = {kv.key: kv.value for kv in msg.status[0].values}
                mus = [float(vals[k]) for k in ("mu_fl", "mu_fr", "mu_rl", "mu_rr") if k in vals]
                if mus:
                    truth["mu_min"].setdefault(ns, min(mus))
            elif topic == ACTUATORS:
                truth["steer"].setdefault(ns, _joint(msg, "steering"))
    stamps = sorted(ns for ns in odom if ns in steer and ns in vdes)
    if not stamps:
        raise ValueError(f"bag {path}: no odometry stamp has both a steering and a v_des command")
    t_ns = np.array(stamps, dtype=np.int64)
    state = np.array([odom[s][:3] for s in stamps])
    action = np.array([(steer[s], vdes[s]) for s in stamps])
    channels = {"x": np.array([odom[s][3] for s in stamps]), "y": np.array([odom[s][4] for s in stamps])}
    for k, d in truth.items():
        if d:
            channels[k] = np.array([d.get(s, np.nan) for s in stamps])
    return Episode(name=name or path.name, t_ns=t_ns, state=state, action=action, truth=channels,
                   meta=dict(meta or {}))


def bag_dirs(folder: str | Path) -> list[Path]:
    """Bag directories below ``folder`` (a directory with a metadata.yaml or .mcap files), sorted."""
    folder = Path(folder)
    if not folder.exists():
        raise ValueError(f"no such bag folder: {folder}")
    if (folder / "metadata.yaml").is_file() or list(folder.glob("*.mcap")):
        return [folder]
    found = sorted(p for p in folder.iterdir() if p.is_dir() and
                   ((p / "metadata.yaml").is_file() or any(p.glob("*.mcap"))))
    if not found:
        raise ValueError(f"{folder} holds no bags")
    return found


def read_campaign(folder: str | Path) -> dict:
    """``folder/campaign.yaml`` as a dict ({} without one), read like bag metadata: a regular file
    inside the folder, at most MAX_METADATA_BYTES, no YAML aliases; BagError in one line otherwise."""
    from dpm_ros.bag.errors import BagError
    from dpm_ros.bag.qos import _yaml_load as load_bag_yaml
    from dpm_ros.limits import MAX_METADATA_BYTES
    from dpm_ros.userfiles import read_regular

    path = Path(folder) / "campaign.yaml"
    if not os.path.lexists(path):
        return {}
    try:
        doc = load_bag_yaml(read_regular(path, BagError, inside=Path(folder), max_bytes=MAX_METADATA_BYTES))
    except yaml.YAMLError as err:
        raise BagError(f"{path} is not valid YAML: {' '.join(str(err).split())[:200]}") from None
    except OSError as err:
        raise BagError(f"cannot read {path}: {err.strerror or err}") from None
    return doc if isinstance(doc, dict) else {}


def episodes_from_folder(folder: str | Path, progress: bool = False) -> list[Episode]:
    """Every bag below ``folder`` as an episode; metadata from ``campaign.yaml`` where present."""
    folder = Path(folder)
    doc = read_campaign(folder)
    episodes = doc.get("episodes") if isinstance(doc.get("episodes"), list) else []
    manifest = {e["name"]: e for e in episodes if isinstance(e, dict) and "name" in e}
    renamed = doc.get("topics") if isinstance(doc.get("topics"), dict) else None
    dirs: Iterable[Path] = bag_dirs(folder)
    if progress:
        from tqdm import tqdm

        dirs = tqdm(list(dirs), desc="read bags", unit="bag", disable=None)  # None: only on a terminal
    return [episode_from_bag(d, name=d.name, meta=manifest.get(d.name, {}), topics=renamed) for d in dirs]


def bag_files_hash(folder: str | Path) -> str:
    """SHA-256 over the names and bytes of every bag file and the manifest below ``folder``.

    Regular files only (a FIFO or ``/dev/urandom`` would be read forever), none a symlink out of
    its bag: :class:`~dpm_ros.bag.errors.BagError` names the file otherwise.
    """
    import hashlib

    from dpm_ros.bag.errors import BagError
    from dpm_ros.userfiles import open_regular

    h = hashlib.sha256()
    for d in bag_dirs(folder):
        for f in sorted(d.glob("*.mcap")):
            h.update(f"{d.name}/{f.name}".encode())
            with open_regular(f, BagError, inside=d) as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
    manifest = Path(folder) / "campaign.yaml"
    if manifest.exists():
        with open_regular(manifest, BagError, inside=Path(folder)) as fh:
            h.update(fh.read())
    return h.hexdigest()


def dataset_from_folder(folder: str | Path, settings=None, cache_dir: str | Path | None = None,
                        progress: bool = False):
    """:func:`~dpm_ros.data.dataset.build_dataset` of every bag below ``folder``.

    With ``cache_dir`` the result is cached under the hash of the bag files themselves, so a
    repeated build neither decodes the bags nor rebuilds windows.
    """
    from dpm_ros.data.dataset import DatasetSettings, build_dataset, load_cached, save_cached

    settings = settings or DatasetSettings()
    key = None
    if cache_dir is not None:
        import hashlib
        import json
        from dataclasses import asdict

        key = hashlib.sha256((bag_files_hash(folder) + json.dumps(asdict(settings), sort_keys=True)).encode()
                             ).hexdigest()
        cached = load_cached(Path(cache_dir) / f"bags_{key[:16]}.npz", settings)
        if cached is not None:
            return cached
    data = build_dataset(episodes_from_folder(folder, progress=progress), settings)
    if key is not None:
        save_cached(Path(cache_dir) / f"bags_{key[:16]}.npz", data)
    return data
