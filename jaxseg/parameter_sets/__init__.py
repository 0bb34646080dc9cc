"""Parameter sets to fit a model with: the paper's values, the learned set shipped with jaxseg,
or the parameters of any model file (``jaxseg fit DATA --params NAME_OR_FILE``).

The names import no JAX (the command line shows them); ``sets`` loads and writes them. A
shipped set is a model file holding only the shelf (no histograms): its parameters and, in its
``info``, the scenes it was learned on and the command that learned it.
"""

PAPER = "paper"
SHIPPED = ("learned",)  # the sets in this folder, as NAME.json
NAMES = (PAPER, *SHIPPED)
DEFAULT = PAPER  # fit's default: see docs/learning.md
