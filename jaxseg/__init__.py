"""jaxseg: probabilistic multi-class segmentation of known objects in RGB-D shelf images.

A reimplementation of Jonschkowski et al., "Probabilistic Multi-Class Segmentation for the Amazon
Picking Challenge" (IROS 2016), with the dense stages in JAX.

>>> import jaxseg
>>> frames = jaxseg.generate_frames(4, seed=0)
>>> prepared = jaxseg.prepare(frames)
>>> model = jaxseg.fit_model(frames[:2], prepared.features[:2])
>>> "shelf" in model.objects
True
"""

__version__ = "0.1.0"  # before the imports: jaxseg.model records it in model files

from .errors import DataError as DataError
from .errors import JaxsegError as JaxsegError
from .errors import ModelFileError as ModelFileError
from .errors import UnknownObjectError as UnknownObjectError
from .evaluation import Evaluation as Evaluation
from .evaluation import Prepared as Prepared
from .evaluation import evaluate as evaluate
from .evaluation import prepare as prepare
from .features import FEATURES as FEATURES
from .features import FeatureImages as FeatureImages
from .features import compute_features as compute_features
from .frame import SHELF as SHELF
from .frame import Frame as Frame
from .geometry import BinBox as BinBox
from .io import data_root as data_root
from .io import parse_frame_selection as parse_frame_selection
from .io import select_frames as select_frames
from .io import write_generic_dataset as write_generic_dataset
from .learn import Learned as Learned
from .learn import learn_parameters as learn_parameters
from .learn import parameter_table as parameter_table
from .metrics import f_beta as f_beta
from .metrics import score_pair as score_pair
from .metrics import summarize as summarize
from .model import Model as Model
from .model import fit_model as fit_model
from .model_file import load_model as load_model
from .model_file import save_model as save_model
from .overlay import overlay_image as overlay_image
from .params import Params as Params
from .params import constrain as constrain
from .params import make_params as make_params
from .params import paper_params as paper_params
from .pipeline import Segmenter as Segmenter
from .segment import SegmentConfig as SegmentConfig
from .shelf import fit_bin_box as fit_bin_box
from .shelf import open_dataset as open_dataset
from .shelf import reference_from_box as reference_from_box
from .shelf import reference_from_model as reference_from_model
from .shelf import refine_bin_pose as refine_bin_pose
from .shelf import refine_frames as refine_frames
from .synthetic import generate_benchmark as generate_benchmark
from .synthetic import generate_frames as generate_frames
