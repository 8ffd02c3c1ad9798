"""Approximate-time pairing of message streams by stamp (no message_filters here).

:class:`StampSync` now lives in the core (:mod:`coopmap.mapping.cycle`, beside the cycle
policy that uses it); this module re-exports it for the nodes and older imports.
"""

from __future__ import annotations

from coopmap.mapping.cycle import StampSync

__all__ = ["StampSync"]
