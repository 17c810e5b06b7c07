"""The data hash: one sha256 of what a version holds once decoded, whatever bytes encode it.

The content hash pins the bytes of every file, so it changes whenever the writer's encoding does
(compression, row groups, file sizes, which statistics ``meta/`` carries): the same episodes written by
another writer, or by this one at another format, get another content hash. The data hash covers only
the decoded data: for each feature of ``meta/info.json`` (sorted by name), every frame's value in row
order across ``data/``, as the C-order little-endian bytes of the feature's declared dtype (a bool is one
byte, 0 or 1), hashed on its own; then one sha256 over the lines ``NAME DTYPE SHAPE SHA256`` of the
features and ``task INDEX "TASK"`` of the tasks in index order. Everything else in ``meta/`` (episode
bounds, layouts, statistics) follows from those values and is left out.

The writer hashes the values it encodes, as it encodes them (``V3Writer.data_hash``); ``verify`` decodes
the files and hashes them again (``pomdp_datasets.verify.folder_data_hash``).
"""

import hashlib
import json

import numpy as np


class DataHasher:
    """Accumulates the data hash of frames added in row order, batch by batch.

    Args:
        features: LeRobot ``features`` of the dataset (``meta/info.json``).
    """

    def __init__(self, features: dict[str, dict]):
        self.features = features
        self._dtypes = {key: np.dtype(f["dtype"]).newbyteorder("<") for key, f in features.items()}
        self._digests = {key: hashlib.sha256() for key in sorted(features)}

    def update(self, columns: dict[str, np.ndarray]) -> None:
        """Add the next frames: ``columns`` maps every feature to its (N, ...) values."""
        missing = sorted(set(self._digests) - set(columns))
        if missing:
            raise ValueError(f"frames without the features {missing}")
        for key in self._digests:
            self.update_column(key, columns[key])

    def update_column(self, key: str, values: np.ndarray) -> None:
        """Add the next values of one feature alone; each feature's values must come in row order, but
        the features need not keep pace with each other (the digest of each is its own)."""
        values = np.ascontiguousarray(values, dtype=self._dtypes[key])
        self._digests[key].update(values.view(np.uint8).reshape(-1))

    def hexdigest(self, tasks: list[str]) -> str:
        """``sha256:...`` of the frames added so far and ``tasks`` (task index order)."""
        lines = [
            f"{key} {self.features[key]['dtype']} {json.dumps(list(self.features[key]['shape']))} "
            f"{digest.hexdigest()}\n"
            for key, digest in self._digests.items()
        ]
        lines += [f"task {index} {json.dumps(task)}\n" for index, task in enumerate(tasks)]
        return "sha256:" + hashlib.sha256("".join(lines).encode()).hexdigest()
