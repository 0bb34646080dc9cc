"""The RBO file formats of the 2015 and 2016 Amazon Picking Challenges.

Frames ``X.jpg``, ``X.pbm`` (bin mask), ``X_<object>.pbm`` and ``X.pkl`` (a Python 2 pickle of 3D
feature images, read by a restricted unpickler that builds numpy arrays only); no intrinsics or
poses, so the 3D features are the pickle's precomputed images (docs/formats.md).
"""

from __future__ import annotations

import codecs
import glob
import io
import math
import pickle
import re
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

from ..errors import DataError
from ..files import PICKLE, read_bytes, read_image, read_mask
from ..frame import SHELF, Frame

FRAME_PATTERN = re.compile(r"^(?P<name>.+_bin_(?P<bin>[A-La-l]))\.jpg$")
HEIGHT3D_2016_SCALE = 510.0
HEIGHT3D_2016_OFFSET = 0.04

# What pickled numpy arrays reference: Python 2 pickles (the RBO files) name the first four;
# pickles written by Python 3 also use _codecs.encode (bytes, protocol 2) or _frombuffer (5).
_RECONSTRUCT = np.ndarray((0,)).__reduce__()[0]
_SCALAR = np.float64(0).__reduce__()[0]
_FROMBUFFER = np.zeros(1).__reduce_ex__(5)[0]
SAFE_GLOBALS = {
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("numpy.core.multiarray", "_reconstruct"): _RECONSTRUCT,
    ("numpy.core.multiarray", "scalar"): _SCALAR,
    ("numpy._core.multiarray", "_reconstruct"): _RECONSTRUCT,
    ("numpy._core.multiarray", "scalar"): _SCALAR,
    ("numpy.core.numeric", "_frombuffer"): _FROMBUFFER,
    ("numpy._core.numeric", "_frombuffer"): _FROMBUFFER,
    ("_codecs", "encode"): codecs.encode,
}


# What one pickle may build (refused beyond, in well under a second): its content as a tree
# (a list reached twice counts twice, so a small DAG of shared lists cannot expand), how deep
# its containers nest, and the bytes of all its arrays together.
MAX_PICKLE_OBJECTS = 100_000  # containers and items, counted each time they are reached
MAX_PICKLE_DEPTH = 16  # containers within containers (an RBO pickle has 2: dict, list)
MAX_PICKLE_ARRAY_BYTES = 2**30  # 1 GiB of arrays (an RBO pickle holds about 10 MB)
_FLAT = (str, bytes, int, float, type(None))  # what may be a dict key or a set member
_BUILT = (np.ndarray, np.dtype)  # what BUILD may give a state to


