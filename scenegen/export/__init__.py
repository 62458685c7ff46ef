"""A built dataset in other tools' formats.

    bop.py          `scenegen export bop DATASET DEST`: a BOP dataset (record, resume, loop)
    bop_scenes.py   its train_pbr folders: images, depth, masks, scene_* JSON, test targets
    bop_models.py   its models/ and models_eval/ (millimetres)
    bop_params.py   its entry for the toolkit's dataset_params (JSON and a fixed loader,
                    bop_dataset_loader.py)
"""
