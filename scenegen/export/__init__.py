"""A built dataset in other tools' formats, every one through one skeleton.

    publish.py   the skeleton every export is written through: the completeness rule with
                 digests, DEST's writer lock, a folder per process, the final rename
    bop/         `scenegen export bop DATASET DEST`: a BOP dataset (bop/__init__.py: the
                 record, resume and loop; scenes.py: the train_pbr folders; models.py:
                 models/ and models_eval/; params.py: the toolkit's dataset entry; coco.py:
                 COCO annotations, bop24 targets, dataset_info.json)
    bop/toolkit/ what runs beside the BOP toolkit: eval.py (`scenegen export bop-eval`, its
                 own scripts), eval_driver.py (registers an export for them), and
                 dataset_loader.py (copied into every export: its dataset_params entry)
    hf.py        `scenegen export hf DATASET DEST`: a Hugging Face dataset folder
    webdataset.py `scenegen export webdataset DATASET DEST`: BOP-webdataset tar shards, the
                 unseen-object trainers' format (MegaPose), from the same BOP images
"""
