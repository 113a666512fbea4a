"""MedRUE calibration from laser-tracker campaigns: model, fits, identification, ISO 9283."""

__version__ = "0.1.0"
