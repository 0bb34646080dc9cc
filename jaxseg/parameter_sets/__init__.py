"""Parameter sets to fit a model with: the paper's values, or the parameters of any model file
(``jaxseg fit DATA --params paper|MODEL``).

The names import no JAX (the command line shows them); ``sets`` loads and writes them. No
learned set ships with jaxseg: the one that did (``learned``) lost to the paper's parameters on
a real scene it was not learned on, and was withdrawn (``WITHDRAWN`` says why); learning per
scene (``jaxseg learn``) is the way.
"""

PAPER = "paper"
SHIPPED: tuple[str, ...] = ()  # the sets in this folder, as NAME.json
NAMES = (PAPER, *SHIPPED)
DEFAULT = PAPER  # fit's default: see docs/learning.md
WITHDRAWN = {
    "learned": (
        "--params learned: the shipped learned set was withdrawn (on a real scene it was not "
        "learned on it scored 0.013 F0.5 below the paper's parameters, 95 % interval 0.002 to "
        "0.032 below); learn on the scene's own labelled frames instead "
        "(jaxseg learn DATA --frames 0-7 -o MODEL) and pass --params MODEL, or keep --params paper"
    ),
}
