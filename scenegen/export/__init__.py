"""A built dataset in other tools' formats.

    bop.py   `scenegen export bop DATASET DEST`: a BOP dataset (scenes, masks, models in mm)
"""
