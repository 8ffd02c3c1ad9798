"""Class estimation (step 5 of Algorithm A1, the class mismatch): a posterior per instance.

The network's class is noisy (a youBot seen as a Pioneer 3-AT now and then); the paper
flips an instance's class after repeated votes. Here every matched detection adds its
score to its class's vote; the votes of an instance decay with time constant
``classes.memory`` (forgetting, so that a wrong start is outvoted); the instance's class
is its largest vote, kept until another class's vote reaches ``classes.switch_ratio``
times its own (no flicker between two classes the network confuses), and its posterior
the normalised votes. Association does not
depend on the class (:mod:`coopmap.mapping.association`), so a class flip changes votes,
never the number of instances. Reporting robots keep their own class.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from coopmap.classes import NUM_CLASSES
from coopmap.mapping.config import MappingConfig
from coopmap.mapping.instances import InstanceStore, unique_slots

__all__ = ["ClassEstimator", "class_posterior"]


def class_posterior(store: InstanceStore, slots: np.ndarray) -> np.ndarray:
    """(M, 14) the class probabilities of instances ``slots`` (M,): their normalised
    votes (one-hot of their class for robots and instances without votes)."""
    votes = store.cls_votes[slots]
    total = votes.sum(axis=1, keepdims=True)
    onehot = np.eye(NUM_CLASSES)[store.cls[slots]]
    posterior: np.ndarray = np.where(total > 0, votes / np.maximum(total, 1e-12), onehot)
    return posterior


class ClassEstimator:
    """Score-weighted class votes with forgetting (see the module docstring)."""

    def __init__(self, store: InstanceStore, config: MappingConfig) -> None:
        self.store, self.config = store, config

    def vote(
        self,
        slots: np.ndarray,
        cls: np.ndarray,
        score: np.ndarray,
        t: np.ndarray,
        stats: Counter[str],
    ) -> np.ndarray:
        """Add detections (class ``cls``, ``score``, stamp ``t``; (K,)) to the votes of
        ``slots`` (several per slot allowed; robots are skipped).

        Returns:
            The distinct slots whose class changed (their dims and noise need resetting
            by the caller).
        """
        st = self.store
        keep = ~st.is_robot[slots]
        if np.count_nonzero(keep) < len(keep):
            slots, cls, score, t = slots[keep], cls[keep], score[keep], t[keep]
        if not len(slots):
            return np.zeros(0, np.int64)
        uslots, inv = unique_slots(slots, st.capacity)
        t_new = np.zeros(len(uslots))
        np.maximum.at(t_new, inv, t)
        age = np.maximum(t_new - st.t_votes[uslots], 0.0)
        votes = st.cls_votes.take(uslots, axis=0)  # (U, 14), a copy: decayed and added to here
        fresh = votes.sum(axis=1) <= 0
        votes *= np.where(fresh, 1.0, np.exp(-age / self.config.classes.memory))[:, None]
        np.add.at(votes, (inv, cls), score)
        st.cls_votes[uslots] = votes
        st.t_votes[uslots] = np.maximum(st.t_votes[uslots], t_new)
        best = np.argmax(votes, axis=1)
        rows = np.arange(len(uslots))
        was_set = st.hits[uslots] > 0  # a new instance takes its first vote's class quietly
        own = votes[rows, st.cls[uslots]]
        keep = was_set & (votes[rows, best] < self.config.classes.switch_ratio * own)
        new_cls = np.where(keep, st.cls[uslots], best)
        changed = new_cls != st.cls[uslots]
        st.cls[uslots] = new_cls
        stats["class_switches"] += int(np.count_nonzero(changed & was_set))
        switched: np.ndarray = uslots[changed]
        return switched

    def posterior(self, slots: np.ndarray) -> np.ndarray:
        """(M, 14) class probabilities (one-hot for robots and instances without votes)."""
        return class_posterior(self.store, slots)

    def probability(self, slots: np.ndarray) -> np.ndarray:
        """(M,) the posterior probability of each instance's current class."""
        p = self.posterior(slots)
        confidence: np.ndarray = p[np.arange(len(slots)), self.store.cls[slots]]
        return confidence
