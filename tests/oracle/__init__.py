"""The numpy test oracle: the paper's laws transcribed by hand, and a loop around them.

The package writes each law once, in CasADi (quadmanip.control.laws), and runs it
compiled or in CasADi's VM. This package is the independent transcription the compiled
path is tested against: the numpy laws (:mod:`.scheme`, :mod:`.position`,
:mod:`.attitude`, :mod:`.manipulator`), the team and its actuators (:mod:`.team`,
:mod:`.plant`), its continuous and sampled loops (:mod:`.integrate`), the faults on it
(:mod:`.faults`), its build from a Scenario (:mod:`.build`) and
:func:`simulate_reference`, which returns the same Result as ``quadmanip.simulate``.
It implements the paper's two laws ("simplified", "full") and the potential field only.
"""

from oracle.simulate import simulate_reference

__all__ = ["simulate_reference"]
