"""``rlctl reproduce``: an evaluation config plus the two shipped policies it discretizes."""

from __future__ import annotations

from dataclasses import dataclass, field

from rlctl.schema.eval import EvalConfig
from rlctl.schema.grid import GridSpec


@dataclass
class ReproduceConfig(EvalConfig):
    """``rlctl reproduce``: an ``rlctl eval`` config plus the policies to discretize.

    ``episodes`` sizes every table but the worst case, which runs ``worst_case_episodes``.
    """

    policy: str | None = "experiments/policies/sac_full_action.pt"
    """CONT. RL (the paper's network outputs heading and speed); discretized on the fly."""
    safeguarded_policy: str = "experiments/policies/sac_heading_safeguards.pt"
    """The policy trained with the safeguards (heading only): its grid is DISCRETE RL +
    safeguards, and SUPERVISED RL allocates it (paper III.B.c, III.C)."""
    discretization: GridSpec = field(default_factory=GridSpec)
    worst_case_episodes: int = 2000
    """Episodes of the worst-case table (the paper's 2000)."""
    quick: bool = False
    """A few episodes per table, for CI (``rlctl reproduce --quick``)."""
    out: str | None = None
    """Where paper.md and the box plots go (default: experiments/results, quick: run dir)."""
