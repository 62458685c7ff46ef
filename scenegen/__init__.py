"""scenegen: synthetic training data for pose estimation of symmetric industrial objects.

Pipeline stages, one module each, data flowing one way:
catalog -> scene -> physics -> cameras -> render -> crop -> shards -> dataset.
"""

__version__ = "0.1.0"
