"""Data-set workflows that the command line, the experiments and any other front end call:
open a data set, read and prepare its frames, build the segmenter a run asks for, plan a run
(``RunPlan``), segment its frames in order (``segmented``), make and write each frame's files
with its record (``frame_files``, ``write_frame``), resume, evaluate
(docs/python-api.md#workflows-jaxsegruns).
"""

from .comparison import Comparison as Comparison
from .comparison import check_comparable as check_comparable
from .comparison import compare_in_chunks as compare_in_chunks
from .comparison import compare_models as compare_models
from .comparison import compare_pairs as compare_pairs
from .data import FrameWarnings as FrameWarnings
from .data import load_frames as load_frames
from .data import load_selected as load_selected
from .data import open_data as open_data
from .data import recorded_data as recorded_data
from .data import shelf_report as shelf_report
from .data import shelf_warnings as shelf_warnings
from .data import training_info as training_info
from .data import training_overlap as training_overlap
from .evaluation import Evaluation as Evaluation
from .evaluation import Prepared as Prepared
from .evaluation import check_labelled as check_labelled
from .evaluation import evaluate as evaluate
from .evaluation import prepare as prepare
from .evaluation import score_results as score_results
from .evaluation import scored as scored
from .evaluation import segment_timed as segment_timed
from .plan import Clock as Clock
from .plan import RunPlan as RunPlan
from .plan import Timing as Timing
from .plan import chunk_bounds as chunk_bounds
from .plan import frames_to_segment as frames_to_segment
from .plan import segment_frames as segment_frames
from .plan import segmented as segmented
from .records import FRAME_SETTINGS as FRAME_SETTINGS
from .records import FileOptions as FileOptions
from .records import check_frame_folder as check_frame_folder
from .records import code_sha256 as code_sha256
from .records import complete as complete
from .records import frame_files as frame_files
from .records import frame_records as frame_records
from .records import frames_written as frames_written
from .records import recorded_files as recorded_files
from .records import recorded_settings as recorded_settings
from .records import same_settings as same_settings
from .records import segment_settings as segment_settings
from .records import write_frame as write_frame
from .records import write_segments as write_segments
from .segmenting import evaluate_in_chunks as evaluate_in_chunks
from .segmenting import evaluate_plan as evaluate_plan
from .segmenting import segment_into as segment_into
from .segmenting import written_frames as written_frames
from .variants import forest_source as forest_source
from .variants import forest_training as forest_training
from .variants import variant_model as variant_model
from .variants import variant_segmenter as variant_segmenter
from .variants import with_extra_candidates as with_extra_candidates
