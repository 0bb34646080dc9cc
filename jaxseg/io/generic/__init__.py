"""The jaxseg generic data set format: a folder a robot team can write from its own cameras, and
that ``jaxseg convert`` writes from every supported format (docs/formats.md).
"""

from .read import DATASET_FILE as DATASET_FILE
from .read import FORMAT as FORMAT
from .read import VERSION as VERSION
from .read import GenericDataset as GenericDataset
from .read import is_generic_dataset as is_generic_dataset
from .read import read_candidates as read_candidates
from .read import read_frame as read_frame
from .write import check_destination as check_destination
from .write import leftovers as leftovers
from .write import write_frame as write_frame
from .write import write_generic_dataset as write_generic_dataset
