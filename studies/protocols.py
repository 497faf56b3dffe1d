"""Which angles a study trains on and which it scores: the protocols.

The recordings come from a few printed angles (the shipped bench: 35°, 60°, 120°, 145°), each
with train and test sequences; the FEA (and the bench's truth) is scored at any angle.

- ``printed-split``: train on the train sequences of every printed angle, score everywhere
  (the source study's protocol; one fold).
- ``leave-one-angle-out``: for each printed angle, train on the others; the fold's held-out
  angle is that one (its test recordings and the FEA there).
- ``n-printed``: for each n, every subset of n printed angles is a fold; it is scored at every
  angle not in the subset (printed or FEA).

>>> [f.name for f in folds("leave-one-angle-out", (35.0, 60.0, 120.0, 145.0), (90.0,))]
['heldout-35', 'heldout-60', 'heldout-120', 'heldout-145']
>>> f = folds("n-printed", (35.0, 60.0, 145.0), (90.0,), n=(2,))[0]
>>> f.name, f.train_thetas_deg, f.heldout_thetas_deg
('n2-35+60', (35.0, 60.0), (90.0, 145.0))
>>> nearest_distance_deg(90.0, f.train_thetas_deg)
30.0
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["PROTOCOLS", "Fold", "folds", "nearest_distance_deg"]

PROTOCOLS = ("printed-split", "leave-one-angle-out", "n-printed")


@dataclass(frozen=True)
class Fold:
    """One training set of a protocol and where it is judged.

    Attributes
    ----------
    protocol
        One of :data:`PROTOCOLS`.
    name
        Label of the fold in tables (``printed-split``, ``heldout-35``, ``n2-35+60``).
    train_thetas_deg
        Printed angles whose train sequences the models see, degrees.
    heldout_thetas_deg
        Angles of the fold's pooled scores, degrees; None: every angle (printed-split).
    """

    protocol: str
    name: str
    train_thetas_deg: tuple[float, ...]
    heldout_thetas_deg: tuple[float, ...] | None = None

    @property
    def heldout_theta_deg(self) -> float:
        """The single held-out angle of a leave-one-angle-out fold (NaN for other folds)."""
        if self.protocol == "leave-one-angle-out":
            return self.heldout_thetas_deg[0]
        return float("nan")

    @property
    def trained_label(self) -> str:
        """The trained angles as one table cell, e.g. ``"35,60,120"``."""
        return ",".join(f"{t:g}" for t in self.train_thetas_deg)


def folds(protocol: str, printed_deg: Sequence[float], score_deg: Sequence[float], *,
          n: Sequence[int] = ()) -> list[Fold]:
    """The folds of ``protocol`` for recordings at ``printed_deg`` scored at ``score_deg``.

    Raises
    ------
    ValueError
        An unknown protocol, fewer than 2 printed angles for leave-one-angle-out, or an ``n``
        outside 1..number of printed angles.
    """
    printed = tuple(sorted(float(t) for t in set(printed_deg)))
    everywhere = sorted(set(printed) | {float(t) for t in score_deg})
    if protocol == "printed-split":
        return [Fold(protocol, protocol, printed)]
    if protocol == "leave-one-angle-out":
        if len(printed) < 2:
            raise ValueError(f"leave-one-angle-out needs recordings at >= 2 angles, the data "
                             f"has {list(printed)}")
        return [Fold(protocol, f"heldout-{h:g}", tuple(t for t in printed if t != h), (h,))
                for h in printed]
    if protocol == "n-printed":
        bad = [k for k in n if not 1 <= k <= len(printed)]
        if not n or bad:
            raise ValueError(f"n-printed needs n in 1..{len(printed)} (the data's printed "
                             f"angles {list(printed)}), got {list(n)}")
        return [Fold(protocol, f"n{k}-" + "+".join(f"{t:g}" for t in subset), subset,
                     tuple(t for t in everywhere if t not in subset))
                for k in n for subset in itertools.combinations(printed, k)]
    raise ValueError(f"protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}")


def nearest_distance_deg(theta_deg: float, trained_deg: Sequence[float]) -> float:
    """Distance from ``theta_deg`` to the nearest trained angle, degrees."""
    return float(min(abs(theta_deg - t) for t in trained_deg))
