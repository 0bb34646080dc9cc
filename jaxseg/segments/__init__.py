"""The host stages after the posteriors (OpenCV, NumPy): labelling, selection, hull, shrinking,
greedy relabelling (shapes), graph-cut labellings (graphcut, PyMaxflow), what a model knows of
an object's size (sizes)."""