class SafeUnpickler(pickle._Unpickler):
    """An unpickler that builds numpy arrays, dtypes and scalars (and plain Python containers)
    only: any other global a pickle names, and anything beyond ``MAX_PICKLE_*``, is refused
    with a DataError. (Python's own unpickler, to see each step: dict keys and set members must
    be text or numbers, so nothing is hashed that could expand.)"""

    dispatch = dict(pickle._Unpickler.dispatch)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.array_bytes = 0
        self.budget = [MAX_PICKLE_OBJECTS]  # what checking the calls' arguments may visit

    def find_class(self, module: str, name: str):
        try:
            return SAFE_GLOBALS[(module, name)]
        except KeyError:
            raise DataError(
                f"refusing to load {module}.{name}: data pickles may hold numpy arrays only"
            ) from None

    def _allocates(self, shape, dtype) -> None:
        """Count an array of ``shape`` and ``dtype`` against ``MAX_PICKLE_ARRAY_BYTES``."""
        shape = (shape,) if isinstance(shape, int) else shape
        if not isinstance(shape, tuple | list) or not all(isinstance(n, int) for n in shape):
            raise DataError("an array's shape in the pickle is not whole numbers")
        self.array_bytes += math.prod(max(n, 0) for n in shape) * np.dtype(dtype).itemsize
        if self.array_bytes > MAX_PICKLE_ARRAY_BYTES:
            raise DataError(
                f"its arrays would take over {MAX_PICKLE_ARRAY_BYTES >> 20} MiB (the limit)"
            )

    def _call(self, func, args):
        """``func(*args)`` for REDUCE and INST/OBJ, its arguments and arrays bounded first."""
        check_pickled(args, self.budget)
        if func is _RECONSTRUCT and len(args) == 3:
            self._allocates(args[1], args[2] if not isinstance(args[2], bytes) else "u1")
        elif func is np.ndarray and args:
            self._allocates(args[0], args[1] if len(args) > 1 else float)
        return func(*args)

    def load_reduce(self):
        args = self.stack.pop()
        self.stack[-1] = self._call(self.stack[-1], args)

    def _instantiate(self, klass, args):
        self.append(self._call(klass, tuple(args)))

    def load_build(self):
        state, instance = self.stack[-1], self.stack[-2]
        if not isinstance(instance, _BUILT):
            raise DataError(f"a pickled {type(instance).__name__} is given a state")
        check_pickled(state, self.budget)
        if isinstance(instance, np.ndarray) and isinstance(state, tuple) and len(state) > 2:
            self._allocates(state[1], state[2])
        super().load_build()

    def _flat(self, items) -> None:
        if not all(isinstance(item, _FLAT) for item in items):
            raise DataError("its dict keys and set members must be text or numbers")

    def load_setitem(self):
        self._flat(self.stack[-2:-1])
        super().load_setitem()

    def load_setitems(self):
        self._flat(self.stack[0::2])
        super().load_setitems()

    def load_dict(self):
        self._flat(self.stack[0::2])
        super().load_dict()

    def load_additems(self):
        self._flat(self.stack)
        super().load_additems()

    def load_frozenset(self):
        self._flat(self.stack)
        super().load_frozenset()

    def load_newobj(self):
        raise DataError("NEWOBJ is not used by data pickles")

    for _opcode, _method in (
        (pickle.REDUCE, load_reduce),
        (pickle.BUILD, load_build),
        (pickle.SETITEM, load_setitem),
        (pickle.SETITEMS, load_setitems),
        (pickle.DICT, load_dict),
        (pickle.ADDITEMS, load_additems),
        (pickle.FROZENSET, load_frozenset),
        (pickle.NEWOBJ, load_newobj),
        (pickle.NEWOBJ_EX, load_newobj),
    ):
        dispatch[_opcode[0]] = _method
    del _opcode, _method


def check_pickled(value, budget: list[int] | None = None) -> None:
    """Raise DataError if ``value`` holds more than ``MAX_PICKLE_OBJECTS`` items (each time it
    reaches one; or more than ``budget[0]``, a budget shared by several checks) or nests deeper
    than ``MAX_PICKLE_DEPTH``; stops as soon as it knows."""
    budget = [MAX_PICKLE_OBJECTS] if budget is None else budget

    def visit(item, depth: int) -> None:
        budget[0] -= 1
        if budget[0] < 0:
            raise DataError(f"it holds over {MAX_PICKLE_OBJECTS} objects (the limit)")
        if isinstance(item, dict):
            children = [*item.keys(), *item.values()]
        elif isinstance(item, list | tuple | set | frozenset):
            children = item
        elif isinstance(item, np.ndarray) and item.dtype.kind == "O":
            children = item.flat
        else:
            return
        if depth >= MAX_PICKLE_DEPTH:
            raise DataError(f"its containers nest over {MAX_PICKLE_DEPTH} deep (the limit)")
        for child in children:
            visit(child, depth + 1)

    visit(value, 0)


