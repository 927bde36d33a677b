"""Data: the on-disk format (COCO-style, amodal RLE masks), overlays, training datasets and 2D synthesis."""
