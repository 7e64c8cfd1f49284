"""User scheduling (docs/design.md section 4): order the GUs before the flight.

The open path from the UAV start through every GU, cost = total 3-D distance.
``solve(method, users_m, start_m, rng, cfg)`` runs one of :data:`SOLVERS`: the paper's
``adaptive-sa`` (Algorithm 1), its baselines ``classic-sa``, ``random``, ``greedy``,
the optimum ``exact`` (Held-Karp), and any of them + a 2-opt / or-opt polish
(``<method>+ls``).
"""

from skytwin.scheduling.cost import path_cost_m
from skytwin.scheduling.solvers import SOLVERS, ScheduleResult, solve

__all__ = ["SOLVERS", "ScheduleResult", "path_cost_m", "solve"]
