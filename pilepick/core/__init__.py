"""The bottom layer: named errors, atomic file I/O and image files, argument checks, the instance type.

Nothing here imports another pilepick package; every other package may import this one.
"""
