"""The seed papers' results, reproduced by running the toolkit the way each paper did.

One module per paper (``paper000`` ... ``paper003``), each returning
:class:`~mpc_cueing.reproduce.claims.Claim` rows; ``mpc-cueing papers`` runs them all and
writes ``papers.md`` and ``papers.json``.
"""

from .claims import Claim

__all__ = ["Claim"]
