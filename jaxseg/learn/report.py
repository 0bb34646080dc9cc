"""What learning reports: the parameter table, smoothing notes and the learning curve."""

from __future__ import annotations

import numpy as np

from ..core.blur import RADIUS, gaussian_kernel
from ..core.params import Params, describe
from ..core.tables import gaussian
from .loop import Learned


def parameter_table(learned: Params, reference: Params) -> list[tuple[str, float, float]]:
    """(name, reference value, learned value) for every natural parameter."""
    before, after = describe(reference), describe(learned)
    return [(name, before[name], after[name]) for name in before]


# the histograms' smoothing sigmas in bins (sigma_dist2shelf is a likelihood's width instead)
TABLE_SIGMAS = ("sigma_hue", "sigma_achromatic", "sigma_height3d", "sigma_height2d")


def smoothing_note(name: str, value: float) -> str:
    """What a smoothing sigma comes to where it is past its kernel's reach, else "": a table
    sigma whose next bin weighs under 1% of the centre smooths nothing, and a posterior sigma
    whose 31 x 31 kernel's edge weighs over 95% of its centre blurs like a box.

    >>> smoothing_note("posterior_sigma", 4.0)
    ''
    >>> smoothing_note("posterior_sigma", 92.0)
    "in effect a box blur: the 31 x 31 kernel's edge weighs 0.99 of its centre"
    >>> smoothing_note("sigma_hue", 0.2)
    'in effect no smoothing: the next bin weighs 4e-06 of the centre'
    """
    if name == "posterior_sigma":
        taps = gaussian_kernel(value)  # the posterior blur's own taps
        edge = float(taps[0] / taps[RADIUS])
        kernel = f"{len(taps)} x {len(taps)} kernel"
        if edge > 0.95:
            return f"in effect a box blur: the {kernel}'s edge weighs {edge:.2f} of its centre"
    elif name in TABLE_SIGMAS:
        neighbour = float(gaussian(1.0, value))  # the smoothing matrices' weight one bin away
        if neighbour < 0.01:
            return f"in effect no smoothing: the next bin weighs {neighbour:.0e} of the centre"
    return ""


def learning_curve_png(learned: Learned, *, title: str = "") -> np.ndarray:
    """(H, W, 3) uint8 plot: training soft F0.5 per step, validation F0.5 where measured."""
    history, best_step = learned.history, learned.best_step
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 3.6), dpi=100)
    FigureCanvasAgg(figure)
    axis = figure.add_subplot()
    trained = [s for s in history if np.isfinite(s.train_f05)]
    axis.plot(
        [s.step for s in trained],
        [s.train_f05 for s in trained],
        label="training soft F0.5 (leave-one-frame-out)",
    )
    validated = [s for s in history if s.val_f05 is not None]
    if validated:
        axis.plot(
            [s.step for s in validated],
            [s.val_f05 for s in validated],
            "o-",
            label=f"F0.5 on {learned.validation} (hard pipeline)",
        )
    axis.axvline(best_step, color="gray", linestyle=":", label=f"kept: step {best_step}")
    axis.set_xlabel("step")
    axis.set_ylabel("F0.5")
    axis.set_title(title or "jaxseg learn")
    axis.grid(alpha=0.3)
    axis.legend(loc="lower right", fontsize=8)
    figure.tight_layout()
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()
