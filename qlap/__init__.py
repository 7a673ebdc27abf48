"""QLAP, the Qualitative Learner of Action and Perception (Mugan & Kuipers).

Pure numpy and the standard library: no physics, no web.  The world is met through
:mod:`qlap.protocol`; every parameter lives in :class:`qlap.params.Params`.
"""

from qlap.params import Params
from qlap.protocol import VariableSpec

__all__ = ["Params", "VariableSpec"]
