"""The bundled demo parts (PLY, millimetres), written by make_demo_models.py."""
