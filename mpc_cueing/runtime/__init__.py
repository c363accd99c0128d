"""The live runtime: ``mpc-cueing run`` drives a rig from a running simulator's telemetry,
``mpc-cueing replay`` streams a trajectory as telemetry.

Modules: :mod:`.telemetry` (packets in, input checks, resampling), :mod:`.setpoints`
(packets out), :mod:`.transport` (UDP, serial), :mod:`.park` (park path, fade-in),
:mod:`.worker` (the harness step, the algorithm in a thread), :mod:`.loop` (the clocked loop,
safety states), :mod:`.record` (the session CSV), :mod:`.replay`, :mod:`.cli`.
"""

from __future__ import annotations

__all__: list[str] = []
