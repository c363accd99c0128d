"""Model predictive motion cueing: the settings (:mod:`.settings`, with :mod:`.preview_settings`
and the checks of :mod:`.settings_checks`), the problem they define (:mod:`.problem`: the CasADi
prediction model of :mod:`.model` and the condensed QP of :mod:`.qp`), the receding-horizon
controller (:mod:`.controller`, with the objects of its step's concerns: :mod:`.reference`,
:mod:`.blend`, :mod:`.solvers`, :mod:`.actuator_rows`, :mod:`.answer_check`,
:mod:`.solve_log`) with its safety checks and fallbacks (:mod:`.safety`), and the offline
whole-trajectory design (:mod:`.offline`)."""

from .controller import MPCCueing
from .model import LiftedModel, PredictionModel, make_blocks, sensed_motion_expression
from .offline import OfflinePlan, solve_offline
from .problem import MPCProblem
from .qp import CondensedQP, OSQPSolver, PIQPSolver, QPResult, QPSolver, make_solver
from .safety import MotionSafety
from .settings import (
    ConstraintSettings,
    FallbackSettings,
    FalseCueSettings,
    HoldSettings,
    HorizonSettings,
    LinearisationSettings,
    MPCSettings,
    PredictorSettings,
    SolverSettings,
    WeightSettings,
)

__all__ = ["MPCCueing", "MPCSettings", "MPCProblem", "solve_offline", "OfflinePlan",
           "MotionSafety", "PredictionModel", "LiftedModel", "make_blocks",
           "sensed_motion_expression", "CondensedQP", "QPSolver", "QPResult", "OSQPSolver",
           "PIQPSolver", "make_solver", "HorizonSettings", "WeightSettings",
           "ConstraintSettings", "SolverSettings", "FalseCueSettings", "FallbackSettings",
           "LinearisationSettings", "PredictorSettings", "HoldSettings"]
