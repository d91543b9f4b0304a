"""The configs, scenarios and vision profiles PushLab ships, as package data (``pushlab.assets``)."""