def load_pickle(path: Path) -> object:
    """Unpickle a (Python 2 or 3) data file with ``SafeUnpickler``, ``encoding="latin1"``."""
    try:
        with io.BytesIO(read_bytes(path, PICKLE, within=path.parent)) as stream:
            data = SafeUnpickler(stream, encoding="latin1").load()
        check_pickled(data)
        return data
    except DataError as error:
        raise DataError(f"{path}: {error}") from None
    except OSError as error:
        raise DataError(f"cannot read {path}: {error.strerror}") from None
    except Exception as error:  # a damaged pickle raises almost anything
        raise DataError(f"{path} is not a readable pickle ({type(error).__name__})") from None


def _frame_files(path: Path) -> dict[str, bool]:
    """Frame name -> whether its bin letter is upper case, for every ``*_bin_<letter>.jpg``."""
    return {
        match["name"]: match["bin"].isupper()
        for file in path.glob("*_bin_*.jpg")
        if (match := FRAME_PATTERN.match(file.name))
    }


def rbo_format(path: Path) -> str | None:
    """ "rbo2015" or "rbo2016" for a folder of RBO frames (bin_A: 2015, bin_a: 2016) of which at
    least one has its .pbm bin mask, else None."""
    frames = _frame_files(path)
    if not any((path / f"{name}.pbm").is_file() for name in frames):
        return None
    cases = set(frames.values())
    if len(cases) > 1:
        raise DataError(f"{path} mixes RBO 2015 (bin_A) and RBO 2016 (bin_a) frames")
    return "rbo2015" if cases == {True} else "rbo2016"


def _image(data: dict, key: str, shape: tuple[int, int], source: Path) -> np.ndarray:
    if key not in data:
        raise DataError(f"{source}: no {key!r} in the pickle")
    image = np.asarray(data[key])
    if image.shape != shape or image.dtype.kind not in "biuf":
        raise DataError(
            f"{source}: {key} is {image.dtype} {image.shape}, expected numbers of shape {shape}"
        )
    return image.astype(np.float32)


def features_2015(data: dict, shape: tuple[int, int], source: Path):
    """(depth m, precomputed) of a 2015 pickle; 3D images only where ``has3D_image``."""
    has3d = _image(data, "has3D_image", shape, source) > 0
    depth = _image(data, "depth_image", shape, source)
    has3d &= np.isfinite(depth) & (depth > 0)
    precomputed = {
        "dist2shelf": _image(data, "dist2shelf_image", shape, source),
        "height3d": _image(data, "height3D_image", shape, source),
    }
    precomputed = {key: np.where(has3d, image, np.nan) for key, image in precomputed.items()}
    height2d = _image(data, "height2D_image", shape, source)
    precomputed["height2d"] = np.where(has3d, np.nan, height2d)
    return np.where(has3d, depth, np.nan).astype(np.float32), precomputed


def features_2016(data: dict, shape: tuple[int, int], source: Path):
    """(None, precomputed) of a 2016 pickle: 3D images where height3D > 0 (as RBO's own 2016
    reader: 0 means no point, or a point outside the bin's box), height3D converted back to
    metres above the floor, no height2D. The pickle's depth image is not returned: it does not
    line up with the colour image."""
    height = _image(data, "height3D_image", shape, source)
    has3d = height > 0
    dist2shelf = _image(data, "dist2shelf_image", shape, source)
    precomputed = {
        "dist2shelf": np.where(has3d, dist2shelf, np.nan),
        "height3d": np.where(has3d, height / HEIGHT3D_2016_SCALE - HEIGHT3D_2016_OFFSET, np.nan),
    }
    return None, precomputed


def _distinct(names) -> tuple[str, ...]:
    """Names in first-seen order without repeats (an RBO bin may hold two of one object: one
    mask covers both)."""
    return tuple(dict.fromkeys(names))


