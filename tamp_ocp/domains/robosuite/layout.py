"""Constants of robosuite's PickPlace that planning needs, and the choice of active objects.

Objects are named as in robosuite (lower case); ``BIN_OF`` is robosuite's object id, which is also the index of
its compartment in bin2 (``target_bin_placements``). Active objects default to cereal, milk, bread, can in
that order, so ``n_objects=1`` is PickPlaceCereal.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from tamp_ocp.errors import ConfigError

OBJECTS = ("milk", "bread", "cereal", "can")  # robosuite's order: object id = bin id
BIN_OF = {name: i for i, name in enumerate(OBJECTS)}
DEFAULT_ORDER = ("cereal", "milk", "bread", "can")
SAWYER_INIT_QPOS = np.array([0.0, -1.18, 0.0, 2.18, 0.0, 0.57, -1.57])  # robosuite's Sawyer.init_qpos
BIN1_POS = np.array([0.1, -0.25, 0.8])  # PickPlace defaults: objects start in bin1 ...
BIN2_POS = np.array([0.1, 0.28, 0.8])  # ... and go to the compartments of bin2
BIN_SIZE = np.array([0.39, 0.49, 0.82])  # table_full_size of the bins arena
BIN_FLOOR_TOP = 0.82  # bin floor: a 2 cm-thick box centred at z = 0.8
BIN_WALL_TOP = 0.90
CONTROL_FREQ = 20  # Hz, robosuite's default


def check_objects(objects: Sequence[str] | None, n_objects: int | None) -> tuple[str, ...]:
    """The active objects: ``objects`` if given (validated), else the first ``n_objects`` of DEFAULT_ORDER."""
    if objects is not None:
        objects = tuple(str(o).lower() for o in objects)
        for o in objects:
            if o not in OBJECTS:
                raise ConfigError("domain.objects", o, OBJECTS)
        if len(set(objects)) != len(objects) or not objects:
            raise ConfigError("domain.objects", list(objects), OBJECTS, hint="1 to 4 distinct names")
        if n_objects is not None and int(n_objects) != len(objects):
            raise ConfigError("domain.n_objects", n_objects, (len(objects),), hint="it must match domain.objects, or be null")
        return objects
    n = 1 if n_objects is None else n_objects
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= int(n) <= len(OBJECTS):
        raise ConfigError("domain.n_objects", n_objects, tuple(range(1, len(OBJECTS) + 1)))
    return DEFAULT_ORDER[: int(n)]


def compartment_centre(name: str) -> np.ndarray:
    """Centre (x, y) of ``name``'s compartment of bin2, as robosuite's ``target_bin_placements``."""
    i = BIN_OF[name]
    low = BIN2_POS[:2].copy()
    if i in (0, 2):
        low[0] -= BIN_SIZE[0] / 2
    if i < 2:
        low[1] -= BIN_SIZE[1] / 2
    return low + BIN_SIZE[:2] / 4
