"""Task-policy heads, one softmax per choice, some conditioned on an earlier head's choice.

A conditioned head (``PolicySpec.conditioned``, e.g. ``{"target": "object"}`` for pick2d) has one row of logits
per choice of the head it is conditioned on: the network outputs (…, n_object · n_target) and the target
distribution is the row of the chosen object. Holding object 1, the policy then reads the target row of object 1
and cannot hand over object 0's goal, which independent heads did on 2-object pick2d. Training conditions on the
labelled choice (teacher forcing); at run time the heads are chosen in order, each conditioned head on the
choice just made.
"""

from __future__ import annotations

import torch

from tamp_ocp.policy.spec import PolicySpec


def _row(logits: torch.Tensor, n: int, index: torch.Tensor) -> torch.Tensor:
    """(…, n_rows · n) logits and (…,) row indices → (…, n), the chosen row."""
    rows = logits.reshape(*logits.shape[:-1], -1, n)
    idx = index.long().reshape(*index.shape, 1, 1).expand(*index.shape, 1, n)
    return torch.gather(rows, -2, idx).squeeze(-2)


def head_logits(spec: PolicySpec, raw: tuple[torch.Tensor, ...], choices: dict[str, torch.Tensor]) -> tuple[torch.Tensor, ...]:
    """The network's raw outputs → one (…, n_h) logits tensor per head, conditioned heads taken at the row of
    ``choices[conditioning head]`` (labels in training, the choices made at run time)."""
    out = []
    for (head, n), lg in zip(spec.heads.items(), raw):
        cond = spec.conditioned.get(head)
        out.append(lg if cond is None else _row(lg, n, choices[cond]))
    return tuple(out)


def choose(spec: PolicySpec, raw: tuple[torch.Tensor, ...], temperature: float = 0.0,
           generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """Heads in order → {head: (…,) index}: argmax when ``temperature`` is 0, else a sample from
    softmax(logits / temperature); a conditioned head is read at the row of the choice already made."""
    choices: dict[str, torch.Tensor] = {}
    for (head, n), lg in zip(spec.heads.items(), raw):
        cond = spec.conditioned.get(head)
        if cond is not None:
            lg = _row(lg, n, choices[cond])
        if temperature <= 0:
            choices[head] = lg.argmax(-1)
        else:
            probs = torch.softmax(lg.reshape(-1, n) / temperature, -1)
            choices[head] = torch.multinomial(probs, 1, generator=generator).reshape(lg.shape[:-1])
    return choices