class RboFolder:
    """A folder of RBO 2015 or 2016 frames (``format`` "rbo2015" / "rbo2016"), in name order.

    Candidates come from the pickle's ``objects``, or, for a frame without pickle, from its mask
    file names. A frame is fully labelled when every candidate has a mask file (an empty mask
    means the object is not in view).
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.name = self.path.name
        self.format = rbo_format(self.path)
        if self.format is None:
            raise DataError(f"{self.path}: no RBO frames (*_bin_<letter>.jpg with a .pbm)")
        self.frame_names = tuple(sorted(_frame_files(self.path)))

    def __len__(self) -> int:
        return len(self.frame_names)

    @cached_property
    def notes(self) -> tuple[str, ...]:
        """Warnings about what the frames cannot provide (printed once by the CLI)."""
        notes = []
        if self.format == "rbo2016":
            notes.append(
                f"{self.path}: RBO 2016 frames have no height2D and no usable depth (the "
                "pickle's depth image does not line up with the colour image); their height3D "
                "is nearly uninformative (see jaxseg/io/rbo.py)"
            )
        missing = [name for name in self.frame_names if not self._pickle(name).is_file()]
        if missing:
            notes.append(
                f"{self.path}: {len(missing)} of {len(self)} frames have no .pkl of 3D feature "
                "images: they load with colour features only (color, edge); miss3d, "
                "dist2shelf, height3d and height2d are NO_VALUE"
            )
        return tuple(notes)

    def _pickle(self, name: str) -> Path:
        return self.path / f"{name}.pkl"

    def _labelled(self, name: str) -> list[str]:
        """The objects with a mask file (the shelf's excepted)."""
        prefix = f"{name}_"
        files = self.path.glob(f"{glob.escape(prefix)}*.pbm")
        return sorted(obj for obj in (file.stem[len(prefix) :] for file in files) if obj != SHELF)

    def _pickle_data(self, name: str) -> dict | None:
        """The frame's pickle (None without one), checked for its list of ``objects``."""
        if not self._pickle(name).is_file():
            return None
        data = load_pickle(self._pickle(name))
        if not isinstance(data, dict) or not isinstance(data.get("objects"), list | tuple):
            raise DataError(f"{self._pickle(name)}: expected a dict with a list 'objects'")
        if not all(isinstance(obj, str) for obj in data["objects"]):
            raise DataError(f"{self._pickle(name)}: 'objects' must list names (text)")
        return data

    def _candidates(self, name: str, data: dict | None, labelled: list[str]) -> tuple[str, ...]:
        """The pickle's ``objects``, else the objects with a mask file."""
        candidates = _distinct(labelled if data is None else data["objects"])
        if not candidates:
            raise DataError(f"{self.path / name}: no .pkl and no object masks name its objects")
        return candidates

    def frame_candidates(self, index: int) -> tuple[str, ...]:
        name = self.frame_names[index]
        return self._candidates(name, self._pickle_data(name), self._labelled(name))

    def __getitem__(self, index: int) -> Frame:
        name = self.frame_names[index]
        color = read_image(self.path / f"{name}.jpg", cv2.IMREAD_COLOR, within=self.path)
        color = cv2.cvtColor(color, cv2.COLOR_BGR2RGB)
        shape = color.shape[:2]
        bin_mask = read_mask(self.path / f"{name}.pbm", within=self.path)
        depth, precomputed = None, {}
        labelled = self._labelled(name)
        data = self._pickle_data(name)
        candidates = self._candidates(name, data, labelled)
        if data is not None:
            read = features_2015 if self.format == "rbo2015" else features_2016
            depth, precomputed = read(data, shape, self._pickle(name))
        masks = {
            obj: read_mask(self.path / f"{name}_{obj}.pbm", within=self.path)
            for obj in candidates
            if obj in labelled
        }
        shelf_file = self.path / f"{name}_{SHELF}.pbm"
        shelf_mask = read_mask(shelf_file, within=self.path) if shelf_file.is_file() else None
        return Frame(
            name=name,
            color=color,
            candidates=candidates,
            depth=depth,
            masks=masks or None,
            fully_labelled=len(masks) == len(candidates),
            bin_mask=bin_mask,
            precomputed=precomputed,
            shelf_mask=shelf_mask if shelf_mask is not None and shelf_mask.any() else None,
            color_file=f"{name}.jpg",
        )
