"""PushLab: a browser lab console for multi-robot cooperative box-pushing.

The repository's top-level folders are its subpackages: pushlab.core (the learning core),
pushlab.robots, pushlab.vision, pushlab.app and pushlab.assets.
"""
