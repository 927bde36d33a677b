"""PENDING REMOVAL: the old home of the annotation format, kept only for the modules that others are
editing now and still import from here (``segment/metrics.py``, ``segment/trainer.py``,
``segment/results_file.py``, ``data/sim_dataset.py``). Import from the homes instead:
:mod:`pilepick.data.records` (the records), :mod:`pilepick.data.rle` (the RLE codec) and
:mod:`pilepick.data.annotations` (the file's one reader and one writer).

``tests/test_architecture.py`` lists this module as a pending alias module: delete it, and its
entry there, once those four import from the homes.
"""

from pilepick.data.annotations import read_annotations, write_annotations
from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.data.rle import decode_rle, encode_rle

__all__ = ["AnnotationSet", "Category", "ImageRecord", "InstanceRecord", "decode_rle", "encode_rle",
           "read_annotations", "write_annotations"]
