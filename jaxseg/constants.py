"""Names and defaults the command line offers before it imports anything heavy: the modules
that use them import them from here (this module imports nothing)."""

FEATURES = ("color", "edge", "miss3d", "dist2shelf", "height3d", "height2d")
GRAPH_CUTS = ("graph_cut", "graph_cut_depth")
LABELLINGS = ("max", "max_smooth", *GRAPH_CUTS)
SELECTIONS = ("all", "largest", "max_smooth")
POSTERIORS = ("likelihoods", "forest", "raw_forest")  # per-pixel posteriors a run can use
N_TREES = 30  # trees per random forest
MIN_SAMPLES_LEAF = 1  # the forests' min_samples_leaf
LEARN_BATCH_SIZE = 8  # frames per learning step
TEMPERATURE = 0.05  # softness of the learning's labelling softmax
SPLITS = {  # benchmark split -> (lighting, orders): the test splits fill bins with the same objects
    "lab-train": ("lab", "train"),
    "lab-test": ("lab", "test"),
    "venue-test": ("venue", "test"),
}
DEFAULT_FRAMES = {"lab-train": 100, "lab-test": 50, "venue-test": 50}  # per benchmark split
MAX_SEED = 2**32 - 1  # scikit-learn's and NumPy's limit
# Upper bounds of the counts a user gives (command-line options, the experiments' options):
# refused when parsed, the bound in the message.
MAX_COUNT = 10**6  # any count option without a bound of its own below
MAX_DEMO_FRAMES = 1000  # demo --frames: all held in memory, about 2.5 MB each
MAX_STEPS = 100_000  # learn --steps
MAX_BATCH_SIZE = 1024  # learn --batch-size (frames per step)
MAX_EXTRA_CANDIDATES = 1000  # --extra-candidates
MAX_FOREST_TREES = 10_000  # --forest-trees
MAX_SPLIT_FRAMES = 10_000  # benchmark --frames-per-split, each split (about 1 MB a frame on disk)
MAX_DATASET_FRAMES = 10**7  # frames one data set may have (a selection lists them all)
MAX_REPEATS = 1000  # the experiments' --repeats, --seeds
