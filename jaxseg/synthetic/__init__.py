"""Synthetic data, no external data needed: the demo's frames and the warehouse benchmark.

``scene`` (objects, light, placements, views), ``render`` (the ray caster), ``catalogue``
(the objects and lighting regimes, as data), ``demo``, ``benchmark`` and ``scenes`` (varied
scenes for learning).
"""

from .benchmark import generate_benchmark as generate_benchmark
from .benchmark import generate_split as generate_split
from .catalogue import CATALOGUE as CATALOGUE
from .catalogue import DEMO_CATALOGUE as DEMO_CATALOGUE
from .catalogue import LIGHTING as LIGHTING
from .demo import generate_frames as generate_frames
from .render import Rendering as Rendering
from .render import light_reaching as light_reaching
from .render import object_hit as object_hit
from .render import render as render
from .scene import BOX as BOX
from .scene import IMAGE_SHAPE as IMAGE_SHAPE
from .scene import Lighting as Lighting
from .scene import Placement as Placement
from .scene import SyntheticObject as SyntheticObject
from .scene import intrinsics_for as intrinsics_for
from .scene import look_at as look_at
from .scene import object_parts as object_parts
from .scenes import generate_scene as generate_scene
