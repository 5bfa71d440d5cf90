"""tamp_ocp: learning goal-conditioned robot policies from task-and-motion planning.

Layers (imports point left to right only, see DESIGN.md §2):
``errors`` → ``task``, ``robot`` → ``ocp`` → ``domains`` → ``tamp`` → ``envs``, ``policy``, ``data``
→ ``workers`` → ``runtime`` → ``run.py``.
"""

__version__ = "0.1.0"
