"""Segmenting and evaluating on a Dask cluster, from a laptop's local cluster to many machines
(docs/distributed.md): the per-frame task, the worker plugin and the driver. Needs the
``distributed`` extra (``pip install "jaxseg[distributed]"``)."""

try:
    import distributed as _distributed  # noqa: F401
except ImportError:  # one line, the install command in it
    from ..errors import JaxsegError

    raise JaxsegError(
        "running on a Dask cluster needs Dask: pip install 'jaxseg[distributed]'"
    ) from None

from .cluster import Cluster as Cluster
from .cluster import ClusterError as ClusterError
from .cluster import check_same_code as check_same_code
from .cluster import open_cluster as open_cluster
from .driver import FramesFailed as FramesFailed
from .driver import evaluate_on_cluster as evaluate_on_cluster
from .driver import run_frames as run_frames
from .driver import segment_on_cluster as segment_on_cluster
from .plugin import JaxsegWorkerPlugin as JaxsegWorkerPlugin
from .plugin import WorkerFacts as WorkerFacts
from .tasks import FrameDone as FrameDone
from .tasks import FrameJob as FrameJob
from .tasks import run_frame as run_frame
