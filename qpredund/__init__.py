"""qpredund: reference-joint-velocity obstacle avoidance for redundant arms.

Cost (3) of the seed paper posed as a bounded QP (OSQP or ProxSuite), cross-checked against the
closed form Eq. (21), and served over Zenoh. The data's path:
request -> validation (:mod:`.problem`) -> formulation (:mod:`.formulation`) -> solver
(:mod:`.solvers`, :mod:`.closed_form`) -> :class:`Result` -> reply (:mod:`.wire`).
"""

from .controller import Controller, solve
from .errors import InvalidProblem, InvalidRequest, InvalidScenario, QpredundError
from .formulation import QuadraticProgram, formulate
from .problem import Problem, Term
from .result import Method, Result, Solver, Status
from .solvers import SolverSettings

__all__ = ["Command", "Controller", "InvalidProblem", "InvalidRequest", "InvalidScenario", "Method",
           "Problem", "QpredundError", "QuadraticProgram", "Result", "Servo", "Solver", "SolverSettings",
           "Status", "Term", "formulate", "solve"]
__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    # The step API loads the robot models (Pinocchio): imported when first named, so that a
    # raw-mode user (Problem, Controller) does not pay for it.
    if name in ("Command", "Servo"):
        from . import servo

        return getattr(servo, name)
    raise AttributeError(f"module 'qpredund' has no attribute {name!r}")
