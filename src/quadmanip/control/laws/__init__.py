"""Per-agent control laws, each written once in CasADi and registered by name.

:mod:`.protocol` says what a law is (:class:`AgentLaw`: ``build(me: AgentSymbols) ->
LawOutput``); the built-ins are the paper's simplified law (76)-(78)
(:mod:`.paper_simplified`, ``"simplified"``) and its full law (45)/(64)/(72)
(:mod:`.paper_full`, ``"full"``). Importing this package registers them
(``quadmanip.registry``, kind ``"law"``); a user's law is one more file with
``@register("law", NAME)`` (docs/extending.md). The simulator's kernels
(:mod:`quadmanip.sim.fast.symbolic`) take a law by name (:func:`make_law`).
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from quadmanip.control.laws import paper_full, paper_simplified
from quadmanip.control.laws.protocol import (
    COMMON_PARAMETERS,
    AgentLaw,
    AgentSymbols,
    BaseLaw,
    LawOutput,
    Parameter,
)
from quadmanip.errors import one_line
from quadmanip.registry import PluginError, lookup

__all__ = [
    "COMMON_PARAMETERS",
    "AgentLaw",
    "AgentSymbols",
    "BaseLaw",
    "LawOutput",
    "Parameter",
    "law_source_key",
    "make_law",
    "paper_full",
    "paper_simplified",
]


def make_law(name: str, field: str = "control.law") -> AgentLaw:
    """The registered law ``name``, ready to build (a registered class is instantiated)."""
    part = lookup("law", name, field)
    law = part() if isinstance(part, type) else part
    if not isinstance(law, AgentLaw):
        raise PluginError(
            f"{field}: the law {one_line(repr(name))} registered by "
            f"{getattr(part, '__module__', '?')} is not an AgentLaw: it needs "
            "`parameters`, `memory_size(n_dof)` and `build(me)` (quadmanip.control.laws.BaseLaw)"
        )
    return law


def law_source_key(name: str) -> str | None:
    """What a kernel built from law ``name`` depends on besides the package's own source.

    A built-in law's file is part of the package (whose every ``.py`` file keys the kernel
    index already): its name suffices. A law from anywhere else (a plugin file, a test
    module) adds a hash of its file's bytes, so an edited plugin misses the index and its
    kernels are built anew. None: the law has no file to read (defined interactively);
    the kernels' C is then written every time (its hash still names the library).
    """
    part = lookup("law", name)
    module_name = getattr(part, "__module__", "") or ""
    if module_name.startswith("quadmanip."):
        return name
    module = sys.modules.get(module_name)
    file = getattr(module, "__file__", None)
    if file is None or not Path(file).is_file():
        return None
    digest = hashlib.sha256(Path(file).read_bytes()).hexdigest()[:20]
    return f"{name}|{module_name}|{digest}"
